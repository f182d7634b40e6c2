"""pymavlink messages -> telemetry samples. The only module that knows MAVLink field names.

Works the same on live messages and on messages decoded from a tlog. Values stay NED / FRD (see
core/telemetry.py). A `TelemetryCodec` follows one vehicle, because turning some messages into
samples needs a little memory: the last vehicle time (for heartbeats, which carry none), the
autopilot (ArduPilot's RAW_IMU is in scaled units, the standard's is not), the 32-bit microsecond
counter of SERVO_OUTPUT_RAW (it wraps every 71.6 minutes) and the Unix-to-boot offset from
SYSTEM_TIME (HIGHRES_IMU may be stamped in Unix time).
"""

from __future__ import annotations

from functools import cache
from operator import attrgetter

from qball_gcs.core.telemetry import (
    AttitudeSample,
    ImuSample,
    MotorOutputSample,
    PositionSample,
    TelemetrySample,
    VehicleStatusSample,
)

G_M_S2 = 9.80665
_MAV_AUTOPILOT_ARDUPILOTMEGA = 3
_MAV_AUTOPILOT_INVALID = 8
_MAV_MODE_FLAG_SAFETY_ARMED = 128
_WRAP_US = 1 << 32
_UNIX_US = 10**15  # time_usec values above this are Unix time (after 2001), not time since boot
_SERVOS = attrgetter(*(f"servo{i}_raw" for i in range(1, 17)))
_SCALED_IMU_INDEX = {"SCALED_IMU": 0, "SCALED_IMU2": 1, "SCALED_IMU3": 2}

# Messages each sample kind comes from, in order of preference; what a reader must decode.
SOURCES: dict[str, tuple[str, ...]] = {
    "position": ("LOCAL_POSITION_NED",),
    "attitude": ("ATTITUDE",),
    "motor_outputs": ("SERVO_OUTPUT_RAW",),
    "imu": ("HIGHRES_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3", "RAW_IMU"),
    "status": ("HEARTBEAT",),
}
MESSAGE_TYPES: tuple[str, ...] = (*(n for names in SOURCES.values() for n in names), "SYSTEM_TIME")


@cache
def enum_name(enum: str, value: int) -> str:
    """'MAV_AUTOPILOT', 3 -> 'ardupilotmega'; unknown values -> the number as text."""
    from pymavlink.dialects.v20 import ardupilotmega

    entry = ardupilotmega.enums.get(enum, {}).get(value)
    if entry is None or entry.name.endswith("_ENUM_END"):
        return str(value)
    return entry.name.removeprefix(enum + "_").lower()


def is_vehicle_heartbeat(message) -> bool:
    """A heartbeat from an autopilot (not a ground station, gimbal or other peripheral)."""
    return message.autopilot != _MAV_AUTOPILOT_INVALID


class TelemetryCodec:
    """Turn one vehicle's messages into samples; `decode` returns None for anything else."""

    def __init__(self):
        self._t_vehicle_s: float | None = None
        self._autopilot: int | None = None
        self._servo_wraps = 0
        self._servo_last_us: int | None = None
        self._unix_minus_boot_us: int | None = None
        self._handlers = {
            "LOCAL_POSITION_NED": self._position,
            "ATTITUDE": self._attitude,
            "SERVO_OUTPUT_RAW": self._servo,
            "HIGHRES_IMU": self._highres_imu,
            "SCALED_IMU": self._scaled_imu,
            "SCALED_IMU2": self._scaled_imu,
            "SCALED_IMU3": self._scaled_imu,
            "RAW_IMU": self._raw_imu,
            "HEARTBEAT": self._heartbeat,
            "SYSTEM_TIME": self._system_time,
        }

    def decode(self, message) -> TelemetrySample | None:
        handler = self._handlers.get(message.get_type())
        return None if handler is None else handler(message)

    def _boot_ms(self, time_boot_ms: int) -> float:
        self._t_vehicle_s = time_boot_ms * 1e-3
        return self._t_vehicle_s

    def _position(self, m) -> PositionSample:
        t = self._boot_ms(m.time_boot_ms)
        return PositionSample(t, m.x, m.y, m.z, m.vx, m.vy, m.vz)

    def _attitude(self, m) -> AttitudeSample:
        t = self._boot_ms(m.time_boot_ms)
        return AttitudeSample(t, m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed)

    def _servo(self, m) -> MotorOutputSample:
        # 32-bit microseconds since boot: unwrap against the last value (or the vehicle clock).
        raw = m.time_usec
        if self._servo_last_us is None and self._t_vehicle_s is not None:
            self._servo_wraps = int(self._t_vehicle_s * 1e6) // _WRAP_US
        elif self._servo_last_us is not None and raw < self._servo_last_us - _WRAP_US // 2:
            self._servo_wraps += 1
        self._servo_last_us = raw
        t = (raw + self._servo_wraps * _WRAP_US) * 1e-6
        outputs = _SERVOS(m)
        if not any(outputs[8:]):  # outputs 9..16 are a MAVLink 2 extension, zero when unused
            outputs = outputs[:8]
        return MotorOutputSample(t, tuple(map(float, outputs)), int(m.port))

    def _boot_us(self, time_usec: int) -> float | None:
        if time_usec < _UNIX_US:
            return time_usec * 1e-6
        if self._unix_minus_boot_us is None:
            return None  # Unix-stamped and no SYSTEM_TIME yet: cannot place it on the boot clock
        return (time_usec - self._unix_minus_boot_us) * 1e-6

    def _highres_imu(self, m) -> ImuSample | None:
        t = self._boot_us(m.time_usec)
        if t is None:
            return None
        index = getattr(m, "id", 0) or 0
        return ImuSample(t, m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro, int(index))

    def _scaled_imu(self, m) -> ImuSample:
        return self._milli_imu(self._boot_ms(m.time_boot_ms), m, _SCALED_IMU_INDEX[m.get_type()])

    def _raw_imu(self, m) -> ImuSample | None:
        # The standard's RAW_IMU is in raw sensor counts; ArduPilot fills it in mG and mrad/s.
        if self._autopilot != _MAV_AUTOPILOT_ARDUPILOTMEGA:
            return None
        t = self._boot_us(m.time_usec)
        if t is None:
            return None
        return self._milli_imu(t, m, int(getattr(m, "id", 0) or 0))

    @staticmethod
    def _milli_imu(t: float, m, index: int) -> ImuSample:
        acc, gyro = G_M_S2 * 1e-3, 1e-3  # mG -> m/s^2, mrad/s -> rad/s
        return ImuSample(
            t,
            m.xacc * acc,
            m.yacc * acc,
            m.zacc * acc,
            m.xgyro * gyro,
            m.ygyro * gyro,
            m.zgyro * gyro,
            index,
        )

    def _heartbeat(self, m) -> VehicleStatusSample | None:
        if not is_vehicle_heartbeat(m):
            return None
        self._autopilot = m.autopilot
        return VehicleStatusSample(
            self._t_vehicle_s,
            bool(m.base_mode & _MAV_MODE_FLAG_SAFETY_ARMED),
            enum_name("MAV_AUTOPILOT", m.autopilot),
            enum_name("MAV_TYPE", m.type),
            int(m.custom_mode),
        )

    def _system_time(self, m) -> None:
        if m.time_unix_usec > _UNIX_US:
            self._unix_minus_boot_us = m.time_unix_usec - m.time_boot_ms * 1000
        return None
