"""The simulated autopilot's core: arming, modes, setpoints, take-off, RTL and rotor faults.

What PX4 and ArduCopter do alike lives here; where they differ (which modes and setpoints they
take, what they answer and say, their failsafes) the vehicle asks the rules it was given
(`sitl.vehicle.rules`: px4_rules.py, ardupilot_rules.py). It knows MAVLink's command numbers and
results but not its framing: the endpoint decodes messages and calls in here, and sends what
`statustexts` collects. All times are simulated seconds; the physics is a
`sitl.plant.simulation.Simulation` (NED/FRD at this boundary).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from qball_gcs.core.params import VehicleParams
from qball_gcs.shared.events import EventLog
from sitl.vehicle.fault_injection import FaultInjector
from sitl.vehicle.mavconst import (
    ACCEPTED,
    CMD_COMPONENT_ARM_DISARM,
    CMD_DO_SET_MODE,
    CMD_INJECT_FAILURE,
    CMD_NAV_LAND,
    CMD_NAV_TAKEOFF,
    DENIED,
    LANDED_IN_AIR,
    LANDED_LANDING,
    LANDED_ON_GROUND,
    LANDED_TAKEOFF,
    SEVERITY_CRITICAL,
    SEVERITY_INFO,
)
from sitl.vehicle.modes import FlightMode, decode_set_mode_command, mode_name
from sitl.vehicle.params import ParamTable
from sitl.vehicle.rtl import ReturnToLaunch, RtlPhase
from sitl.vehicle.setpoints import AttitudeTarget, PositionTarget, fly_target
from sitl.vehicle.takeoff import Takeoff

FORCE_MAGIC = 21196  # param2 of COMPONENT_ARM_DISARM that forces it


@dataclass(frozen=True)
class Readings:
    """What the autopilot uses of the sensors each tick (NED / FRD)."""

    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    attitude_rpy_rad: tuple[float, float, float]


class SimulatedAutopilot:
    """Vehicle logic on top of a Simulation, behaving as `rules` (an AutopilotRules of rules.py,
    which knows this class; this one does not import it) say. Call `update` every tick with
    fresh readings."""

    def __init__(
        self,
        sim,
        vehicle: VehicleParams,
        rules,
        params: ParamTable,
        events: EventLog,
        estimator_ready_s: float = 0.0,
    ):
        self.sim = sim
        # Simulated time the position estimate becomes valid (a vehicle waiting for GPS / EKF).
        self.estimator_ready_s = estimator_ready_s
        self.vehicle = vehicle
        self.rules = rules
        self.params = params
        self.events = events
        self.mode = FlightMode.MANUAL
        self.statustexts: deque[tuple[int, str]] = deque(maxlen=32)
        self.readings = Readings((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self.home_ned_m = (0.0, 0.0, 0.0)
        self.home_set = False
        self.home_sets = 0  # how often home was set (at the first tick, at each arming)
        self.takeoff = Takeoff()
        self.last_setpoint_t_s = -math.inf
        self.target: PositionTarget | None = None
        self.attitude: AttitudeTarget | None = None
        self._accel_vel: list[float] | None = None  # integrated for acceleration-only targets
        self._landed_since_s: float | None = None
        self._takeoff_alt_m: float | None = None  # from a PX4 NAV_TAKEOFF, for TAKEOFF mode
        self._rtl: ReturnToLaunch | None = None
        self._armed = False
        self.faults = FaultInjector(sim, params, events, self.say)

    # ----- queries -------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def t_s(self) -> float:
        return self.sim.t_s

    @property
    def estimator_ready(self) -> bool:
        return self.t_s >= self.estimator_ready_s

    @property
    def prearm_ok(self) -> bool:
        return self.rules.prearm_ok(self)

    def name_of(self, mode: FlightMode) -> str:
        """A mode's name as ground stations show it (STABILIZE, GUIDED; MANUAL, OFFBOARD)."""
        return mode_name(self.rules.style, mode)

    def landed_state(self) -> int:
        if not self._armed or self.sim.landed:
            return LANDED_ON_GROUND
        if self.landing:
            return LANDED_LANDING
        if self.takeoff.climbing:
            return LANDED_TAKEOFF
        return LANDED_IN_AIR

    @property
    def landing(self) -> bool:
        """In LAND, or in the landing phase of an RTL."""
        rtl = self._rtl if self.mode is FlightMode.RTL else None
        return self.mode is FlightMode.LAND or (rtl is not None and rtl.phase is RtlPhase.LAND)

    def setpoints_fresh(self, timeout_s: float) -> bool:
        return self.t_s - self.last_setpoint_t_s <= timeout_s

    def say(self, severity: int, text: str) -> None:
        self.statustexts.append((severity, text[:50]))

    def heard_from_gcs(self, system_id: int) -> None:
        """A HEARTBEAT (or MANUAL_CONTROL) from a ground station or companion: its system id."""
        self.rules.heard_from_gcs(system_id, self.t_s)

    # ----- commands --------------------------------------------------------------------------
    def command(self, command_id: int, p: tuple[float, ...]) -> int:
        """Handle a flight COMMAND_LONG / COMMAND_INT (params 1..7 as p[0..6]); MAV_RESULT."""
        if command_id == CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p[0], p[1])
        if command_id == CMD_DO_SET_MODE:
            mode = decode_set_mode_command(self.rules.style, *p[:3])
            return self.set_mode_request(p[0], p[1], mode)
        if command_id == CMD_NAV_LAND:
            return self.request_mode(FlightMode.LAND)
        if command_id == CMD_NAV_TAKEOFF:
            return self.rules.takeoff_command(self, p[6])
        if command_id == CMD_INJECT_FAILURE:
            return self.faults.inject_failure(p[0], p[1], p[2], p[3])
        return self.rules.other_command(self, command_id, p)

    def set_mode_request(self, base_mode: float, number: float, mode: FlightMode | None) -> int:
        """DO_SET_MODE or SET_MODE (base mode, custom mode or main mode number), decoded to
        `mode` (None: not understood)."""
        if mode is None:
            return self.rules.undecoded_mode_result(self, base_mode, number)
        return self.request_mode(mode)

    def _arm_disarm(self, arm: float, force: float) -> int:
        if arm == 1.0:
            if self._armed:
                return ACCEPTED
            if not self.sim.landed:
                return DENIED
            refusal = self.rules.arming_refusal(self)
            if refusal is not None:
                return refusal
            self.sim.arm()
            self._set_home(self.readings.position_ned_m)
            self._set_armed(True, "command")
            self._landed_since_s = self.t_s
            self._engage(self.mode)
            return ACCEPTED
        if arm == 0.0:
            if not self._armed:
                return ACCEPTED
            if not self.sim.landed and force != FORCE_MAGIC:
                return self.rules.disarm_refusal(self)
            self.disarm("command")
            return ACCEPTED
        return DENIED

    def _set_home(self, position_ned_m) -> None:
        self.home_ned_m, self.home_set = position_ned_m, True
        self.home_sets += 1

    def disarm(self, reason: str) -> None:
        self.sim.disarm()
        self._set_armed(False, reason)

    def request_mode(self, mode: FlightMode) -> int:
        """A mode a ground station asks for; MAV_RESULT."""
        result = self.rules.mode_request(self, mode)
        if result == ACCEPTED:
            self.set_mode(mode)
        return result

    def start_takeoff(self, altitude_m: float) -> None:
        """Climb straight up to altitude_m above home (the rules have checked the request)."""
        north, east, _ = self.readings.position_ned_m
        down_m = self.home_ned_m[2] - altitude_m
        self.takeoff.begin(down_m)
        self.target = None
        yaw = self.readings.attitude_rpy_rad[2]
        self.sim.command_position((north, east, down_m), None, None, yaw)

    def takeoff_mode(self, altitude_m: float | None) -> int:
        """PX4's NAV_TAKEOFF: AUTO.TAKEOFF to altitude_m above home (None: MIS_TAKEOFF_ALT)."""
        self._takeoff_alt_m = altitude_m
        return self.request_mode(FlightMode.TAKEOFF)

    # ----- setpoints ---------------------------------------------------------------------
    def position_target(self, target: PositionTarget) -> None:
        """A decoded SET_POSITION_TARGET_LOCAL_NED."""
        if not self.rules.accepts_setpoint(self, target):
            return
        if self.rules.setpoints_end_takeoff:
            self.takeoff.end(self.sim.landed)
        self.last_setpoint_t_s = self.t_s
        self.target, self.attitude = target, None
        only_accel = target.position_ned_m is None and target.velocity_ned_m_s is None
        if not only_accel:
            self._accel_vel = None
        elif self._accel_vel is None:
            self._accel_vel = list(self.readings.velocity_ned_m_s)
        if self.mode is FlightMode.OFFBOARD and self._armed:
            self._apply_target(0.0)

    def attitude_target(self, target: AttitudeTarget) -> None:
        if not self.rules.accepts_setpoint(self, target):
            return
        self.last_setpoint_t_s = self.t_s
        self.attitude, self.target = target, None
        self._accel_vel = None
        if self.mode is FlightMode.OFFBOARD and self._armed:
            self._apply_attitude()

    def invalid_setpoint(self) -> None:
        """A setpoint message the decoder refused (mask, frame, values)."""
        self.rules.invalid_setpoint(self)

    def hold_here(self) -> None:
        """Offboard / GUIDED: replace the target with the current position, and hold it."""
        self.target = PositionTarget(self.readings.position_ned_m, None, None, None)
        self.attitude = self._accel_vel = None
        self._apply_target(0.0)

    def _apply_target(self, dt_s: float) -> None:
        """Hand the current target to the simulation (dt_s > 0: a tick, for moving targets)."""
        on_the_ground = self.takeoff.on_ground and not self.rules.position_setpoints_lift_off
        if self.target is None or on_the_ground:  # ArduCopter: landed, only a take-off lifts
            self.sim.command_hold()
        else:
            fly_target(self.sim, self.target, self._accel_vel, dt_s)

    def _apply_attitude(self) -> None:
        target = self.attitude
        thrust = self.rules.collective_thrust(self, target)
        self.sim.command_attitude(target.roll_rad, target.pitch_rad, target.yaw_rad, thrust)

    # ----- modes -------------------------------------------------------------------------
    def set_mode(self, mode: FlightMode) -> None:
        """Switch (no checks: the rules have made them, or a failsafe decided)."""
        changed = mode is not self.mode
        self.mode = mode
        if changed:
            self.events.emit_at("mode", self.t_s, mode=self.name_of(mode))
        if changed and mode is FlightMode.OFFBOARD and self.rules.offboard_entry_holds:
            # ArduCopter's GUIDED starts holding where it is, not at an old target
            self.target = PositionTarget(self.readings.position_ned_m, None, None, None)
            self.attitude = self._accel_vel = None
        if self._armed:
            self._engage(mode)

    def fail_safe(self, reason: str, mode: FlightMode, text: str) -> None:
        """A failsafe of the rules takes the vehicle into `mode`, saying why."""
        self.say(SEVERITY_CRITICAL, text)
        self.events.emit_at("failsafe", self.t_s, reason=reason, action=self.name_of(mode))
        self.set_mode(mode)

    def _engage(self, mode: FlightMode) -> None:
        """Give the simulation what `mode` means, now that we are armed (or just switched)."""
        self._rtl = None
        if mode is FlightMode.RTL:
            self.takeoff.end(self.sim.landed)
            if self.sim.landed:
                self.sim.command_hold()
            else:
                position = self.readings.position_ned_m
                self._rtl = ReturnToLaunch(self.params, position, self.home_ned_m)
                self._rtl_tick(self.t_s)
        elif mode is FlightMode.LAND:
            self.takeoff.end(self.sim.landed)
            if self.sim.landed:
                self.sim.command_hold()
            else:
                self.sim.command_land()
        elif mode is FlightMode.TAKEOFF:
            altitude, self._takeoff_alt_m = self._takeoff_alt_m, None
            self.start_takeoff(altitude or self.params.get("MIS_TAKEOFF_ALT"))
        elif mode is FlightMode.OFFBOARD and not self.takeoff.climbing:
            if self.attitude is not None:
                self._apply_attitude()
            else:
                self._apply_target(0.0)
        elif mode is not FlightMode.OFFBOARD:
            self.takeoff.end(self.sim.landed)
            self.sim.command_hold()

    def _set_armed(self, armed: bool, reason: str) -> None:
        if armed == self._armed:
            return
        self._armed = armed
        self.events.emit_at("armed", self.t_s, armed=armed, reason=reason)
        self.say(SEVERITY_INFO, self.rules.arming_text(armed, reason))
        if not armed:
            self.takeoff.end(self.sim.landed)

    # ----- the tick ----------------------------------------------------------------------
    def update(self, readings: Readings, dt_s: float) -> None:
        """Advance the autopilot's own logic to the simulation's current time."""
        self.readings = readings
        if not self.home_set:
            self._set_home(readings.position_ned_m)
        self.takeoff.observe(self.sim.landed)
        t_s = self.t_s
        self.faults.report_scheduled()
        self.rules.link_tick(self, t_s)
        if self._armed and not self.sim.armed:
            self._set_armed(False, "landed" if self.landing else "simulation")
        if not self._armed:
            return
        if self.mode is FlightMode.RTL and self._rtl is not None:
            self._rtl_tick(t_s)
        reached_down_m = self.takeoff.reached(readings.position_ned_m[2])
        if reached_down_m is not None:
            self._takeoff_done(reached_down_m)
        if self.mode is FlightMode.OFFBOARD and not self.takeoff.climbing:
            self._offboard_tick(t_s, dt_s)
        self.rules.failsafe_tick(self, t_s)
        self._auto_disarm_tick(t_s)

    def _takeoff_done(self, down_m: float) -> None:
        north, east, _ = self.readings.position_ned_m
        if self.mode is FlightMode.TAKEOFF:
            self.set_mode(FlightMode.HOLD)  # and hold the takeoff altitude, not where it is now
            yaw = self.readings.attitude_rpy_rad[2]
            self.sim.command_position((north, east, down_m), None, None, yaw)
        else:  # ArduCopter GUIDED holds the takeoff point until a new target arrives
            self.target = PositionTarget((north, east, down_m), None, None, None)
            self.last_setpoint_t_s = self.t_s

    def _offboard_tick(self, t_s: float, dt_s: float) -> None:
        if self.rules.setpoints_expired(self, t_s):
            return
        if self.attitude is not None:
            self._apply_attitude()
        elif self._accel_vel is not None:
            self._apply_target(dt_s)

    def _rtl_tick(self, t_s: float) -> None:
        point, changed = self._rtl.step(t_s, self.readings.position_ned_m)
        if not changed:
            return
        if point is None:
            self.sim.command_land()
        else:
            self.sim.command_position(point, None, None, self.readings.attitude_rpy_rad[2])

    def _auto_disarm_tick(self, t_s: float) -> None:
        if not self.sim.landed or self.takeoff.climbing or self._commanded_up():
            self._landed_since_s = None
            return
        if self._landed_since_s is None:
            self._landed_since_s = t_s
        delay = self.rules.disarm_delay_s(self.params)
        if delay > 0 and t_s - self._landed_since_s >= delay:
            self.disarm("auto_disarm")

    def _commanded_up(self) -> bool:
        """An offboard setpoint that is about to lift the vehicle off: no auto-disarm."""
        if self.mode is not FlightMode.OFFBOARD:
            return False
        if self.attitude is not None:
            return True
        pos = None if self.target is None else self.target.position_ned_m
        return (
            self.rules.position_setpoints_lift_off
            and pos is not None
            and pos[2] < self.readings.position_ned_m[2] - 0.05
        )
