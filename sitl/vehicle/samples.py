"""Telemetry samples straight from sensor readings: what qball-gcs's codec decodes from the
messages `sitl.vehicle.telemetry` builds, without building them.

For the in-process lockstep flight (sitl/flight.py), where nothing crosses a link: the four
streams the fault pipeline and the flight machine read, at 50 Hz each, cost about a fifth of a
campaign flight through message objects and the codec. The values are the same to the bit (a
test holds every stream equal to build + decode, and within float32 rounding of a packed and
parsed MAVLink frame): the time stamps go through the same integer milliseconds or
microseconds, the motor outputs through the same whole ESC microseconds.
"""

from __future__ import annotations

from qball_gcs.core.params import VehicleParams
from qball_gcs.core.telemetry import AttitudeSample, ImuSample, MotorOutputSample, PositionSample
from sitl.vehicle.clock import time_boot_ms

_UNUSED_OUTPUTS = (0.0, 0.0, 0.0, 0.0)  # SERVO_OUTPUT_RAW servo5..8 (9..16 are dropped as unset)


def local_position_ned(readings) -> PositionSample:
    n, e, d = readings.position_ned_m
    vn, ve, vd = readings.velocity_ned_m_s
    return PositionSample(time_boot_ms(readings.t_s) * 1e-3, n, e, d, vn, ve, vd)


def attitude(readings) -> AttitudeSample:
    roll, pitch, yaw = readings.attitude_rpy_rad
    p, q, r = readings.body_rates_frd_rad_s
    return AttitudeSample(time_boot_ms(readings.t_s) * 1e-3, roll, pitch, yaw, p, q, r)


def highres_imu(readings) -> ImuSample:
    ax, ay, az = readings.specific_force_frd_m_s2
    gx, gy, gz = readings.body_rates_frd_rad_s
    return ImuSample(int(readings.t_s * 1e6) * 1e-6, ax, ay, az, gx, gy, gz, 0)


def servo_output_raw(vehicle: VehicleParams, readings) -> MotorOutputSample:
    """Outputs 1..4 in whole microseconds (uint16), 5..8 unused; stamped in microseconds (the
    codec unwraps the message's 32-bit counter back to this)."""
    pwm_us = [min(65535, max(0, int(round(vehicle.pwm_to_us(float(v))))))
              for v in readings.motor_pwm_cmd]  # fmt: skip
    return MotorOutputSample(
        int(readings.t_s * 1e6) * 1e-6, (*map(float, pwm_us), *_UNUSED_OUTPUTS), 0
    )
