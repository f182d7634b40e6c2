"""The simulated autopilot's decisions: arming, modes, setpoints, failsafes and rotor faults.

It knows MAVLink's command numbers and results but not its framing: the endpoint decodes
messages and calls in here, and sends what `statustexts` collects. All times are simulated
seconds; the physics is a `sitl.plant.simulation.Simulation` (NED/FRD at this boundary).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from qball_gcs.core.params import VehicleParams
from qball_gcs.shared.events import EventLog
from sitl.vehicle.fault_injection import FaultInjector
from sitl.vehicle.gcs_failsafe import DISARM, NONE, GcsFailsafe, GcsLink
from sitl.vehicle.gcs_failsafe import response as gcs_response
from sitl.vehicle.geo import amsl_m
from sitl.vehicle.mavconst import (
    ACCEPTED,
    CMD_COMPONENT_ARM_DISARM,
    CMD_DO_SET_MODE,
    CMD_INJECT_FAILURE,
    CMD_NAV_LAND,
    CMD_NAV_TAKEOFF,
    DENIED,
    FAILED,
    LANDED_IN_AIR,
    LANDED_LANDING,
    LANDED_ON_GROUND,
    LANDED_TAKEOFF,
    SEVERITY_CRITICAL,
    SEVERITY_INFO,
    SEVERITY_WARNING,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
)
from sitl.vehicle.modes import FlightMode, Style, decode_set_mode_command, mode_name, supports
from sitl.vehicle.params import ParamTable
from sitl.vehicle.rtl import ReturnToLaunch, RtlPhase
from sitl.vehicle.setpoints import AttitudeTarget, PositionTarget

FORCE_MAGIC = 21196  # param2 of COMPONENT_ARM_DISARM that forces it
TAKEOFF_REACHED_M = 0.1
PREARM_LAG_S = 1.5  # PX4 SIH: arming accepted about 1.5 s after the estimator flags turn good
_FAILSAFE_MODES = {"RTL": FlightMode.RTL, "LAND": FlightMode.LAND, "BRAKE": FlightMode.HOLD}


@dataclass(frozen=True)
class Readings:
    """What the autopilot uses of the sensors each tick (NED / FRD)."""

    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    attitude_rpy_rad: tuple[float, float, float]


def _finite(value: float) -> bool:
    return value is not None and math.isfinite(value)


class SimulatedAutopilot:
    """Vehicle logic on top of a Simulation. Call `update` every tick with fresh readings."""

    def __init__(
        self,
        sim,
        vehicle: VehicleParams,
        style: Style,
        params: ParamTable,
        events: EventLog,
        estimator_ready_s: float = 0.0,
    ):
        self.sim = sim
        # Simulated time the position estimate becomes valid (a vehicle waiting for GPS / EKF).
        self.estimator_ready_s = estimator_ready_s
        self.vehicle = vehicle
        self.style = style
        self.params = params
        self.events = events
        self.mode = FlightMode.MANUAL
        self.statustexts: deque[tuple[int, str]] = deque(maxlen=32)
        self.readings = Readings((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self.home_ned_m = (0.0, 0.0, 0.0)
        self.home_set = False
        self._armed = False
        self._last_setpoint_t_s = -math.inf
        self._target: PositionTarget | None = None
        self._attitude: AttitudeTarget | None = None
        self._accel_vel: list[float] | None = None  # integrated for acceleration-only targets
        self._takeoff_down_m: float | None = None
        self._failsafe_hold_since_s: float | None = None
        self._landed_since_s: float | None = None
        self.faults = FaultInjector(sim, params, events, self.say)
        self._takeoff_alt_m: float | None = None  # from a PX4 NAV_TAKEOFF, for TAKEOFF mode
        self.gcs_failsafe = GcsFailsafe(params)  # ArduCopter's (its parameters: that style only)
        self._rtl: ReturnToLaunch | None = None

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
        lag = PREARM_LAG_S if self.style is Style.PX4 and self.estimator_ready_s > 0 else 0.0
        return self.t_s >= self.estimator_ready_s + lag

    def landed_state(self) -> int:
        if not self._armed or self.sim.landed:
            return LANDED_ON_GROUND
        if self.mode is FlightMode.LAND or self._rtl_landing:
            return LANDED_LANDING
        if self._takeoff_down_m is not None:
            return LANDED_TAKEOFF
        return LANDED_IN_AIR

    @property
    def _rtl_landing(self) -> bool:
        rtl = self._rtl if self.mode is FlightMode.RTL else None
        return rtl is not None and rtl.phase is RtlPhase.LAND

    def say(self, severity: int, text: str) -> None:
        self.statustexts.append((severity, text[:50]))

    def heard_from_gcs(self, system_id: int) -> None:
        """A HEARTBEAT (or MANUAL_CONTROL) from a ground station or companion: its system id."""
        self.gcs_failsafe.heard(system_id, self.t_s)

    # ----- commands --------------------------------------------------------------------------
    def command(self, command_id: int, p: tuple[float, ...]) -> int:
        """Handle a flight COMMAND_LONG / COMMAND_INT (params 1..7 as p[0..6]); MAV_RESULT."""
        if command_id == CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p[0], p[1])
        if command_id == CMD_DO_SET_MODE:
            mode = decode_set_mode_command(self.style, p[0], p[1], p[2])
            return UNSUPPORTED if mode is None else self.request_mode(mode)
        if command_id == CMD_NAV_LAND:
            return self.request_mode(FlightMode.LAND)
        if command_id == CMD_NAV_TAKEOFF:
            return self._takeoff_command(p[6])
        if command_id == CMD_INJECT_FAILURE:
            return self.faults.inject_failure(p[0], p[1], p[2], p[3])
        return UNSUPPORTED

    def _arm_disarm(self, arm: float, force: float) -> int:
        if arm == 1.0:
            if self._armed:
                return ACCEPTED
            if not self.sim.landed:
                return DENIED
            if not self.prearm_ok:
                return self._refuse_arming()
            self.sim.arm()
            self.home_ned_m, self.home_set = self.readings.position_ned_m, True
            self._set_armed(True, "command")
            self._landed_since_s = self.t_s
            self._engage(self.mode)
            return ACCEPTED
        if arm == 0.0:
            if not self._armed:
                return ACCEPTED
            if not self.sim.landed and force != FORCE_MAGIC:
                self.say(SEVERITY_WARNING, "Disarming denied: not landed")
                return DENIED
            self.sim.disarm()
            self._set_armed(False, "command")
            return ACCEPTED
        return DENIED

    def _refuse_arming(self) -> int:
        """As the real ones do before their estimator is ready: PX4 says why and answers
        "temporarily rejected"; ArduCopter says "PreArm: ..." and answers "failed"."""
        if self.style is Style.PX4:
            why = "horizontal velocity unstable" if self.estimator_ready else "ekf2 not ready"
            self.say(SEVERITY_CRITICAL, f"Preflight Fail: {why}")
            return TEMPORARILY_REJECTED
        self.say(SEVERITY_CRITICAL, "PreArm: Need Position Estimate")
        return FAILED

    def request_mode(self, mode: FlightMode) -> int:
        if not supports(self.style, mode):
            return UNSUPPORTED
        if (
            self.style is Style.PX4
            and mode is FlightMode.OFFBOARD
            and self.mode is not FlightMode.OFFBOARD
            and not self._setpoints_fresh()
        ):
            self.say(SEVERITY_WARNING, "Offboard denied: no setpoints streaming")
            return TEMPORARILY_REJECTED
        self._failsafe_hold_since_s = None
        self._set_mode(mode)
        return ACCEPTED

    def _takeoff_command(self, altitude: float) -> int:
        if self.style is Style.PX4:
            # PX4: param7 is AMSL; NaN (or nonsense) means MIS_TAKEOFF_ALT above home.
            relative = altitude - amsl_m(self.home_ned_m[2]) if _finite(altitude) else math.nan
            self._takeoff_alt_m = relative if 0.0 < relative <= 10.0 else None
            return self.request_mode(FlightMode.TAKEOFF)
        # ArduCopter: NAV_TAKEOFF only in GUIDED, armed and on the ground; altitude above home.
        if self.mode is not FlightMode.OFFBOARD or not self._armed:
            return FAILED
        if not _finite(altitude) or altitude <= 0.0:
            return DENIED
        self._start_takeoff(altitude)
        return ACCEPTED

    # ----- setpoints ---------------------------------------------------------------------
    def position_target(self, target: PositionTarget) -> None:
        """A decoded SET_POSITION_TARGET_LOCAL_NED."""
        if self.style is Style.ARDUPILOT:
            # GUIDED drops targets in other modes, and on the ground until NAV_TAKEOFF.
            if self.mode is not FlightMode.OFFBOARD:
                return
            if self.sim.landed and self._takeoff_down_m is None:
                return
            self._takeoff_down_m = None
        self._last_setpoint_t_s = self.t_s
        self._target, self._attitude = target, None
        only_accel = target.position_ned_m is None and target.velocity_ned_m_s is None
        if not only_accel:
            self._accel_vel = None
        elif self._accel_vel is None:
            self._accel_vel = list(self.readings.velocity_ned_m_s)
        if self.mode is FlightMode.OFFBOARD and self._armed:
            self._apply_target(0.0)

    def attitude_target(self, target: AttitudeTarget) -> None:
        if self.style is Style.ARDUPILOT and self.mode is not FlightMode.OFFBOARD:
            return
        self._last_setpoint_t_s = self.t_s
        self._attitude, self._target = target, None
        self._accel_vel = None
        if self.mode is FlightMode.OFFBOARD and self._armed:
            self._apply_attitude()

    def _setpoints_fresh(self) -> bool:
        return self.t_s - self._last_setpoint_t_s <= self.params.get("COM_OF_LOSS_T")

    def _apply_target(self, dt_s: float) -> None:
        """Hand the current target to the simulation (dt_s > 0: a tick, for moving targets)."""
        target = self._target
        if target is None:
            self.sim.command_hold()
        elif target.position_ned_m is not None:
            self.sim.command_position(
                target.position_ned_m,
                target.velocity_ned_m_s,
                target.accel_ned_m_s2,
                target.yaw_rad,
            )
        elif target.velocity_ned_m_s is not None:
            if dt_s == 0.0:  # the simulation moves its own setpoint with the velocity
                self.sim.command_velocity(target.velocity_ned_m_s, target.yaw_rad)
        else:  # acceleration only: integrate it into a velocity
            for axis in range(3):
                self._accel_vel[axis] += target.accel_ned_m_s2[axis] * dt_s
            self.sim.command_velocity(tuple(self._accel_vel), target.yaw_rad)

    def _apply_attitude(self) -> None:
        target = self._attitude
        thrust = target.thrust
        if self.style is Style.ARDUPILOT and not int(self.params.get("GUID_OPTIONS")) & 8:
            # ArduCopter reads thrust as a climb-rate request: 0.5 holds altitude.
            climb_cmd = (thrust - 0.5) * 2.0 * self.params.get("PILOT_SPEED_UP") / 100.0
            climb = -self.readings.velocity_ned_m_s[2]
            hover = self.vehicle.hover_pwm / self.vehicle.pwm_saturation
            tilt = max(0.5, math.cos(target.roll_rad) * math.cos(target.pitch_rad))
            thrust = min(1.0, max(0.0, hover * (1.0 + 0.5 * (climb_cmd - climb)) / tilt))
        self.sim.command_attitude(target.roll_rad, target.pitch_rad, target.yaw_rad, thrust)

    # ----- modes -------------------------------------------------------------------------
    def _set_mode(self, mode: FlightMode) -> None:
        changed = mode is not self.mode
        self.mode = mode
        if changed:
            self.events.emit_at("mode", self.t_s, mode=mode_name(self.style, mode))
        if self._armed:
            self._engage(mode)

    def _engage(self, mode: FlightMode) -> None:
        """Give the simulation what `mode` means, now that we are armed (or just switched)."""
        self._rtl = None
        if mode is FlightMode.RTL:
            self._takeoff_down_m = None
            if self.sim.landed:
                self.sim.command_hold()
            else:
                position = self.readings.position_ned_m
                self._rtl = ReturnToLaunch(self.params, position, self.home_ned_m)
                self._rtl_tick(self.t_s)
        elif mode is FlightMode.LAND:
            self._takeoff_down_m = None
            if self.sim.landed:
                self.sim.command_hold()
            else:
                self.sim.command_land()
        elif mode is FlightMode.TAKEOFF:
            altitude, self._takeoff_alt_m = self._takeoff_alt_m, None
            self._start_takeoff(altitude or self.params.get("MIS_TAKEOFF_ALT"))
        elif mode is FlightMode.OFFBOARD and self._takeoff_down_m is None:
            if self._attitude is not None:
                self._apply_attitude()
            else:
                self._apply_target(0.0)
        elif mode is not FlightMode.OFFBOARD:
            self._takeoff_down_m = None
            self.sim.command_hold()

    def _start_takeoff(self, altitude_m: float) -> None:
        north, east, _ = self.readings.position_ned_m
        self._takeoff_down_m = self.home_ned_m[2] - altitude_m
        self._target = None
        yaw = self.readings.attitude_rpy_rad[2]
        self.sim.command_position((north, east, self._takeoff_down_m), None, None, yaw)

    def _set_armed(self, armed: bool, reason: str) -> None:
        if armed == self._armed:
            return
        self._armed = armed
        self.events.emit_at("armed", self.t_s, armed=armed, reason=reason)
        self.say(SEVERITY_INFO, "Armed" if armed else f"Disarmed ({reason})")
        if not armed:
            self._takeoff_down_m = None

    # ----- the tick ----------------------------------------------------------------------
    def update(self, readings: Readings, dt_s: float) -> None:
        """Advance the autopilot's own logic to the simulation's current time."""
        self.readings = readings
        if not self.home_set:
            self.home_ned_m, self.home_set = readings.position_ned_m, True
        t_s = self.t_s
        self.faults.report_scheduled()
        self._gcs_failsafe_tick(t_s)
        if self._armed and not self.sim.armed:
            landing = self.mode is FlightMode.LAND or self._rtl_landing
            self._set_armed(False, "landed" if landing else "simulation")
        if not self._armed:
            return
        if self.mode is FlightMode.RTL and self._rtl is not None:
            self._rtl_tick(t_s)
        self._track_takeoff(readings)
        if self.mode is FlightMode.OFFBOARD and self._takeoff_down_m is None:
            self._offboard_tick(t_s, dt_s)
        self._failsafe_land_tick(t_s)
        self._auto_disarm_tick(t_s)

    def _track_takeoff(self, readings: Readings) -> None:
        if self._takeoff_down_m is None:
            return
        if abs(readings.position_ned_m[2] - self._takeoff_down_m) >= TAKEOFF_REACHED_M:
            return
        north, east, _ = readings.position_ned_m
        down, self._takeoff_down_m = self._takeoff_down_m, None
        if self.mode is FlightMode.TAKEOFF:
            self._set_mode(FlightMode.HOLD)  # and hold the takeoff altitude, not where it is now
            yaw = readings.attitude_rpy_rad[2]
            self.sim.command_position((north, east, down), None, None, yaw)
        else:  # ArduCopter GUIDED holds the takeoff point until a new target arrives
            self._target = PositionTarget((north, east, down), None, None, None)
            self._last_setpoint_t_s = self.t_s

    def _offboard_tick(self, t_s: float, dt_s: float) -> None:
        if self.style is Style.PX4:
            if t_s - self._last_setpoint_t_s > self.params.get("COM_OF_LOSS_T"):
                self._failsafe("offboard_loss", FlightMode.HOLD, "Failsafe: offboard lost, hold")
                self._failsafe_hold_since_s = t_s
                return
        elif t_s - self._last_setpoint_t_s > self.params.get("GUID_TIMEOUT"):
            moving = self._attitude is not None or (
                self._target is not None and self._target.position_ned_m is None
            )
            if moving:  # ArduCopter: expired velocity / attitude targets stop the vehicle
                self._target = PositionTarget(self.readings.position_ned_m, None, None, None)
                self._attitude = None
                self.events.emit_at("failsafe", t_s, reason="guided_timeout", action="hold")
                self._apply_target(0.0)
                return
        if self._attitude is not None:
            self._apply_attitude()
        elif self._accel_vel is not None:
            self._apply_target(dt_s)

    def _failsafe(self, reason: str, mode: FlightMode, text: str) -> None:
        self.say(SEVERITY_CRITICAL, text)
        self.events.emit_at("failsafe", self.t_s, reason=reason, action=mode_name(self.style, mode))
        self._set_mode(mode)

    def _gcs_failsafe_tick(self, t_s: float) -> None:
        """ArduCopter's failsafe_gcs_on_event / _off_event: say so, then the FS_GCS_ENABLE
        action (disarm instead when landed; nothing when disarmed). The mode stays after."""
        change = self.gcs_failsafe.check(t_s)
        if change is GcsLink.RESTORED:
            self.say(SEVERITY_WARNING, "GCS Failsafe Cleared")
            self.events.emit_at("failsafe_cleared", t_s, reason="gcs")
            return
        if change is not GcsLink.LOST:
            return
        text, action = gcs_response(
            self.gcs_failsafe.action, int(self.params.get("FS_OPTIONS")), armed=self._armed,
            landed=self.sim.landed and self._takeoff_down_m is None,
            landing=self.mode is FlightMode.LAND or self._rtl_landing,
            pilot_mode=self.mode in (FlightMode.MANUAL, FlightMode.POSITION, FlightMode.HOLD),
        )  # fmt: skip
        self.say(SEVERITY_WARNING, text)
        if action == DISARM:
            self.sim.disarm()
            self._set_armed(False, "gcs_failsafe")
        elif action != NONE:
            self._failsafe_hold_since_s = None
            self._set_mode(_FAILSAFE_MODES[action])
        self.events.emit_at("failsafe", t_s, reason="gcs", action=action)

    def _rtl_tick(self, t_s: float) -> None:
        point, changed = self._rtl.step(t_s, self.readings.position_ned_m)
        if not changed:
            return
        if point is None:
            self.sim.command_land()
        else:
            self.sim.command_position(point, None, None, self.readings.attitude_rpy_rad[2])

    def _failsafe_land_tick(self, t_s: float) -> None:
        since = self._failsafe_hold_since_s
        if since is None or self.mode is not FlightMode.HOLD:
            self._failsafe_hold_since_s = None
            return
        if t_s - since >= self.params.get("SIM_OF_LAND_T"):
            self._failsafe_hold_since_s = None
            self._failsafe("offboard_loss", FlightMode.LAND, "Failsafe: offboard lost, landing")

    def _auto_disarm_tick(self, t_s: float) -> None:
        if not self.sim.landed or self._takeoff_down_m is not None or self._commanded_up():
            self._landed_since_s = None
            return
        if self._landed_since_s is None:
            self._landed_since_s = t_s
        name = "COM_DISARM_PRFLT" if self.style is Style.PX4 else "DISARM_DELAY"
        delay = self.params.get(name)
        if delay > 0 and t_s - self._landed_since_s >= delay:
            self.sim.disarm()
            self._set_armed(False, "auto_disarm")

    def _commanded_up(self) -> bool:
        """An offboard target above the vehicle means it is about to lift off: no auto-disarm."""
        if self.mode is not FlightMode.OFFBOARD or self._target is None:
            return self.mode is FlightMode.OFFBOARD and self._attitude is not None
        pos = self._target.position_ned_m
        return pos is not None and pos[2] < self.readings.position_ned_m[2] - 0.05
