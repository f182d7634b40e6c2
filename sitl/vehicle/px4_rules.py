"""PX4's rules, as qball-sitl imitates PX4 v1.15 (commander, offboard, navigator).

OFFBOARD only with setpoints already streaming; setpoints that stop for COM_OF_LOSS_T make it
hold, and SIM_OF_LAND_T later land; NAV_TAKEOFF flies AUTO.TAKEOFF to an AMSL altitude (param7,
NaN for MIS_TAKEOFF_ALT) and holds there; arming waits for the estimator and then about 1.5 s
more (SIH seen so); it streams its telemetry unasked. Simulated seconds.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.vehicle.geo import amsl_m
from sitl.vehicle.mavconst import (
    ACCEPTED,
    DENIED,
    SEVERITY_CRITICAL,
    SEVERITY_WARNING,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
)
from sitl.vehicle.modes import FlightMode, Style, base_mode, supports
from sitl.vehicle.params import ParamTable

if TYPE_CHECKING:
    from sitl.vehicle.autopilot import SimulatedAutopilot

PREARM_LAG_S = 1.5  # PX4 SIH: arming accepted about 1.5 s after the estimator flags turn good
MAX_TAKEOFF_M = 10.0  # a NAV_TAKEOFF altitude above this over home falls back to MIS_TAKEOFF_ALT
MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
# ESTIMATOR_STATUS flags as PX4 SIH sent them: vertical only in constant-position mode; then
# attitude, velocity, position (relative and absolute) and the predicted position.
ESTIMATOR_FLAGS_WAITING = 0x00E4
ESTIMATOR_FLAGS_READY = 0x037F
# Streams [Hz] on simulated time, unasked; SET_MESSAGE_INTERVAL changes them per message.
UNASKED_RATES_HZ = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.0,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 20.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.2,
}
# Besides those, while the estimator starts up (a vehicle started with an estimator delay).
START_UP_RATES_HZ = {
    mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
}


class Px4Rules:
    style = Style.PX4
    position_setpoints_lift_off = True
    setpoints_end_takeoff = False  # a setpoint waits for OFFBOARD; AUTO.TAKEOFF flies on
    offboard_entry_holds = False  # OFFBOARD flies the setpoints streamed before the switch
    version = (1, 15, 0)
    capabilities_extra = mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    unasked_rates_hz = UNASKED_RATES_HZ
    start_up_rates_hz = START_UP_RATES_HZ
    lacks_messages = frozenset()
    interval_refusal = UNSUPPORTED
    request_refusal = UNSUPPORTED  # REQUEST_MESSAGE of a message it does not send
    announces_changes = False  # it streams HOME_POSITION and HEARTBEAT

    def __init__(self) -> None:
        self._hold_since_s: float | None = None  # offboard lost: holding since, then land

    # --- arming, modes and commands --------------------------------------------------------
    def prearm_ok(self, vehicle: SimulatedAutopilot) -> bool:
        lag = PREARM_LAG_S if vehicle.estimator_ready_s > 0 else 0.0
        return vehicle.t_s >= vehicle.estimator_ready_s + lag

    def arming_refusal(self, vehicle: SimulatedAutopilot) -> int | None:
        """As PX4 before its estimator is ready: says why, answers "temporarily rejected"."""
        if self.prearm_ok(vehicle):
            return None
        why = "horizontal velocity unstable" if vehicle.estimator_ready else "ekf2 not ready"
        vehicle.say(SEVERITY_CRITICAL, f"Preflight Fail: {why}")
        return TEMPORARILY_REJECTED

    def disarm_refusal(self, vehicle: SimulatedAutopilot) -> int:
        vehicle.say(SEVERITY_WARNING, "Disarming denied: not landed")
        return DENIED

    def arming_text(self, armed: bool, reason: str) -> str:
        return "Armed" if armed else f"Disarmed ({reason})"

    def mode_request(self, vehicle: SimulatedAutopilot, mode: FlightMode) -> int:
        if not supports(Style.PX4, mode):
            return UNSUPPORTED
        switching_in = mode is FlightMode.OFFBOARD and vehicle.mode is not FlightMode.OFFBOARD
        if switching_in and not vehicle.setpoints_fresh(vehicle.params.get("COM_OF_LOSS_T")):
            vehicle.say(SEVERITY_WARNING, "Offboard denied: no setpoints streaming")
            return TEMPORARILY_REJECTED
        self._hold_since_s = None  # the operator decides now, not the offboard-loss timer
        return ACCEPTED

    def undecoded_mode_result(self, vehicle: SimulatedAutopilot, base_mode, number) -> int:
        return UNSUPPORTED

    def takeoff_command(self, vehicle: SimulatedAutopilot, altitude: float) -> int:
        """param7 is AMSL; NaN (or nonsense) means MIS_TAKEOFF_ALT above home."""
        finite = altitude is not None and math.isfinite(altitude)
        relative = altitude - amsl_m(vehicle.home_ned_m[2]) if finite else math.nan
        return vehicle.takeoff_mode(relative if 0.0 < relative <= MAX_TAKEOFF_M else None)

    def other_command(self, vehicle: SimulatedAutopilot, command_id: int, p) -> int:
        return UNSUPPORTED

    # --- setpoints -------------------------------------------------------------------------
    def accepts_setpoint(self, vehicle: SimulatedAutopilot, target) -> bool:
        return True  # kept in any mode: OFFBOARD needs them streaming before the switch

    def invalid_setpoint(self, vehicle: SimulatedAutopilot) -> None:
        """Dropped: the last valid setpoint stays."""

    def collective_thrust(self, vehicle: SimulatedAutopilot, target) -> float:
        return target.thrust  # normalised collective thrust

    def setpoints_expired(self, vehicle: SimulatedAutopilot, t_s: float) -> bool:
        """Offboard loss (COM_OF_LOSS_T): hold, and land SIM_OF_LAND_T later."""
        if vehicle.setpoints_fresh(vehicle.params.get("COM_OF_LOSS_T")):
            return False
        vehicle.fail_safe("offboard_loss", FlightMode.HOLD, "Failsafe: offboard lost, hold")
        self._hold_since_s = t_s
        return True

    # --- failsafes and timers --------------------------------------------------------------
    def heard_from_gcs(self, system_id: int, t_s: float) -> None:
        """PX4's data-link loss is not simulated."""

    def link_tick(self, vehicle: SimulatedAutopilot, t_s: float) -> None:
        pass

    def failsafe_tick(self, vehicle: SimulatedAutopilot, t_s: float) -> None:
        since = self._hold_since_s
        if since is None or vehicle.mode is not FlightMode.HOLD:
            self._hold_since_s = None
            return
        if t_s - since >= vehicle.params.get("SIM_OF_LAND_T"):
            self._hold_since_s = None
            text = "Failsafe: offboard lost, landing"
            vehicle.fail_safe("offboard_loss", FlightMode.LAND, text)

    def disarm_delay_s(self, params: ParamTable) -> float:
        return params.get("COM_DISARM_PRFLT")

    # --- on the link -----------------------------------------------------------------------
    def heartbeat_state(self, vehicle: SimulatedAutopilot) -> tuple[int, int]:
        """(base_mode, system_status)."""
        armed = vehicle.armed
        return base_mode(armed), MAV_STATE_ACTIVE if armed else MAV_STATE_STANDBY

    def estimator_flags(self, ready: bool) -> int:
        return ESTIMATOR_FLAGS_READY if ready else ESTIMATOR_FLAGS_WAITING

    def sends_position(self, vehicle: SimulatedAutopilot) -> bool:
        return True  # PX4 sends its (dead-reckoned) position before the estimator is good

    def data_stream(self, stream_id: int) -> tuple[int, ...]:
        return ()  # REQUEST_DATA_STREAM is ArduPilot's
