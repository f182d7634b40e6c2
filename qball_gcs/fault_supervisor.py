"""Live rotor-fault supervision: the fault-diagnosis pipeline on a worker thread.

Telemetry samples arrive from the vehicle's receiver thread (`Vehicle.add_listener`) and are
queued; a worker feeds them to the same `FaultPipeline` that replay uses, reports its events, and
hands fault detections and identifications to the mission runner, which acts on them through the
re-planning policy (core/replan.py) in its own thread. The queue keeps the receiver thread free
for command acknowledgements, and is bounded: under overload the oldest samples are dropped and
counted rather than letting the estimate fall ever further behind.
"""

from __future__ import annotations

import queue
import threading

from qball_gcs.core.fault import FaultDetected, FaultIdentified
from qball_gcs.core.params import VehicleParams
from qball_gcs.fdd import FaultPipeline
from qball_gcs.fdd_settings import FddSettings

_QUEUE_LIMIT = 20000


class FaultSupervisor:
    def __init__(self, params: VehicleParams, settings: FddSettings, events):
        self.pipeline = FaultPipeline(params, settings=settings)
        self.events = events
        self.dropped = 0
        self._samples: queue.Queue = queue.Queue(maxsize=_QUEUE_LIMIT)
        self._faults: queue.Queue = queue.Queue()
        self._running = False
        self._thread: threading.Thread | None = None

    def on_sample(self, sample) -> None:
        """Vehicle listener: queue a telemetry sample (never blocks the receiver)."""
        try:
            self._samples.put_nowait(sample)
        except queue.Full:
            self.dropped += 1

    def start(self) -> None:
        self._running = True
        self._thread = threading.Thread(target=self._work, name="fault-diagnosis", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def poll(self) -> list[FaultDetected | FaultIdentified]:
        """Fault events the runner has not seen yet, oldest first."""
        found = []
        while True:
            try:
                found.append(self._faults.get_nowait())
            except queue.Empty:
                return found

    def _work(self) -> None:
        while self._running:
            try:
                sample = self._samples.get(timeout=0.1)
            except queue.Empty:
                continue
            for record in self.pipeline.feed(sample):
                self._report(record)

    def _report(self, record: dict) -> None:
        fields = {key: value for key, value in record.items() if key != "event"}
        self.events.emit(record["event"], **fields)
        if record["event"] == "fault_detected":
            self._faults.put(FaultDetected(record["rotor"], record["t_vehicle_s"]))
        elif record["event"] == "fault_identified":
            self._faults.put(
                FaultIdentified(
                    record["rotor"], record["w"], record["sigma"], record["t_vehicle_s"]
                )
            )
