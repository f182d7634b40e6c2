"""The fault pipeline at replay's seam: `qball-gcs replay FILE --config PRESET` runs FDD.

`fdd_pipeline_factory(config)` is what `add_replay_command(..., pipeline_factory=)` wants: the
replay `Pipeline` (time-ordered (t_log_s, sample) pairs in, event dicts out), built on the very
`FaultPipeline` the live service feeds, or None without vehicle parameters. After a run the
pipeline object keeps what replay's outputs need besides the events: the recorded estimates (for
the plot and the CSV) and how long FDD could run.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported when diagnosis runs: a summary alone does not wait for them
    from qball_gcs.config.vehicle import VehicleConfig
    from qball_gcs.core.fdd.pipeline import EstimateTrace

NO_PARAMETERS = (
    "not run: fault diagnosis needs vehicle parameters "
    "(--config qball_x4, generic_quad, or your own TOML)"
)


class ReplayFdd:
    """One replay's fault diagnosis. Call it once with the log's telemetry."""

    def __init__(self, config: VehicleConfig):
        self.config = config
        self.trace: EstimateTrace | None = None
        self.time_running_s = 0.0
        self.log_minus_vehicle_s: float | None = None  # log clock - vehicle clock, for plots

    def __call__(self, timed: Iterator[tuple[float, object]]) -> list[dict]:
        from qball_gcs.core.fdd.pipeline import FaultPipeline

        pipeline = FaultPipeline(self.config.vehicle, settings=self.config.fdd)
        feed, events = pipeline.feed, []
        offset = None
        for t_log_s, sample in timed:
            if offset is None and getattr(sample, "t_vehicle_s", None) is not None:
                offset = t_log_s - sample.t_vehicle_s
            found = feed(sample)
            if found:
                events += found
        events += pipeline.flush()
        self.trace = pipeline.estimates()
        self.time_running_s = pipeline.time_running_s
        self.log_minus_vehicle_s = offset
        return events

    def report(self, missing: list[str]) -> dict:
        """The summary's `fdd` entry: whether it ran, for how long, and if not, why not."""
        streams = [m for m in missing if m != "vehicle_parameters"]
        ran = self.time_running_s > 0.0
        if ran:
            note = f"ran for {self.time_running_s:.1f} s of vehicle time"
        elif streams:
            note = "not run: the log has no " + ", ".join(streams)
        else:
            note = "not run: the vehicle was never airborne with every stream present"
        return {"ran": ran, "time_running_s": round(self.time_running_s, 3), "note": note}


def fdd_pipeline_factory(config: VehicleConfig | None) -> ReplayFdd | None:
    """The replay pipeline for this vehicle, or None when no vehicle parameters were given."""
    return None if config is None else ReplayFdd(config)
