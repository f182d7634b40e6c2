"""Telemetry samples: what the estimator and fault monitor read, from a link or from a log.

Values stay in the vehicle's conventions here (world NED, body FRD, as MAVLink and PX4 report
them); a consumer converts to the paper's frame through `core/frames.py`. Every sample carries
the vehicle's own clock, t_vehicle_s [s since the vehicle booted], which is covered by the
message CRC and, unlike a log's record timestamps, comes from the vehicle itself.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class PositionSample:
    """Local position and velocity, world NED [m, m/s], relative to the vehicle's local origin."""

    t_vehicle_s: float
    north_m: float
    east_m: float
    down_m: float
    vn_m_s: float
    ve_m_s: float
    vd_m_s: float


@dataclass(frozen=True, slots=True)
class AttitudeSample:
    """Euler angles of body FRD in world NED [rad] (ZYX: yaw, pitch, roll) and FRD body rates
    [rad/s]."""

    t_vehicle_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rollspeed_rad_s: float
    pitchspeed_rad_s: float
    yawspeed_rad_s: float


@dataclass(frozen=True, slots=True)
class MotorOutputSample:
    """Actuator outputs as the autopilot drives them [us of ESC pulse], output 1 first.

    port: which bank of outputs (MAVLink SERVO_OUTPUT_RAW.port; 0 = outputs 1..16).
    """

    t_vehicle_s: float
    pwm_us: tuple[float, ...]
    port: int = 0


@dataclass(frozen=True, slots=True)
class ImuSample:
    """Specific force [m/s^2] and angular rate [rad/s] in body FRD, from one IMU."""

    t_vehicle_s: float
    xacc_m_s2: float
    yacc_m_s2: float
    zacc_m_s2: float
    xgyro_rad_s: float
    ygyro_rad_s: float
    zgyro_rad_s: float
    imu_index: int = 0


@dataclass(frozen=True, slots=True)
class VehicleStatusSample:
    """Arming state and mode. t_vehicle_s is None when no timed message from the vehicle preceded
    it (a heartbeat carries no time)."""

    t_vehicle_s: float | None
    armed: bool
    autopilot: str
    vehicle_type: str
    mode: int


TelemetrySample = (
    PositionSample | AttitudeSample | MotorOutputSample | ImuSample | VehicleStatusSample
)

SAMPLE_KINDS: dict[type, str] = {
    PositionSample: "position",
    AttitudeSample: "attitude",
    MotorOutputSample: "motor_outputs",
    ImuSample: "imu",
    VehicleStatusSample: "status",
}
