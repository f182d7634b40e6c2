"""Carry out the flight state machine's actions on a vehicle: the one place with threads.

The vehicle's receiver and heartbeat (io/vehicle.py or io/mavsdk_backend.py), the setpoint
streamer (io/streamer.py) and the fault supervisor (fault_supervisor.py) run on their own
threads; this executor polls them on the caller's thread, hands the machine (machine.py) a `Tick`
and the fault events, and performs what it answers. The logic itself is in the machine.
"""

from __future__ import annotations

import math
import time

from qball_gcs.config.mission import Mission, resolve_plan
from qball_gcs.config.qgc_plan import PlanError
from qball_gcs.config.vehicle import VehicleConfig
from qball_gcs.core import frames
from qball_gcs.core.telemetry import PositionSample
from qball_gcs.core.trim import HoverTrim
from qball_gcs.flight import machine as fm
from qball_gcs.flight.record import FlightRecord
from qball_gcs.io.modes import Autopilot, VehicleMode
from qball_gcs.io.streamer import SetpointStreamer
from qball_gcs.io.vehicle import VehicleError
from qball_gcs.shared.events import EventLog

POLL_S = 0.02  # wall seconds between ticks
POSITION_WAIT_S = 10.0
WAITING_EVERY_S = 10.0  # a `waiting` event when the reason changes, and this often meanwhile
ARM_RETRY_MIN_S = 30.0  # a refused arm is retried at least this long after the vehicle is ready
HOME_GEODETIC_WAIT_S = 10.0  # a plan mission waits this long for HOME_POSITION's lat / lon


class MissionRefused(Exception):
    """The mission cannot be flown within its limits; nothing was armed."""


class LinkLost(Exception):
    """The link did not come back in time; the vehicle's own failsafe has it."""


class FaultLanded(Exception):
    """A rotor fault left no flyable plan: the vehicle was landed; the message says why."""


class PilotOverride(Exception):
    """The vehicle left OFFBOARD / GUIDED while flying: a pilot or its failsafe has it."""


class Interrupted(Exception):
    """Ctrl-C or SIGTERM: the executor commands the configured exit action, then stops."""


_RAISED = {
    fm.Outcome.REFUSED: MissionRefused,
    fm.Outcome.LINK_LOST: LinkLost,
    fm.Outcome.FAULT_LANDED: FaultLanded,
    fm.Outcome.TIMED_OUT: VehicleError,
    fm.Outcome.OVERRIDDEN: PilotOverride,
}


def paper_state(position: PositionSample) -> tuple[fm.Pose, fm.Pose]:
    """(pose, rate) in the paper frame from a LOCAL_POSITION_NED sample (heading 0)."""
    x, y, z = frames.paper_from_ned(position.north_m, position.east_m, position.down_m)
    vx, vy, vz = frames.paper_from_ned(position.vn_m_s, position.ve_m_s, position.vd_m_s)
    return (x, y, z, 0.0), (vx, vy, vz, 0.0)


