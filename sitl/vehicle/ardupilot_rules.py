"""ArduCopter's rules, as qball-sitl imitates ArduCopter (GCS_MAVLink_Copter.cpp, mode.cpp,
mode_guided.cpp, events.cpp).

GUIDED takes setpoints only in GUIDED, and on the ground only after NAV_TAKEOFF (param7 above
home, in GUIDED and armed); velocity, acceleration and attitude targets expire after
GUID_TIMEOUT; SET_ATTITUDE_TARGET's thrust is a climb-rate request; arming waits for the
position estimate; the GCS failsafe (gcs_failsafe.py) and RTL (rtl.py). Simulated seconds.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.vehicle.gcs_failsafe import DISARM, NONE, GcsFailsafe, GcsLink, response
from sitl.vehicle.mavconst import (
    ACCEPTED,
    DENIED,
    FAILED,
    SEVERITY_CRITICAL,
    SEVERITY_WARNING,
    UNSUPPORTED,
)
from sitl.vehicle.modes import FlightMode, Style, base_mode, supports
from sitl.vehicle.params import ParamTable
from sitl.vehicle.px4_rules import (
    ESTIMATOR_FLAGS_READY,
    ESTIMATOR_FLAGS_WAITING,
    MAV_STATE_ACTIVE,
    MAV_STATE_STANDBY,
    UNASKED_RATES_HZ,
)
from sitl.vehicle.setpoints import PositionTarget

if TYPE_CHECKING:
    from sitl.vehicle.autopilot import SimulatedAutopilot

GUID_OPTIONS_USE_THRUST = 8  # bit 3: SET_ATTITUDE_TARGET thrust is thrust, not a climb rate
_FAILSAFE_MODES = {"RTL": FlightMode.RTL, "LAND": FlightMode.LAND, "BRAKE": FlightMode.HOLD}


def _finite(value) -> bool:
    return value is not None and math.isfinite(value)


class ArduCopterRules:
    style = Style.ARDUPILOT
    position_setpoints_lift_off = True
    setpoints_end_takeoff = True  # a target in GUIDED replaces the take-off's
    version = (4, 5, 0)
    capabilities_extra = mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    unasked_rates_hz = UNASKED_RATES_HZ
    start_up_rates_hz = {
        mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT: 1.0,
        mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    }
    lacks_messages = frozenset()
    interval_refusal = UNSUPPORTED
    request_refusal = UNSUPPORTED  # REQUEST_MESSAGE of a message it does not send
    announces_home = False

    def __init__(self, params: ParamTable):
        self.gcs_failsafe = GcsFailsafe(params)

    # --- arming, modes and commands --------------------------------------------------------
    def prearm_ok(self, vehicle: SimulatedAutopilot) -> bool:
        return vehicle.estimator_ready

    def arming_refusal(self, vehicle: SimulatedAutopilot) -> int | None:
        if vehicle.estimator_ready:
            return None
        vehicle.say(SEVERITY_CRITICAL, "PreArm: Need Position Estimate")
        return FAILED

    def disarm_refusal(self, vehicle: SimulatedAutopilot) -> int:
        vehicle.say(SEVERITY_WARNING, "Disarming denied: not landed")
        return DENIED

    def arming_text(self, armed: bool, reason: str) -> str:
        return "Armed" if armed else f"Disarmed ({reason})"

    def mode_request(self, vehicle: SimulatedAutopilot, mode: FlightMode) -> int:
        return ACCEPTED if supports(Style.ARDUPILOT, mode) else UNSUPPORTED

    def undecoded_mode_result(self, base_mode: float) -> int:
        return UNSUPPORTED

    def takeoff_command(self, vehicle: SimulatedAutopilot, altitude: float) -> int:
        """NAV_TAKEOFF only in GUIDED, armed; param7 above home."""
        if vehicle.mode is not FlightMode.OFFBOARD or not vehicle.armed:
            return FAILED
        if not _finite(altitude) or altitude <= 0.0:
            return DENIED
        vehicle.start_takeoff(altitude)
        return ACCEPTED

    def other_command(self, vehicle: SimulatedAutopilot, command_id: int, p) -> int:
        return UNSUPPORTED

    # --- setpoints -------------------------------------------------------------------------
    def accepts_setpoint(self, vehicle: SimulatedAutopilot, target) -> bool:
        """Only in GUIDED; a position target on the ground waits for NAV_TAKEOFF (dropped)."""
        if vehicle.mode is not FlightMode.OFFBOARD:
            return False
        return not (isinstance(target, PositionTarget) and vehicle.takeoff.on_ground)

    def invalid_setpoint(self, vehicle: SimulatedAutopilot) -> None:
        """Dropped."""

    def collective_thrust(self, vehicle: SimulatedAutopilot, target) -> float:
        """SET_ATTITUDE_TARGET thrust: a climb-rate request (0.5 holds) unless GUID_OPTIONS
        says thrust."""
        params = vehicle.params
        if int(params.get("GUID_OPTIONS")) & GUID_OPTIONS_USE_THRUST:
            return target.thrust
        climb_cmd = (target.thrust - 0.5) * 2.0 * params.get("PILOT_SPEED_UP") / 100.0
        climb = -vehicle.readings.velocity_ned_m_s[2]
        hover = vehicle.vehicle.hover_pwm / vehicle.vehicle.pwm_saturation
        tilt = max(0.5, math.cos(target.roll_rad) * math.cos(target.pitch_rad))
        return min(1.0, max(0.0, hover * (1.0 + 0.5 * (climb_cmd - climb)) / tilt))

    def setpoints_expired(self, vehicle: SimulatedAutopilot, t_s: float) -> bool:
        """GUID_TIMEOUT: expired velocity, acceleration or attitude targets stop the vehicle;
        a position target is held for ever."""
        if vehicle.setpoints_fresh(vehicle.params.get("GUID_TIMEOUT")):
            return False
        target = vehicle.target
        moving = vehicle.attitude is not None or (
            target is not None and target.position_ned_m is None
        )
        if not moving:
            return False
        vehicle.hold_here()
        vehicle.events.emit_at("failsafe", t_s, reason="guided_timeout", action="hold")
        return True

    # --- failsafes and timers --------------------------------------------------------------
    def heard_from_gcs(self, system_id: int, t_s: float) -> None:
        self.gcs_failsafe.heard(system_id, t_s)

    def link_tick(self, vehicle: SimulatedAutopilot, t_s: float) -> None:
        """failsafe_gcs_on_event / _off_event: say so, then the FS_GCS_ENABLE action (disarm
        instead when landed; nothing when disarmed). The mode stays after."""
        change = self.gcs_failsafe.check(t_s)
        if change is GcsLink.RESTORED:
            vehicle.say(SEVERITY_WARNING, "GCS Failsafe Cleared")
            vehicle.events.emit_at("failsafe_cleared", t_s, reason="gcs")
            return
        if change is not GcsLink.LOST:
            return
        pilot_mode = vehicle.mode in (FlightMode.MANUAL, FlightMode.POSITION, FlightMode.HOLD)
        text, action = response(
            self.gcs_failsafe.action, int(vehicle.params.get("FS_OPTIONS")),
            armed=vehicle.armed, landed=vehicle.takeoff.on_ground, landing=vehicle.landing,
            pilot_mode=pilot_mode,
        )  # fmt: skip
        vehicle.say(SEVERITY_WARNING, text)
        if action == DISARM:
            vehicle.disarm("gcs_failsafe")
        elif action != NONE:
            vehicle.set_mode(_FAILSAFE_MODES[action])
        vehicle.events.emit_at("failsafe", t_s, reason="gcs", action=action)

    def failsafe_tick(self, vehicle: SimulatedAutopilot, t_s: float) -> None:
        pass

    def disarm_delay_s(self, params: ParamTable) -> float:
        return params.get("DISARM_DELAY")

    # --- on the link -----------------------------------------------------------------------
    def heartbeat_state(self, vehicle: SimulatedAutopilot) -> tuple[int, int]:
        armed = vehicle.armed
        return base_mode(armed), MAV_STATE_ACTIVE if armed else MAV_STATE_STANDBY

    def estimator_flags(self, ready: bool) -> int:
        return ESTIMATOR_FLAGS_READY if ready else ESTIMATOR_FLAGS_WAITING

    def sends_position(self, vehicle: SimulatedAutopilot) -> bool:
        return vehicle.estimator_ready  # no local or global position until the EKF uses GPS

    def data_stream(self, stream_id: int) -> tuple[int, ...]:
        return ()
