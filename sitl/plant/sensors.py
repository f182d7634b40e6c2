"""Simulated sensors: motion-capture position and attitude, and an IMU, with seeded noise.

Readings leave in MAVLink conventions (world NED, body FRD); the true state they are made from is
in the paper's frame (see qball_gcs/core/frames.py). Noise is white gaussian, independent per axis,
drawn from a numpy Generator the caller owns (so a seed fixes every reading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from qball_gcs.core import model as qmodel


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the white gaussian noise on each reading (per axis)."""

    position_m: float = 0.001  # motion capture
    velocity_m_s: float = 0.005  # differentiated motion capture
    attitude_rad: float = 0.002  # motion capture
    gyro_rad_s: float = 0.005
    accel_m_s2: float = 0.05

    def __post_init__(self) -> None:
        for name in ("position_m", "velocity_m_s", "attitude_rad", "gyro_rad_s", "accel_m_s2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"SensorNoise.{name} must be finite and >= 0, got {value!r}")

    @classmethod
    def none(cls) -> SensorNoise:
        """Ideal sensors."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0)

    def state_std(self) -> np.ndarray:
        """Std per component of a paper-frame x, y, z, vx, vy, vz, phi, theta, psi, p, q, r."""
        return np.repeat(
            [self.position_m, self.velocity_m_s, self.attitude_rad, self.gyro_rad_s], 3
        ).astype(np.float64)


Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]


class SensorReadings(NamedTuple):
    """One set of readings at simulated time t_s. NED world, FRD body, radians, Qball PWM.
    Immutable; a NamedTuple rather than a frozen dataclass as it is made 50 times a second of
    every lockstep flight, several times cheaper."""

    t_s: float
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    attitude_rpy_rad: Vec3  # roll, pitch, yaw (NED convention, yaw in [-pi, pi))
    body_rates_frd_rad_s: Vec3
    specific_force_frd_m_s2: Vec3
    motor_pwm_cmd: Vec4  # commanded, before the motor lag
    motor_pwm: Vec4  # actual, after the motor lag


def specific_force_body(state: np.ndarray, loss: np.ndarray, params, on_ground: bool) -> np.ndarray:
    """What an accelerometer at the centre of mass reads, paper body frame (x fwd, y left, z up).

    In flight the only non-gravitational force is the collective thrust along body z; resting on
    the ground the contact force balances gravity.
    """
    return np.array(specific_force_floats(state.tolist(), loss.tolist(), params, on_ground))


def specific_force_floats(state: list[float], loss: list[float], params, on_ground: bool) -> Vec3:
    """`specific_force_body` of a state and losses as lists of floats, as a tuple: the same
    operations (numpy sums four elements left to right from 0.0), without numpy calls."""
    if on_ground:
        phi, theta = state[qmodel.IPHI], state[qmodel.ITHETA]
        g = params.gravity_m_s2
        # Gravity reaction (0, 0, +g) in the world, expressed in the body frame.
        return (
            g * -math.sin(theta), g * (math.sin(phi) * math.cos(theta)),
            g * (math.cos(phi) * math.cos(theta)),
        )  # fmt: skip
    m1, m2, m3, m4 = state[qmodel.IMOTOR : qmodel.IMOTOR + 4]
    w1, w2, w3, w4 = loss
    total = 0.0 + (1.0 - w1) * m1 + (1.0 - w2) * m2 + (1.0 - w3) * m3 + (1.0 - w4) * m4
    return (0.0, 0.0, params.thrust_gain_n * total / params.mass_kg)


class NormalStream:
    """A generator's standard normals in order, drawn in blocks: the values are those of one
    `standard_normal(n)` per call (a Generator's sequence does not depend on how its draws are
    batched), without a numpy call per reading. Its generator must have no other user."""

    def __init__(self, rng: np.random.Generator, block: int = 1500):
        self._rng = rng
        self._block = block
        self._buf: list[float] = []
        self._next = 0

    def take(self, n: int) -> list[float]:
        i = self._next
        if i + n > len(self._buf):
            self._buf = self._buf[i:] + self._rng.standard_normal(self._block).tolist()
            i = 0
        self._next = i + n
        return self._buf[i : i + n]


def read_sensors(
    t_s: float,
    state: np.ndarray,
    pwm_cmd: np.ndarray,
    force_body: np.ndarray,
    noise: SensorNoise,
    rng: np.random.Generator,
) -> SensorReadings:
    """Noisy readings of a paper-frame true state, converted to NED / FRD."""
    return readings_of(
        t_s, state.tolist(), [float(v) for v in pwm_cmd], [float(v) for v in force_body],
        noise, rng.standard_normal(N_NORMALS).tolist(),
    )  # fmt: skip


N_NORMALS = 15  # standard normals a set of readings takes
_TWO_PI = 2.0 * math.pi


def readings_of(
    t_s: float,
    state: list[float],
    pwm_cmd: list[float],
    force_body: list[float] | Vec3,
    noise: SensorNoise,
    normals: list[float],
) -> SensorReadings:
    """`read_sensors` on Python floats, with its N_NORMALS standard normals given.

    Element by element the same operations as on the arrays (the conversions of
    core/frames.py are sign flips, written out here; `+ 0.0` turns -0.0 into 0.0), at a
    fraction of the cost of numpy calls on 3-vectors: the lockstep flight reads them 50 times
    a second.
    """
    n, s = normals, state
    sp, sv, sa, sg, sf = (noise.position_m, noise.velocity_m_s, noise.attitude_rad,
                          noise.gyro_rad_s, noise.accel_m_s2)  # fmt: skip
    x, y, z = s[qmodel.IX] + sp * n[0], s[qmodel.IY] + sp * n[1], s[qmodel.IZ] + sp * n[2]
    vx, vy, vz = s[qmodel.IVX] + sv * n[3], s[qmodel.IVY] + sv * n[4], s[qmodel.IVZ] + sv * n[5]
    phi = s[qmodel.IPHI] + sa * n[6]
    theta = s[qmodel.ITHETA] + sa * n[7]
    psi = s[qmodel.IPSI] + sa * n[8]
    p, q, r = s[qmodel.IP] + sg * n[9], s[qmodel.IQ] + sg * n[10], s[qmodel.IR] + sg * n[11]
    f1, f2, f3 = force_body
    fx, fy, fz = f1 + sf * n[12], f2 + sf * n[13], f3 + sf * n[14]
    yaw = (-psi + math.pi) % _TWO_PI - math.pi  # NED yaw -psi, wrapped to [-pi, pi)
    c1, c2, c3, c4 = pwm_cmd
    m1, m2, m3, m4 = s[qmodel.IMOTOR : qmodel.IMOTOR + 4]
    return SensorReadings(
        float(t_s),
        (x + 0.0, -y + 0.0, -z + 0.0),  # NED from paper: (x, -y, -z)
        (vx + 0.0, -vy + 0.0, -vz + 0.0),
        (phi + 0.0, -theta + 0.0, yaw + 0.0),  # roll phi, pitch -theta
        (p + 0.0, -q + 0.0, -r + 0.0),  # FRD from paper: (p, -q, -r)
        # A body-frame vector maps FLU -> FRD exactly as the body rates do.
        (fx + 0.0, -fy + 0.0, -fz + 0.0),
        (c1 + 0.0, c2 + 0.0, c3 + 0.0, c4 + 0.0),
        (m1 + 0.0, m2 + 0.0, m3 + 0.0, m4 + 0.0),
    )
