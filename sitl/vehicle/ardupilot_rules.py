"""ArduCopter's rules, as qball-sitl imitates ArduCopter (GCS_MAVLink_Copter.cpp, mode.cpp,
mode_guided.cpp, AP_Arming_Copter.cpp, events.cpp), checked against a real ArduCopter 4.7 SITL.

GUIDED takes setpoints only in GUIDED, and on the ground only after NAV_TAKEOFF (param7 above
home; refused when disarmed, flying or not upwards); entering GUIDED, or a setpoint it cannot
use, holds the vehicle where it is; velocity, acceleration and attitude targets expire after
GUID_TIMEOUT; SET_ATTITUDE_TARGET's thrust is a climb-rate request; arming in a
mode that needs a position waits for the estimate ("Arm: Need Position Estimate"), other modes
arm without, and armed it refuses to switch into one ("requires position"); refusals answer
"failed"; the GCS failsafe (gcs_failsafe.py) and RTL (rtl.py); only HEARTBEAT is sent unasked
(and HOME_POSITION when home is set, HEARTBEAT at once when the mode changes), REQUEST_DATA_STREAM
and SET_MESSAGE_INTERVAL start the rest. Simulated seconds.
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
from sitl.vehicle.modes import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    FlightMode,
    Style,
    mode_name,
    supports,
)
from sitl.vehicle.params import ParamTable
from sitl.vehicle.setpoints import PositionTarget

if TYPE_CHECKING:
    from sitl.vehicle.autopilot import SimulatedAutopilot

CMD_NAV_LOITER_UNLIM, CMD_NAV_RETURN_TO_LAUNCH = 17, 20
GUID_OPTIONS_USE_THRUST = 8  # bit 3: SET_ATTITUDE_TARGET thrust is thrust, not a climb rate
# Modes whose requires_GPS() is true: arming in them, or switching to them armed, needs a
# position estimate.
_NEEDS_POSITION = frozenset(
    {FlightMode.OFFBOARD, FlightMode.POSITION, FlightMode.HOLD, FlightMode.RTL}
)
# ... and those that run the horizontal position controller, armed or not (HEARTBEAT's
# GUIDED_ENABLED bit: 89 in GUIDED disarmed, 217 armed, 81 in STABILIZE).
_POSITION_CONTROLLED = _NEEDS_POSITION | {FlightMode.LAND}
# GCS_MAVLINK_Copter::base_mode: STABILIZE_ENABLED and MANUAL_INPUT_ENABLED always.
_BASE_MODE = (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
)
MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL = 3, 4, 5
# EKF_STATUS_REPORT flags of ArduCopter 4.7 SITL: attitude, velocity and vertical position in
# constant-position mode while it waits for GPS; then the horizontal position (relative,
# absolute) and the predicted ones too.
EKF_FLAGS_WAITING = 0x00A7
EKF_FLAGS_READY = 0x033F
_M = mavlink
# REQUEST_DATA_STREAM groups (ArduCopter's STREAM_*_msgs), of the messages qball-sitl builds.
# EXTENDED_SYS_STATE, HIGHRES_IMU and HOME_POSITION are in none: SET_MESSAGE_INTERVAL only.
DATA_STREAMS = {
    _M.MAV_DATA_STREAM_RAW_SENSORS: (_M.MAVLINK_MSG_ID_RAW_IMU,),
    _M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        _M.MAVLINK_MSG_ID_SYS_STATUS, _M.MAVLINK_MSG_ID_GPS_RAW_INT,
    ),
    _M.MAV_DATA_STREAM_RC_CHANNELS: (_M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,),
    _M.MAV_DATA_STREAM_POSITION: (
        _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, _M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    ),
    _M.MAV_DATA_STREAM_EXTRA1: (_M.MAVLINK_MSG_ID_ATTITUDE,),
    _M.MAV_DATA_STREAM_EXTRA2: (_M.MAVLINK_MSG_ID_VFR_HUD,),
    _M.MAV_DATA_STREAM_EXTRA3: (_M.MAVLINK_MSG_ID_EKF_STATUS_REPORT,),
}  # fmt: skip
_FAILSAFE_MODES = {"RTL": FlightMode.RTL, "LAND": FlightMode.LAND, "BRAKE": FlightMode.HOLD}


def _finite(value) -> bool:
    return value is not None and math.isfinite(value)


class ArduCopterRules:
    style = Style.ARDUPILOT
    position_setpoints_lift_off = False  # landed, GUIDED flies no target until NAV_TAKEOFF
    setpoints_end_takeoff = True  # a target in GUIDED replaces the take-off's
    offboard_entry_holds = True  # GUIDED's init: hold where it is
    version = (4, 5, 0)
    capabilities_extra = 0  # no parameter-encoding bit (4.7 sets none; it casts)
    unasked_rates_hz = {mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0}  # the rest only when asked
    start_up_rates_hz: dict[int, float] = {}
    lacks_messages = frozenset({mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS})  # PX4's
    interval_refusal = DENIED
    request_refusal = FAILED  # REQUEST_MESSAGE of a message it does not send
    announces_changes = True  # HOME_POSITION when home is set, HEARTBEAT when the mode changes

    def __init__(self, params: ParamTable):
        self.gcs_failsafe = GcsFailsafe(params)

    # --- arming, modes and commands --------------------------------------------------------
    def prearm_ok(self, vehicle: SimulatedAutopilot) -> bool:
        return vehicle.estimator_ready

    def arming_refusal(self, vehicle: SimulatedAutopilot) -> int | None:
        if vehicle.estimator_ready or vehicle.mode not in _NEEDS_POSITION:
            return None
        vehicle.say(SEVERITY_CRITICAL, "Arm: Need Position Estimate")
        return FAILED

    def disarm_refusal(self, vehicle: SimulatedAutopilot) -> int:
        return FAILED  # flying and not forced: refused without a word

    def arming_text(self, armed: bool, reason: str) -> str:
        return "Arming motors" if armed else "Disarming motors"

    def mode_request(self, vehicle: SimulatedAutopilot, mode: FlightMode) -> int:
        """Copter::set_mode: disarmed, any mode; armed, the ones needing a position only with
        one."""
        if not supports(Style.ARDUPILOT, mode):
            return FAILED
        if vehicle.armed and mode in _NEEDS_POSITION and not vehicle.estimator_ready:
            name = mode_name(Style.ARDUPILOT, mode)
            vehicle.say(SEVERITY_WARNING, f"Mode change to {name} failed: requires position")
            return FAILED
        return ACCEPTED

    def undecoded_mode_result(self, vehicle: SimulatedAutopilot, base_mode, number) -> int:
        """_set_mode_common: an unknown mode number fails; no custom-mode bit is denied."""
        if not (_finite(base_mode) and int(base_mode) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
            return DENIED
        if _finite(number) and number == int(number):
            vehicle.say(SEVERITY_WARNING, f"No such mode {int(number)}")
        return FAILED

    def takeoff_command(self, vehicle: SimulatedAutopilot, altitude: float) -> int:
        """Mode::do_user_takeoff: in GUIDED, armed, landed, and upwards (param7 above home)."""
        if vehicle.mode is not FlightMode.OFFBOARD or not vehicle.armed:
            return FAILED
        if not _finite(altitude):
            return DENIED
        if not vehicle.sim.landed or altitude <= 0.0:  # land_complete: until it lifts off
            return FAILED  # "can't takeoff again", "can't takeoff downwards"
        vehicle.start_takeoff(altitude)
        return ACCEPTED

    def other_command(self, vehicle: SimulatedAutopilot, command_id: int, p) -> int:
        if command_id == CMD_NAV_RETURN_TO_LAUNCH:
            return vehicle.request_mode(FlightMode.RTL)
        if command_id == CMD_NAV_LOITER_UNLIM:
            return vehicle.request_mode(FlightMode.POSITION)
        return UNSUPPORTED

    # --- setpoints -------------------------------------------------------------------------
    def accepts_setpoint(self, vehicle: SimulatedAutopilot, target) -> bool:
        """Only in GUIDED; a position target on the ground waits for NAV_TAKEOFF (dropped)."""
        if vehicle.mode is not FlightMode.OFFBOARD:
            return False
        return not (isinstance(target, PositionTarget) and vehicle.takeoff.on_ground)

    def invalid_setpoint(self, vehicle: SimulatedAutopilot) -> None:
        """mode_guided.init(true): a target it cannot use stops the vehicle where it is."""
        if vehicle.mode is not FlightMode.OFFBOARD or not vehicle.armed:
            return
        if vehicle.takeoff.on_ground:
            return
        vehicle.takeoff.end(vehicle.sim.landed)
        vehicle.hold_here()

    def collective_thrust(self, vehicle: SimulatedAutopilot, target) -> float:
        """SET_ATTITUDE_TARGET thrust: a climb-rate request (0.5 holds; 1 climbs at
        WPNAV_SPEED_UP, 0 descends at WPNAV_SPEED_DN) unless GUID_OPTIONS says thrust."""
        params = vehicle.params
        if int(params.get("GUID_OPTIONS")) & GUID_OPTIONS_USE_THRUST:
            return target.thrust
        offset = target.thrust - 0.5
        speed_cm_s = params.get("WPNAV_SPEED_UP" if offset > 0 else "WPNAV_SPEED_DN")
        climb_cmd = offset * 2.0 * speed_cm_s / 100.0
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
        """(base_mode, system_status) as GCS_MAVLINK_Copter: GUIDED_ENABLED while the position
        controller runs; CRITICAL in a failsafe, STANDBY on the ground, else ACTIVE."""
        flags = _BASE_MODE
        if vehicle.armed:
            flags |= MAV_MODE_FLAG_SAFETY_ARMED
        if vehicle.mode in _POSITION_CONTROLLED:
            flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.gcs_failsafe.active:
            return flags, MAV_STATE_CRITICAL
        landed = not vehicle.armed or vehicle.sim.landed  # land_complete, until it lifts off
        return flags, MAV_STATE_STANDBY if landed else MAV_STATE_ACTIVE

    def estimator_flags(self, ready: bool) -> int:
        return EKF_FLAGS_READY if ready else EKF_FLAGS_WAITING

    def sends_position(self, vehicle: SimulatedAutopilot) -> bool:
        return vehicle.estimator_ready  # no local or global position until the EKF uses GPS

    def data_stream(self, stream_id: int) -> tuple[int, ...]:
        """The messages of a REQUEST_DATA_STREAM group (MAV_DATA_STREAM_ALL: every group)."""
        if stream_id == mavlink.MAV_DATA_STREAM_ALL:
            return tuple(msg_id for group in DATA_STREAMS.values() for msg_id in group)
        return DATA_STREAMS.get(stream_id, ())
