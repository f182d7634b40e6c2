"""Runs a campaign's flights on Dask distributed and appends each row as its flight ends.

The cluster is a LocalCluster of worker processes on this machine (one thread each: a flight is
pure Python and numpy, a thread per core would only contend for the GIL), or an existing one
reached by its scheduler's address (`dask scheduler` + `dask worker`, Kubernetes, jobqueue).
Each flight is one task; every worker first loads the compiled plant and filter once (a
worker plugin, so a worker that joins or restarts later does too). Dask re-runs the tasks of a
worker that dies on the others; a task that has killed `allowed-failures` workers in a row
comes back as KilledWorker and is recorded as a failed flight, like one that raised.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass

from qball_gcs.campaign.flight import run_flight
from qball_gcs.campaign.progress import Progress
from qball_gcs.campaign.spec import CampaignSpec
from qball_gcs.campaign.table import ResultTable
from qball_gcs.errors import UserError

_JOIN_TIMEOUT_S = 60.0
_TASKS_PER_WORKER = 4
_RESIZE_EVERY = 16  # completions between looks at the cluster's size
FlyFn = Callable[[CampaignSpec, "str | None", int], dict]
# A LocalCluster's workers run nothing but flights, with no dashboard to show what their
# monitors gather; each monitor wakes the worker's event loop, which then takes the GIL from the
# flight. Sampled less often (or not at all), they cost a flight 10-15 % less CPU (measured on 1
# worker, 30 flights, interleaved runs): the statistical profiler sampled every thread's stack
# every 10 ms, the loop's health tick ran every 20 ms, the memory monitor every 100 ms, the
# system monitor (CPU, memory, disk and network counters) every 500 ms.
_QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.disk": False,
    "distributed.worker.memory.monitor-interval": "1s",
}


@dataclass
class RunStats:
    flown: int  # flights flown in this run
    skipped: int  # seeds already in the table
    failed: int  # flights of this run that raised or killed their workers
    wall_s: float
    workers: int
    flown_flight_s: float = 0.0  # vehicle time of the flights of this run that flew

    @property
    def flight_h_per_wall_h(self) -> float | None:
        """Simulated flight time per wall time of this run (start-up included), if it flew."""
        return self.flown_flight_s / self.wall_s if self.flown_flight_s and self.wall_s else None


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None):
    """A client on a new LocalCluster of `workers` processes, or on the cluster at `scheduler`."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise UserError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        with client:
            try:
                client.wait_for_workers(1, timeout=_JOIN_TIMEOUT_S)
            except TimeoutError:
                raise UserError(
                    f"no Dask worker joined the scheduler at {scheduler} within "
                    f"{_JOIN_TIMEOUT_S:g} s"
                ) from None
            yield client
        return
    with dask.config.set(_QUIET_WORKERS):
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=50,
        )  # fmt: skip
        with cluster, Client(cluster) as client:
            yield client


def run_campaign(
    spec: CampaignSpec, base: str | None, seeds: list[int], table: ResultTable, client,
    *, progress: Progress | None = None, fly: FlyFn = run_flight,
) -> RunStats:  # fmt: skip
    """Fly the seeds not yet in the table on the client's cluster, appending rows as they end."""
    from distributed import as_completed

    from qball_gcs.campaign.warm_up import WarmUp

    started = time.monotonic()
    done = table.seeds()
    todo = [seed for seed in seeds if seed not in done]
    workers = len(client.scheduler_info(n_workers=-1)["workers"])
    if not todo:
        progress = None  # every seed is in the table already: no "0/0 done" bar
    if progress is not None:
        progress.total = len(todo)
        progress.show(force=True)
    # The spec goes with each task (a few kB): a scattered copy dies with its worker and takes
    # the flights that need it along, as "lost dependencies".
    digest = spec.digest()
    if fly is run_flight:
        client.register_plugin(WarmUp(spec, base), name=f"qball-gcs-warm-up-{digest}")
    pending = iter(todo)
    seeds_of: dict = {}

    def top_up(window: int) -> None:
        while len(seeds_of) < window and (seed := next(pending, None)) is not None:
            future = client.submit(fly, spec, base, seed, key=f"flight-{digest}-{seed}",
                                   pure=False)  # fmt: skip
            seeds_of[future] = seed
            running.add(future)

    # A window of tasks, not all at once: a million flights would be a million futures on the
    # scheduler; a few per worker keep every worker busy while results come back. Resized now
    # and then, for a cluster that gains or loses workers on the way.
    running = as_completed()
    window = max(1, workers) * _TASKS_PER_WORKER
    top_up(window)
    failed, flown_flight_s = 0, 0.0
    for count, future in enumerate(running, start=1):
        seed = seeds_of.pop(future)
        try:
            row = future.result()
        except Exception as exc:  # noqa: BLE001 - KilledWorker, or a worker's own failure
            row = {"seed": seed, "ok": False, "error": f"{type(exc).__name__}: {exc}"}
        future.release()
        if count % _RESIZE_EVERY == 0:
            workers = max(workers, len(client.nthreads()))
            window = max(1, len(client.nthreads())) * _TASKS_PER_WORKER
        top_up(window)
        table.append(row)
        failed += 0 if row.get("ok") else 1
        flown_flight_s += row.get("flight_s") or 0.0
        if progress is not None:
            progress.update(bool(row.get("ok")))
    if progress is not None:
        progress.close()
    wall_s = time.monotonic() - started
    return RunStats(len(todo), len(seeds) - len(todo), failed, wall_s, workers, flown_flight_s)
