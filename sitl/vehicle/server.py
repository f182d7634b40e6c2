"""The SITL main loop: physics in fixed steps up to the next due event, paced to the wall clock.

One loop, one thread: advance the simulation to the next moment something is due (a telemetry
message, a scheduled fault, at most MAX_CHUNK_S later), let the autopilot react, send what is
due, read what arrived, and sleep on the sockets while ahead of the wall clock.
"""

from __future__ import annotations

import contextlib
import math
import select
import threading
from dataclasses import dataclass

from qball_gcs.core.params import VehicleParams
from qball_gcs.shared.events import EventLog
from sitl.plant.faults import FaultSchedule
from sitl.vehicle.autopilot import Readings, SimulatedAutopilot
from sitl.vehicle.clock import PacedClock
from sitl.vehicle.endpoint import Endpoint
from sitl.vehicle.frame import esc_params, plant_frame
from sitl.vehicle.link import LinkStats, UdpLink
from sitl.vehicle.modes import Style
from sitl.vehicle.origin import ShiftedOrigin
from sitl.vehicle.params import ParamTable
from sitl.vehicle.rules import rules_for

MAX_CHUNK_S = 0.01  # the autopilot reacts (and reads setpoints) at least at 100 Hz simulated


@dataclass(frozen=True)
class SitlOptions:
    style: Style = Style.PX4
    speedup: float = 1.0
    physics_hz: float = 1000.0
    system_id: int = 1
    estimator_ready_s: float = 0.0  # position estimate valid (arming allowed) from then [s]
    home_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the local origin is not home
    params: tuple[tuple[str, float], ...] = ()  # (name, value) set at start, as by PARAM_SET


class SitlServer:
    """A simulated vehicle behind MAVLink links. `run(stop)` returns when `stop` is set."""

    def __init__(
        self,
        sim,
        vehicle: VehicleParams,
        links: list[UdpLink],
        options: SitlOptions = SitlOptions(),
        events: EventLog | None = None,
        faults: FaultSchedule | None = None,
    ):
        if any(options.home_ned_m):
            sim = ShiftedOrigin(sim, options.home_ned_m)
        self.sim = sim
        self.options = options
        self.events = events or EventLog(quiet=True)
        self.params = ParamTable(options.style)
        self.params.set("SIM_SPEEDUP", options.speedup, force=True)
        for name, value in {**plant_frame(sim.plant).params(), **esc_params(vehicle)}.items():
            if name in self.params:  # the autopilots that describe their motors so
                self.params.set(name, value, force=True)
        for name, value in options.params:  # ParamError for a name or value it does not take
            self.params.set(name, value)
        if faults is not None:
            sim.schedule_faults(faults)
        rules = rules_for(options.style, self.params)
        self.autopilot = SimulatedAutopilot(
            sim, vehicle, rules, self.params, self.events, options.estimator_ready_s
        )
        self.endpoint = Endpoint(links, self.autopilot, self.params, options.system_id)
        if options.estimator_ready_s > 0:
            for msg_id, hz in rules.start_up_rates_hz.items():
                self.endpoint.schedule.set_interval(msg_id, 1e6 / hz, 0.0)
        self.links = links
        self._step_s = 1.0 / options.physics_hz

    def stats(self) -> LinkStats:
        return self.endpoint.stats()

    def _tick(self, dt_s: float) -> None:
        readings = self.sim.sensors()
        self.autopilot.update(
            Readings(
                tuple(float(v) for v in readings.position_ned_m),
                tuple(float(v) for v in readings.velocity_ned_m_s),
                tuple(float(v) for v in readings.attitude_rpy_rad),
            ),
            dt_s,
        )
        self.endpoint.send_due(readings)

    def _next_event_s(self) -> float:
        """Scheduled faults need no stop here: the simulation applies them at their step."""
        t = self.sim.t_s
        due = min(self.endpoint.schedule.next_due_s(), t + MAX_CHUNK_S)
        steps = max(1, math.ceil((due - t) / self._step_s - 1e-6))
        return t + steps * self._step_s

    def run(self, stop: threading.Event) -> LinkStats:
        clock = PacedClock(self.options.speedup)
        self._tick(0.0)
        while not stop.is_set():
            self.endpoint.poll()
            next_s = self._next_event_s()
            wait_s = clock.wall_wait_s(next_s)
            if wait_s > 0:
                self._wait_for_input(min(wait_s, 0.05))
                continue
            t0 = self.sim.t_s
            self.sim.advance(next_s - t0)
            self._tick(self.sim.t_s - t0)
            clock.resync_if_lagging(self.sim.t_s)
        return self.stats()

    def _wait_for_input(self, timeout_s: float) -> None:
        with contextlib.suppress(InterruptedError, ValueError):
            select.select(self.links, [], [], timeout_s)

    def close(self) -> None:
        for link in self.links:
            link.close()