class FlightExecutor:
    """Fly `mission` on `vehicle`: run() returns the leg reports or raises one of the outcome
    exceptions above (or VehicleError when the vehicle does not do what it is told)."""

    def __init__(
        self, vehicle, mission: Mission, config: VehicleConfig, events: EventLog, *,
        on_exit: VehicleMode = VehicleMode.LAND, streamer: SetpointStreamer | None = None,
        faults=None, ready_timeout_s: float = 120.0,
    ):  # fmt: skip
        self.vehicle = vehicle
        self.ready_timeout_s = ready_timeout_s
        self._ready_wait_started = time.monotonic()
        self._last_waiting: tuple[str | None, float] = (None, -math.inf)
        self.mission = mission
        self.params = config.vehicle
        self.events = events
        self.on_exit = on_exit
        self.faults = faults  # a fault_supervisor.FaultSupervisor, or None
        self.record = FlightRecord()
        self._legs_tracked = 0
        self.streamer = streamer or SetpointStreamer(
            vehicle, self.params, mission.setpoint, mission.stream_rate_hz
        )
        self.machine = self._machine(mission)
        vehicle.add_listener(self.record.listen)

    def _machine(self, mission: Mission) -> fm.FlightMachine:
        ardupilot = self.vehicle.identity.autopilot is Autopilot.ARDUPILOT
        return fm.FlightMachine(
            mission, self.params, ardupilot=ardupilot, diagnosis=self.faults is not None
        )

    @property
    def legs(self) -> list[fm.LegReport]:
        return self.machine.legs

    def run(self) -> list[fm.LegReport]:
        vehicle = self.vehicle
        vehicle.request_telemetry()
        self._ready_wait_started = time.monotonic()
        vehicle.wait_ready(self.ready_timeout_s, self._report_waiting)
        vehicle.request_home()
        vehicle.wait_for(lambda: vehicle.position() is not None, POSITION_WAIT_S,
                         "LOCAL_POSITION_NED")  # fmt: skip
        if self.mission.qgc_plan is not None:
            self._resolve_plan()
        try:
            self._perform(self.machine.start(self._tick()))
            while not self.machine.finished:
                time.sleep(POLL_S)
                self._step()
        except (Interrupted, KeyboardInterrupt):
            self._exit_action("interrupted")
            raise
        finally:
            self.streamer.stop()
        return self.legs

    def _resolve_plan(self) -> None:
        """A QGC plan's legs from the vehicle's home (its latitude, longitude, AMSL altitude),
        before anything is armed; the plan's own home is only checked against it."""
        home = self._home_geodetic()
        plan = self.mission.qgc_plan
        for warning in plan.warnings:
            self.events.emit("warning", message=warning)
        try:
            self.mission, route = resolve_plan(self.mission, home)
        except PlanError as exc:
            raise MissionRefused(f"{plan.source}: {exc}") from None
        self.machine = self._machine(self.mission)
        self.events.emit(
            "plan", file=plan.source, home=[home.lat_deg, home.lon_deg, home.alt_amsl_m],
            plan_home_offset_m=route.plan_home_offset_m,
            takeoff_altitude_m=route.takeoff_altitude_m,
            legs=[{"item": leg.label, "north_m": leg.north_m, "east_m": leg.east_m,
                   "altitude_m": leg.altitude_m} for leg in route.legs],
        )  # fmt: skip

    def _home_geodetic(self):
        get = getattr(self.vehicle, "home_geodetic", None)
        if get is None:
            raise MissionRefused(
                "a QGC plan needs the vehicle's home as latitude, longitude and altitude "
                "(HOME_POSITION), which this backend does not give: fly it with pymavlink"
            )
        deadline = time.monotonic() + HOME_GEODETIC_WAIT_S
        while get() is None:
            if time.monotonic() > deadline:
                raise MissionRefused(
                    f"no HOME_POSITION with a latitude and longitude within "
                    f"{HOME_GEODETIC_WAIT_S:g} s: a QGC plan needs the vehicle's geodetic home"
                )
            self.vehicle.request_home()
            time.sleep(0.5)
        return get()

    def _report_waiting(self, verdict) -> None:
        """Why the vehicle is not ready (or that it is now): once per reason, then now and then."""
        now = time.monotonic()
        reason, at = self._last_waiting
        if verdict.reason == reason and now - at < WAITING_EVERY_S:
            return
        self._last_waiting = (verdict.reason, now)
        waited = round(now - self._ready_wait_started, 1)
        if verdict.ready:
            self.events.emit("ready", waited_s=waited)
        else:
            self.events.emit("waiting", reason=verdict.reason, waited_s=waited, **verdict.details)

    def _step(self) -> None:
        tick = self._tick()
        if self.faults is not None and self.machine.accepts_faults:
            for event in self.faults.poll():
                self._perform(self.machine.on_fault(event, tick))
                if not self.machine.accepts_faults:
                    break
        self._perform(self.machine.on_tick(tick))
        self._trim_in_hover()

    def _trim_in_hover(self) -> None:
        """Hover trim (core/trim.py) only while flying to targets: not on the ground."""
        flying = self.machine.phase in (fm.Phase.HOVER, fm.Phase.LEG)
        if flying and self.streamer.trim is None:
            self.streamer.trim = HoverTrim(self.mission.trim_gain_per_s)
        elif self.machine.phase in (fm.Phase.LANDING, fm.Phase.DONE):
            self.streamer.trim = None

    def _tick(self) -> fm.Tick:
        vehicle = self.vehicle
        position = vehicle.position()
        pose, rate = paper_state(position)
        home_ned = vehicle.home_ned()
        home = None if home_ned is None else (*frames.paper_from_ned(*home_ned), 0.0)
        return fm.Tick(
            t_s=vehicle.clock.now(), wall_s=time.monotonic(), pose=pose, rate=rate,
            position_t_s=position.t_vehicle_s, link_alive=vehicle.link_alive,
            armed=vehicle.armed, on_ground=vehicle.on_ground,
            offboard=vehicle.mode is VehicleMode.OFFBOARD, clock_rate=vehicle.clock.rate(),
            home=home, home_updates=vehicle.home_updates,
        )  # fmt: skip

    # --- actions ----------------------------------------------------------------------------

    def _perform(self, actions: list[fm.Action]) -> None:
        for action in actions:
            self._do(action)
        self._track_new_legs()

    def _track_new_legs(self) -> None:
        """A leg that just started has its peak pitch taken as the samples come (record.py)."""
        legs = self.machine.legs
        while self._legs_tracked < len(legs):
            leg = legs[self._legs_tracked]
            self.record.track_pitch(leg.started_at_s, leg.started_at_s + leg.settling_time_s)
            self._legs_tracked += 1

    def _do(self, action: fm.Action) -> None:  # noqa: C901 - one branch per action type
        vehicle, streamer = self.vehicle, self.streamer
        match action:
            case fm.Stream(trajectory, t0_s):
                streamer.follow(trajectory, t0_s)
                self.record.segments.append((t0_s, trajectory))
            case fm.StartStream():
                streamer.start()
            case fm.PauseStream():
                streamer.pause()
            case fm.ResumeStream():
                streamer.resume()
            case fm.SetMode(mode, reason):
                if mode is VehicleMode.LAND:
                    self.record.landing_at_s = vehicle.clock.now()
                    if self.faults is not None:  # touch-down is no fault: see pipeline.end
                        self.faults.end("landing")
                vehicle.set_mode(mode)
                extra = {"reason": reason} if reason else {}
                self.events.emit("mode", mode=vehicle.mode_name, **extra)
            case fm.Arm():
                # "Temporarily rejected" (a vehicle still settling) is retried while it waits.
                until = max(self._ready_wait_started + self.ready_timeout_s,
                            time.monotonic() + ARM_RETRY_MIN_S)  # fmt: skip
                vehicle.arm(until, self._report_waiting)
                vehicle.request_home()  # PX4 moves home to where it armed
                self.events.emit("armed")
            case fm.Disarm():
                vehicle.disarm()
            case fm.TakeOff(altitude_m):
                vehicle.takeoff(altitude_m)
            case fm.Emit(event, fields):
                self.events.emit(event, **fields)
            case fm.LegDone():
                self._report_leg(action)
            case fm.Finish(outcome, reason):
                if outcome is fm.Outcome.OVERRIDDEN:
                    reason = f"{reason} (mode now {vehicle.mode_name})"
                if outcome is not fm.Outcome.COMPLETE:
                    raise _RAISED[outcome](reason)

    def _report_leg(self, done: fm.LegDone) -> None:
        report = self.machine.legs[done.number - 1]
        pose, _ = paper_state(self.vehicle.position())
        report.error_m = math.dist(pose[:3], done.target[:3])
        report.peak_pitch_deg = self.record.peak_pitch_deg(
            done.t0_s, done.t0_s + done.settling_time_s
        )
        self.events.emit(
            "leg_done", leg=f"leg {done.number}", error_m=report.error_m,
            peak_pitch_deg=report.peak_pitch_deg,
        )  # fmt: skip

    def _exit_action(self, why: str) -> None:
        """On interrupt: command the configured action (hold or land) if the vehicle is flying."""
        if not self.machine.airborne:
            return
        try:
            self.vehicle.set_mode(self.on_exit)
            self.events.emit("mode", mode=self.vehicle.mode_name, reason=why)
        except VehicleError as exc:
            self.events.emit("error", message=f"could not command {self.on_exit.value}: {exc}")
