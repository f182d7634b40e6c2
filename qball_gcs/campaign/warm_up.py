"""The Dask worker plugin that warms each worker up for a campaign's flights (campaign/engine.py).

Apart from the engine because it subclasses distributed's WorkerPlugin, and distributed is
imported only once a campaign runs.
"""

from __future__ import annotations

import contextlib

from distributed.diagnostics.plugin import WorkerPlugin

from qball_gcs.campaign.flight import warm_up
from qball_gcs.campaign.spec import CampaignSpec


class WarmUp(WorkerPlugin):
    """`flight.warm_up` on each worker as it starts, or at once on the running ones."""

    def __init__(self, spec: CampaignSpec, base: str | None):
        self.spec, self.base = spec, base

    def setup(self, worker) -> None:
        # only a head start: a real failure is the flights' to record, as rows
        with contextlib.suppress(Exception):
            warm_up(self.spec, self.base)
