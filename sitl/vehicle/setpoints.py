"""Offboard / guided setpoints: which SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET
messages each autopilot style accepts, what they ask for (world NED, body FRD), and the plant
command a position target becomes.

type_mask bits, set = ignore: 0-2 position, 3-5 velocity, 6-8 acceleration, 9 force,
10 yaw, 11 yaw rate. Accepted combinations:
  PX4:        position, velocity, acceleration, pos+vel, pos+vel+acc; frames LOCAL_NED (1),
              BODY_NED (8).
  ArduCopter: the same and vel+acc, but pos+acc without vel is rejected; frames LOCAL_NED (1),
              LOCAL_OFFSET_NED (7), BODY_NED (8), BODY_OFFSET_NED (9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from qball_gcs.shared.rotations import euler_from_quaternion
from sitl.vehicle.modes import Style

FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED = 1, 7, 8, 9
_POS, _VEL, _ACC, _FORCE, _YAW = 0x7, 0x38, 0x1C0, 0x200, 0x400


@dataclass(frozen=True)
class PositionTarget:
    """A local setpoint in world NED; None for the parts the sender left out."""

    position_ned_m: tuple[float, float, float] | None
    velocity_ned_m_s: tuple[float, float, float] | None
    accel_ned_m_s2: tuple[float, float, float] | None
    yaw_rad: float | None


@dataclass(frozen=True)
class AttitudeTarget:
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    thrust: float  # as sent: PX4 0..1 of max thrust; ArduPilot climb-rate request unless opted out


def _rotate_yaw(vector, yaw_rad):
    """Body-heading (forward, right, down) -> NED."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    f, r, d = vector
    return (c * f - s * r, s * f + c * r, d)


def _all_finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def _combination_ok(style: Style, has_pos: bool, has_vel: bool, has_acc: bool) -> bool:
    if not (has_pos or has_vel or has_acc):
        return False
    if style is Style.PX4:
        return (has_pos, has_vel, has_acc) in {
            (True, False, False),
            (False, True, False),
            (False, False, True),
            (True, True, False),
            (True, True, True),
        }
    return not (has_pos and has_acc and not has_vel)


def decode_position_target(
    style: Style,
    frame: int,
    type_mask: int,
    position: tuple[float, float, float],
    velocity: tuple[float, float, float],
    accel: tuple[float, float, float],
    yaw_rad: float,
    vehicle_position_ned_m: tuple[float, float, float],
    vehicle_yaw_rad: float,
) -> PositionTarget | None:
    """The target a SET_POSITION_TARGET_LOCAL_NED asks for, or None if this style rejects it."""
    allowed = (
        {FRAME_LOCAL_NED, FRAME_BODY_NED}
        if style is Style.PX4
        else {FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED}
    )
    if frame not in allowed or type_mask & _FORCE:
        return None
    has_pos = (type_mask & _POS) == 0
    has_vel = (type_mask & _VEL) == 0
    has_acc = (type_mask & _ACC) == 0
    if not _combination_ok(style, has_pos, has_vel, has_acc):
        return None
    parts = [p for p, used in ((position, has_pos), (velocity, has_vel), (accel, has_acc)) if used]
    if not all(_all_finite(p) for p in parts):
        return None
    body = frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)
    if body:
        # PX4 BODY_NED: positions as LOCAL_NED, velocity/acceleration along the heading.
        velocity = _rotate_yaw(velocity, vehicle_yaw_rad)
        accel = _rotate_yaw(accel, vehicle_yaw_rad)
    if style is Style.ARDUPILOT and frame != FRAME_LOCAL_NED and has_pos:
        offset = _rotate_yaw(position, vehicle_yaw_rad) if body else position
        position = tuple(v + o for v, o in zip(vehicle_position_ned_m, offset, strict=True))
    use_yaw = not type_mask & _YAW and math.isfinite(yaw_rad)
    return PositionTarget(
        tuple(position) if has_pos else None,
        tuple(velocity) if has_vel else None,
        tuple(accel) if has_acc else None,
        yaw_rad if use_yaw else None,
    )


def fly_target(sim, target: PositionTarget, accel_vel: list[float] | None, dt_s: float) -> None:
    """Command the simulation to fly `target` (dt_s > 0: a tick, for moving targets). An
    acceleration-only target is integrated into `accel_vel`, the velocity commanded so far."""
    if target.position_ned_m is not None:
        sim.command_position(
            target.position_ned_m, target.velocity_ned_m_s, target.accel_ned_m_s2, target.yaw_rad
        )
    elif target.velocity_ned_m_s is not None:
        if dt_s == 0.0:  # the simulation moves its own setpoint with the velocity
            sim.command_velocity(target.velocity_ned_m_s, target.yaw_rad)
    else:
        for axis in range(3):
            accel_vel[axis] += target.accel_ned_m_s2[axis] * dt_s
        sim.command_velocity(tuple(accel_vel), target.yaw_rad)


_IGNORE_THRUST, _IGNORE_ATTITUDE = 0x40, 0x80


def decode_attitude_target(type_mask: int, q, thrust: float) -> AttitudeTarget | None:
    """SET_ATTITUDE_TARGET with an attitude and a thrust; rate-only targets are not supported.
    The quaternion must be unit length (within 1e-3), as both autopilots require."""
    if type_mask & (_IGNORE_THRUST | _IGNORE_ATTITUDE):
        return None
    if not _all_finite(q) or not math.isfinite(thrust) or not 0.0 <= thrust <= 1.0:
        return None
    if abs(math.sqrt(sum(c * c for c in q)) - 1.0) > 1e-3:
        return None
    roll, pitch, yaw = euler_from_quaternion(*q)
    return AttitudeTarget(roll, pitch, yaw, thrust)
