"""Simulated sensors: motion-capture position and attitude, and an IMU, with seeded noise.

Readings leave in MAVLink conventions (world NED, body FRD); the true state they are made from is
in the paper's frame (see qball_gcs/core/frames.py). Noise is white gaussian, independent per axis,
drawn from a numpy Generator the caller owns (so a seed fixes every reading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qball_gcs.core import frames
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


@dataclass(frozen=True)
class SensorReadings:
    """One set of readings at simulated time t_s. NED world, FRD body, radians, Qball PWM."""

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
    if on_ground:
        phi, theta = state[qmodel.IPHI], state[qmodel.ITHETA]
        g = params.gravity_m_s2
        # Gravity reaction (0, 0, +g) in the world, expressed in the body frame.
        return g * np.array(
            [-math.sin(theta), math.sin(phi) * math.cos(theta), math.cos(phi) * math.cos(theta)]
        )
    motors = state[qmodel.IMOTOR : qmodel.IMOTOR + 4]
    thrust_n = params.thrust_gain_n * float(np.sum((1.0 - loss) * motors))
    return np.array([0.0, 0.0, thrust_n / params.mass_kg])


def read_sensors(
    t_s: float,
    state: np.ndarray,
    pwm_cmd: np.ndarray,
    force_body: np.ndarray,
    noise: SensorNoise,
    rng: np.random.Generator,
) -> SensorReadings:
    """Noisy readings of a paper-frame true state, converted to NED / FRD.

    On Python floats: element by element the same operations as on the arrays, at a fraction
    of the cost of numpy calls on 3-vectors (the lockstep flight reads them 50 times a second).
    """
    n = rng.standard_normal(15).tolist()
    s = state.tolist()
    f = [float(v) for v in force_body]
    sp, sv, sa, sg, sf = (noise.position_m, noise.velocity_m_s, noise.attitude_rad,
                          noise.gyro_rad_s, noise.accel_m_s2)  # fmt: skip
    ix, iv, ia, ir = qmodel.IX, qmodel.IVX, qmodel.IPHI, qmodel.IP
    x, y, z = (s[ix + i] + sp * n[i] for i in range(3))
    vx, vy, vz = (s[iv + i] + sv * n[3 + i] for i in range(3))
    phi, theta, psi = (s[ia + i] + sa * n[6 + i] for i in range(3))
    p, q, r = (s[ir + i] + sg * n[9 + i] for i in range(3))
    fx, fy, fz = (f[i] + sf * n[12 + i] for i in range(3))
    roll, pitch, yaw = frames.euler_ned_from_paper(phi, theta, psi)
    yaw = (yaw + math.pi) % (2.0 * math.pi) - math.pi
    motors = s[qmodel.IMOTOR : qmodel.IMOTOR + 4]
    return SensorReadings(
        t_s=float(t_s),
        position_ned_m=_floats(frames.ned_from_paper(x, y, z)),
        velocity_ned_m_s=_floats(frames.ned_from_paper(vx, vy, vz)),
        attitude_rpy_rad=_floats((roll, pitch, yaw)),
        body_rates_frd_rad_s=_floats(frames.rates_frd_from_paper(p, q, r)),
        # A body-frame vector maps FLU -> FRD exactly as the body rates do.
        specific_force_frd_m_s2=_floats(frames.rates_frd_from_paper(fx, fy, fz)),
        motor_pwm_cmd=_floats(pwm_cmd),
        motor_pwm=_floats(motors),
    )


def _floats(values) -> tuple:
    return tuple(float(v) + 0.0 for v in values)  # + 0.0 turns -0.0 into 0.0
