"""Telemetry messages the vehicle streams, built from one tick's sensor readings (NED / FRD).

Position is motion capture (SYS_STATUS says VISION_POSITION, no GPS); GLOBAL_POSITION_INT and
HOME_POSITION place the local frame at a fixed geodetic origin so that map views work.
With an estimator start-up delay (autopilot.estimator_ready_s) it reports, until then, what the
real ones report while their EKF waits: ESTIMATOR_STATUS (PX4) or EKF_STATUS_REPORT (ArduPilot)
flags without a horizontal position, no pre-arm health bit, GPS_RAW_INT without a fix, and in
ArduPilot style no LOCAL_POSITION_NED / GLOBAL_POSITION_INT at all. Where the autopilots differ
the builders ask the vehicle's rules (rules.py); which messages go when is the endpoint's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from qball_gcs.core.params import VehicleParams
from qball_gcs.shared.rotations import quaternion_from_euler
from sitl.vehicle.clock import time_boot_ms
from sitl.vehicle.geo import ORIGIN_ALT_M, geodetic_e7_mm
from sitl.vehicle.modes import custom_mode

if TYPE_CHECKING:
    from sitl.vehicle.autopilot import SimulatedAutopilot
    from sitl.vehicle.rules import AutopilotRules

MAV_TYPE_QUADROTOR = 2
_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
)
_UID = 0x51424C4C58340001  # "QBLLX4" + serial 1
_GAUSS_NORTH = 0.2  # the magnetometer's horizontal field [gauss], pointing north
STANDARD_GRAVITY_M_S2 = 9.80665  # what a milli-g is of


@dataclass
class TelemetryContext:
    """What the builders read besides the sensors: the vehicle's parameters and, for all but
    the four streams of a log without an autopilot (flight_log.py), its autopilot and rules."""

    vehicle: VehicleParams
    autopilot: SimulatedAutopilot | None
    rules: AutopilotRules | None
    link_errors: int = 0


def heartbeat(ctx: TelemetryContext, readings):
    ap, rules = ctx.autopilot, ctx.rules
    flags, state = rules.heartbeat_state(ap)
    return mavlink.MAVLink_heartbeat_message(
        MAV_TYPE_QUADROTOR, rules.style.mav_autopilot, flags, custom_mode(rules.style, ap.mode),
        state, 3,
    )  # fmt: skip


def sys_status(ctx: TelemetryContext, readings):
    errors = min(ctx.link_errors, 0xFFFF)
    prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    health = _SENSORS if ctx.autopilot.prearm_ok else _SENSORS & ~prearm
    return mavlink.MAVLink_sys_status_message(
        _SENSORS, _SENSORS, health, 100, 11100, -1, -1, 0, errors, 0, 0, 0, 0
    )


def _estimator_flags(ctx: TelemetryContext) -> int:
    return ctx.rules.estimator_flags(ctx.autopilot.estimator_ready)


def _position_held_back(ctx: TelemetryContext) -> bool:
    """ArduCopter sends no local or global position until its EKF uses GPS."""
    return ctx.rules is not None and not ctx.rules.sends_position(ctx.autopilot)


def estimator_status(ctx: TelemetryContext, readings):
    ready = ctx.autopilot.estimator_ready
    ratio, accuracy = (0.1, 0.3) if ready else (math.nan, math.nan)
    return mavlink.MAVLink_estimator_status_message(
        int(readings.t_s * 1e6), _estimator_flags(ctx), ratio, ratio, 0.05, 0.0, 0.0, 0.0,
        accuracy, 0.3,
    )  # fmt: skip


def ekf_status_report(ctx: TelemetryContext, readings):
    variance = 0.1 if ctx.autopilot.estimator_ready else 1.0
    return mavlink.MAVLink_ekf_status_report_message(
        _estimator_flags(ctx), variance, variance, 0.05, 0.05, 0.0
    )


def gps_raw_int(ctx: TelemetryContext, readings):
    """The simulated "GPS" of a vehicle with a start-up delay: no fix until the EKF is ready."""
    n, e, d = (float(v) for v in readings.position_ned_m)
    lat, lon, alt = geodetic_e7_mm(n, e, d)
    fix, satellites = (3, 12) if ctx.autopilot.estimator_ready else (1, 4)
    return mavlink.MAVLink_gps_raw_int_message(
        int(readings.t_s * 1e6), fix, lat, lon, alt, 70, 100, 0, 0, satellites
    )


def extended_sys_state(ctx: TelemetryContext, readings):
    return mavlink.MAVLink_extended_sys_state_message(0, ctx.autopilot.landed_state())


def local_position_ned(ctx: TelemetryContext, readings):
    if _position_held_back(ctx):
        return None
    n, e, d = (float(v) for v in readings.position_ned_m)
    vn, ve, vd = (float(v) for v in readings.velocity_ned_m_s)
    return mavlink.MAVLink_local_position_ned_message(
        time_boot_ms(readings.t_s), n, e, d, vn, ve, vd
    )


def attitude(ctx: TelemetryContext, readings):
    roll, pitch, yaw = (float(v) for v in readings.attitude_rpy_rad)
    p, q, r = (float(v) for v in readings.body_rates_frd_rad_s)
    return mavlink.MAVLink_attitude_message(time_boot_ms(readings.t_s), roll, pitch, yaw, p, q, r)


def attitude_quaternion(ctx: TelemetryContext, readings):
    quat = quaternion_from_euler(*(float(v) for v in readings.attitude_rpy_rad))
    p, q, r = (float(v) for v in readings.body_rates_frd_rad_s)
    return mavlink.MAVLink_attitude_quaternion_message(
        time_boot_ms(readings.t_s), *quat, p, q, r, (0, 0, 0, 0)
    )


def highres_imu(ctx: TelemetryContext, readings):
    ax, ay, az = (float(v) for v in readings.specific_force_frd_m_s2)
    gx, gy, gz = (float(v) for v in readings.body_rates_frd_rad_s)
    yaw = float(readings.attitude_rpy_rad[2])
    # A horizontal field pointing north, seen in the body frame (level flight).
    mx, my = _GAUSS_NORTH * math.cos(yaw), -_GAUSS_NORTH * math.sin(yaw)
    altitude = ORIGIN_ALT_M - float(readings.position_ned_m[2])
    pressure_hpa = 1013.25 * (1.0 - 2.25577e-5 * altitude) ** 5.25588
    return mavlink.MAVLink_highres_imu_message(
        int(readings.t_s * 1e6), ax, ay, az, gx, gy, gz, mx, my, 0.45,
        pressure_hpa, 0.0, altitude, 25.0, 0x1FFF, 0,
    )  # fmt: skip


def servo_output_raw(ctx: TelemetryContext, readings):
    pwm_us = [int(round(ctx.vehicle.pwm_to_us(float(v)))) for v in readings.motor_pwm_cmd]
    pwm_us = [min(65535, max(0, v)) for v in pwm_us]
    return mavlink.MAVLink_servo_output_raw_message(
        int(readings.t_s * 1e6) & 0xFFFFFFFF, 0, *pwm_us, 0, 0, 0, 0
    )


def global_position_int(ctx: TelemetryContext, readings):
    if _position_held_back(ctx):
        return None
    n, e, d = (float(v) for v in readings.position_ned_m)
    vn, ve, vd = (float(v) for v in readings.velocity_ned_m_s)
    lat, lon, alt = geodetic_e7_mm(n, e, d)
    relative_mm = int((ctx.autopilot.home_ned_m[2] - d) * 1000)
    heading = int(math.degrees(float(readings.attitude_rpy_rad[2])) % 360.0 * 100)
    return mavlink.MAVLink_global_position_int_message(
        time_boot_ms(readings.t_s), lat, lon, alt, relative_mm,
        int(vn * 100), int(ve * 100), int(vd * 100), heading,
    )  # fmt: skip


def home_position(ctx: TelemetryContext, readings):
    n, e, d = ctx.autopilot.home_ned_m
    lat, lon, alt = geodetic_e7_mm(n, e, d)
    return mavlink.MAVLink_home_position_message(
        lat, lon, alt, n, e, d, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, int(readings.t_s * 1e6)
    )


def _int16(value: float) -> int:
    return min(32767, max(-32768, int(round(value))))


def raw_imu(ctx: TelemetryContext, readings):
    """ArduPilot's RAW_IMU: accelerations in mG (of standard gravity), rates in mrad/s, the
    field in mgauss (FRD), 25 degC."""
    ax, ay, az = (_int16(float(v) / STANDARD_GRAVITY_M_S2 * 1000.0)
                  for v in readings.specific_force_frd_m_s2)  # fmt: skip
    gx, gy, gz = (_int16(float(v) * 1000.0) for v in readings.body_rates_frd_rad_s)
    yaw = float(readings.attitude_rpy_rad[2])
    mx, my = _int16(_GAUSS_NORTH * 1e3 * math.cos(yaw)), _int16(-_GAUSS_NORTH * 1e3 * math.sin(yaw))
    return mavlink.MAVLink_raw_imu_message(
        int(readings.t_s * 1e6), ax, ay, az, gx, gy, gz, mx, my, 450, 0, 2500
    )


def vfr_hud(ctx: TelemetryContext, readings):
    """Ground speed as air speed (still air), heading [deg], throttle [%], AMSL altitude [m]."""
    vn, ve, vd = (float(v) for v in readings.velocity_ned_m_s)
    heading = int(round(math.degrees(float(readings.attitude_rpy_rad[2])))) % 360
    pwm = [float(v) for v in readings.motor_pwm_cmd]
    throttle = int(round(100.0 * sum(pwm) / len(pwm) / ctx.vehicle.pwm_saturation))
    altitude = ORIGIN_ALT_M - float(readings.position_ned_m[2])
    speed = math.hypot(vn, ve)
    return mavlink.MAVLink_vfr_hud_message(speed, speed, heading, throttle, altitude, -vd)


def autopilot_version(ctx: TelemetryContext, readings):
    major, minor, patch = ctx.rules.version
    version = major << 24 | minor << 16 | patch << 8 | 255  # 255 = FIRMWARE_VERSION_TYPE_OFFICIAL
    return mavlink.MAVLink_autopilot_version_message(
        _CAPABILITIES | ctx.rules.capabilities_extra, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
        0, 0, _UID,
    )  # fmt: skip


BUILDERS = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: estimator_status,
    mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT: ekf_status_report,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    mavlink.MAVLINK_MSG_ID_RAW_IMU: raw_imu,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
}
