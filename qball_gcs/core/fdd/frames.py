"""Telemetry samples (NED / FRD, ESC microseconds) -> the values the estimator takes (paper
frame, the model's body frame, Qball PWM, model rotor order). See `fdd_settings` for the motor
order and the frame turn of X quadrotors.
"""

from __future__ import annotations

import math

from qball_gcs.core import frames
from qball_gcs.core.fdd.settings import FddSettings
from qball_gcs.core.params import VehicleParams
from qball_gcs.core.telemetry import (
    AttitudeSample,
    ImuSample,
    MotorOutputSample,
    PositionSample,
    VehicleStatusSample,
)


class ModelFrameConverter:
    """`convert(sample)` -> (t_vehicle_s, stream, values) or None for a sample FDD does not use.

    streams and values: "attitude" (phi, theta, psi, p, q, r) [rad, rad/s]; "imu" (p, q, r, ax,
    ay, az) [rad/s, m/s^2 specific force]; "position" (x, y, z, vx, vy, vz) [m, m/s]; "pwm"
    (rotor 1..4) [Qball PWM]; "status" (armed, vehicle_type). Follows the first IMU it hears.
    """

    def __init__(self, params: VehicleParams, settings: FddSettings):
        self._outputs = [i - 1 for i in settings.motor_outputs]
        self._n_outputs = max(settings.motor_outputs)
        yaw = math.radians(settings.frame_yaw_offset_deg)
        self._turned = yaw != 0.0
        self._cos, self._sin = math.cos(yaw), math.sin(yaw)
        esc = params.esc
        self._us0 = esc.pwm_us_at_zero
        span_us = esc.pwm_us_at_saturation - esc.pwm_us_at_zero
        self._us_scale = params.pwm_saturation / span_us  # VehicleParams.us_to_pwm, unrolled
        self._sat = params.pwm_saturation
        self._exponent = esc.thrust_exponent
        self._imu_index: int | None = None

    def reset(self) -> None:
        """Forget which IMU was followed (a new session)."""
        self._imu_index = None

    def convert(self, sample, newest_s: float | None = None):
        """(t_vehicle_s, stream, values) in the model's frame and units, or None to ignore.

        newest_s: the latest vehicle time heard, given to a heartbeat that carries none."""
        if isinstance(sample, AttitudeSample):
            phi, theta, psi = frames.euler_paper_from_ned(
                sample.roll_rad, sample.pitch_rad, sample.yaw_rad
            )
            p, q, r = frames.rates_paper_from_frd(
                sample.rollspeed_rad_s, sample.pitchspeed_rad_s, sample.yawspeed_rad_s
            )
            if self._turned:
                phi, theta, psi = self._turn_euler(phi, theta, psi)
                p, q = self._turn_xy(p, q)
            return sample.t_vehicle_s, "attitude", (phi, theta, psi, p, q, r)
        if isinstance(sample, ImuSample):
            if self._imu_index is None:
                self._imu_index = sample.imu_index  # follow the first IMU heard, not a mix
            if sample.imu_index != self._imu_index:
                return None
            p, q, r = frames.rates_paper_from_frd(
                sample.xgyro_rad_s, sample.ygyro_rad_s, sample.zgyro_rad_s
            )
            ax, ay, az = frames.rates_paper_from_frd(  # a body vector: same sign flips as rates
                sample.xacc_m_s2, sample.yacc_m_s2, sample.zacc_m_s2
            )
            if self._turned:
                p, q = self._turn_xy(p, q)
                ax, ay = self._turn_xy(ax, ay)
            return sample.t_vehicle_s, "imu", (p, q, r, ax, ay, az)
        if isinstance(sample, PositionSample):
            x, y, z = frames.paper_from_ned(sample.north_m, sample.east_m, sample.down_m)
            vx, vy, vz = frames.paper_from_ned(sample.vn_m_s, sample.ve_m_s, sample.vd_m_s)
            return sample.t_vehicle_s, "position", (x, y, z, vx, vy, vz)
        if isinstance(sample, MotorOutputSample):
            if sample.port != 0 or len(sample.pwm_us) < self._n_outputs:
                return None
            us0, scale, out, sat = self._us0, self._us_scale, sample.pwm_us, self._sat
            if self._exponent == 1.0:
                pwm = tuple([(out[i] - us0) * scale for i in self._outputs])
            else:  # thrust ~ output^n: the model's command is thrust-proportional
                n, per = self._exponent, scale / sat
                pwm = tuple([max(0.0, (out[i] - us0) * per) ** n * sat for i in self._outputs])
            return sample.t_vehicle_s, "pwm", pwm
        if isinstance(sample, VehicleStatusSample):
            t_s = newest_s if sample.t_vehicle_s is None else sample.t_vehicle_s
            if t_s is None:
                return None  # a heartbeat before any timed message: the next one will do
            return t_s, "status", (sample.armed, sample.vehicle_type)
        return None

    def _turn_xy(self, a, b):
        """Body x, y components of a vector in the vehicle's frame -> the model's frame."""
        c, s = self._cos, self._sin
        return c * a + s * b, -s * a + c * b

    def _turn_euler(self, phi, theta, psi):
        """ZYX Euler angles of the vehicle body -> of the model body (turned by the offset)."""
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        c, s = self._cos, self._sin
        # columns 0 and 1 of R = Rz(psi) Ry(theta) Rx(phi), times Rz(offset); column 2 unchanged
        r00, r10, r20 = ct * cp, ct * sp, -st
        r01, r11, r21 = sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct
        n00, n10, n20 = c * r00 + s * r01, c * r10 + s * r11, c * r20 + s * r21
        n21 = -s * r20 + c * r21
        return math.atan2(n21, cf * ct), -math.asin(max(-1.0, min(1.0, n20))), math.atan2(n10, n00)
