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


class DirectTelemetry:
    """The four streams' samples of one vehicle's readings. The streams all run at 50 Hz, so
    they mostly share a set of readings: its two time stamps are computed once, and the ESC
    mapping's constants once per flight (each the value VehicleParams.pwm_to_us computes)."""

    def __init__(self, vehicle: VehicleParams):
        esc = vehicle.esc
        self._zero_us = esc.pwm_us_at_zero
        self._span_us = esc.pwm_us_at_saturation - esc.pwm_us_at_zero
        self._saturation = vehicle.pwm_saturation
        self._exponent = esc.thrust_exponent
        self._stamped = None  # the readings the stamps below are of
        self._ms_s = self._us_s = 0.0

    def _stamp(self, readings) -> None:
        if readings is not self._stamped:
            self._stamped = readings
            self._ms_s = time_boot_ms(readings.t_s) * 1e-3
            self._us_s = int(readings.t_s * 1e6) * 1e-6

    def local_position_ned(self, readings) -> PositionSample:
        self._stamp(readings)
        n, e, d = readings.position_ned_m
        vn, ve, vd = readings.velocity_ned_m_s
        return PositionSample(self._ms_s, n, e, d, vn, ve, vd)

    def attitude(self, readings) -> AttitudeSample:
        self._stamp(readings)
        roll, pitch, yaw = readings.attitude_rpy_rad
        p, q, r = readings.body_rates_frd_rad_s
        return AttitudeSample(self._ms_s, roll, pitch, yaw, p, q, r)

    def highres_imu(self, readings) -> ImuSample:
        self._stamp(readings)
        ax, ay, az = readings.specific_force_frd_m_s2
        gx, gy, gz = readings.body_rates_frd_rad_s
        return ImuSample(self._us_s, ax, ay, az, gx, gy, gz, 0)

    def servo_output_raw(self, readings) -> MotorOutputSample:
        """Outputs 1..4 in whole microseconds (uint16), 5..8 unused; stamped in microseconds
        (the codec unwraps the message's 32-bit counter back to this). The pulse widths are
        VehicleParams.pwm_to_us's, the same operations."""
        self._stamp(readings)
        zero_us, span_us, saturation = self._zero_us, self._span_us, self._saturation
        if self._exponent == 1.0:  # the Qball's linear ESC: one pass
            whole_us = [float(min(65535, max(0, round(zero_us + (v / saturation) * span_us))))
                        for v in readings.motor_pwm_cmd]  # fmt: skip
        else:
            power = 1.0 / self._exponent
            pulses_us = [zero_us + max(0.0, v / saturation) ** power * span_us
                         for v in readings.motor_pwm_cmd]  # fmt: skip
            whole_us = [float(min(65535, max(0, round(us)))) for us in pulses_us]
        return MotorOutputSample(self._us_s, (*whole_us, *_UNUSED_OUTPUTS), 0)
