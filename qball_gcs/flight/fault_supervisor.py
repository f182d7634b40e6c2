"""Live rotor-fault supervision: the fault-diagnosis pipeline on a worker thread.

Telemetry samples arrive from the vehicle's receiver thread (`Vehicle.add_listener`) and are
queued; a worker feeds them to the same `FaultPipeline` that replay uses, reports its events, and
hands fault detections and identifications to the flight executor, whose state machine acts on
them through the re-planning policy (core/replan.py). The queue keeps the receiver thread free
for command acknowledgements, and is bounded: under overload the oldest samples are dropped and
counted rather than letting the estimate fall ever further behind.
"""

from __future__ import annotations

import math
import queue
import threading
from dataclasses import dataclass

from qball_gcs.core.fault import FaultDetected, FaultIdentified, fault_event
from qball_gcs.core.fdd.pipeline import FaultPipeline
from qball_gcs.core.fdd.settings import FddSettings
from qball_gcs.core.params import VehicleParams
from qball_gcs.core.telemetry import ImuSample

_QUEUE_LIMIT = 20000
_THIN_ABOVE = 300  # samples waiting: behind by a fraction of a second, thin the IMU stream
_ESTIMATE_EVERY_S = 0.02  # vehicle time between snapshots of the estimate for latest_estimate


@dataclass(frozen=True)
class _End:
    """Queued after the last sample to diagnose: end the pipeline there."""

    reason: str


class FaultSupervisor:
    """The pipeline on a worker thread. It stands aside (and says so) while the vehicle's clock
    runs faster than `max_speedup` times real time: a simulator sped up beyond what the
    estimator can follow on this machine would have it starve the setpoint stream of CPU."""

    def __init__(
        self, params: VehicleParams, settings: FddSettings, events, *, clock=None,
        max_speedup: float = 3.0,
    ):  # fmt: skip
        self.pipeline = FaultPipeline(params, settings=settings)
        self.events = events
        self.clock = clock
        self.max_speedup = max_speedup
        self.dropped = 0
        self.thinned = 0
        self.skipped = 0
        self._imu_seen = 0
        self._paused_reported = False
        self.not_applicable: dict | None = None  # fdd_not_applicable's fields, once said
        self._samples: queue.Queue = queue.Queue(maxsize=_QUEUE_LIMIT)
        self._faults: queue.Queue = queue.Queue()
        self._running = False
        self._ended = False
        self._thread: threading.Thread | None = None
        self._latest = None  # an Estimate, replaced whole by the worker (readers need no lock)

    def latest_estimate(self):
        """The newest rotor-loss estimate (core/ukf_values.Estimate: vehicle time, w1..w4 and
        their sigmas), or None while the estimator does not run. Safe from any thread."""
        return self._latest

    def on_sample(self, sample) -> None:
        """Vehicle listener: queue a telemetry sample (never blocks the receiver). When the
        estimator falls behind (a sped-up simulator, a slow machine) IMU samples are thinned
        first: position, attitude and the rotor commands carry the fault."""
        if not self._running or self._ended:
            return
        if self._paused_reported or (
            self.clock is not None and self.clock.rate() > self.max_speedup
        ):  # sticky: after a pause of the vehicle the rate estimate starts again from 1
            self.skipped += 1
            if not self._paused_reported:
                self._paused_reported = True
                rate = self.clock.rate()
                self.events.emit(
                    "fdd_paused",
                    cause="clock_rate",
                    reason=f"the vehicle's clock runs "
                    f"{rate:.1f} times real time; fault diagnosis follows up to "
                    f"{self.max_speedup:g}",
                    clock_rate=round(rate, 2),
                    max_speedup=self.max_speedup,
                )  # the pipeline's fdd_paused shape: cause, reason, figures
            return
        if isinstance(sample, ImuSample):
            self._imu_seen += 1
            if self._samples.qsize() > _THIN_ABOVE and self._imu_seen % 2:
                self.thinned += 1
                return
        try:
            self._samples.put_nowait(sample)
        except queue.Full:
            self.dropped += 1

    def start(self) -> None:
        self._running = True
        self._thread = threading.Thread(target=self._work, name="fault-diagnosis", daemon=True)
        self._thread.start()

    def end(self, reason: str) -> None:
        """No more diagnosis in this session (the vehicle is landing): after what is queued,
        the pipeline stops for good with fdd_stopped `reason`."""
        if self._running and not self._ended:
            self._ended = True
            self._samples.put(_End(reason))

    def stop(self) -> None:
        """Finish what is queued (landing is often the last thing it sees), then stop."""
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def poll(self) -> list[FaultDetected | FaultIdentified]:
        """Fault events the runner has not seen yet, oldest first."""
        found = []
        while True:
            try:
                found.append(self._faults.get_nowait())
            except queue.Empty:
                return found

    def _work(self) -> None:
        while self._running or not self._samples.empty():
            try:
                sample = self._samples.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                ended = isinstance(sample, _End)
                records = self.pipeline.end(sample.reason) if ended else self.pipeline.feed(sample)
            except Exception as exc:  # a dead worker would fail silently: say so, then stop
                self.events.emit("error", message=f"fault diagnosis stopped: {exc!r}")
                raise
            for record in records:
                self._report(record)
            self._snapshot()

    def _snapshot(self) -> None:
        estimator = self.pipeline.estimator
        if estimator is None:
            self._latest = None
            return
        since_s = math.inf if self._latest is None else estimator.t_s - self._latest.t_s
        if since_s >= _ESTIMATE_EVERY_S or since_s < 0.0:  # < 0: a new run of the estimator
            self._latest = estimator.estimate()

    def _report(self, record: dict) -> None:
        fields = {key: value for key, value in record.items() if key != "event"}
        self.events.emit(record["event"], **fields)
        if record["event"] == "fdd_not_applicable":
            # the model does not fit (or no quadrotor): the mission flies on undiagnosed, and
            # nothing the pipeline says after this may hold, re-plan or land the vehicle
            self.not_applicable = fields
        event = fault_event(record)
        if event is not None and self.not_applicable is None:
            self._faults.put(event)
