"""Critically damped reference trajectories (paper eqs 6-8) and their derivatives 0..4.

Each flat output F (x, y, z or yaw) follows the step response of F'' = -2 w F' - w^2 F + w^2 R
(damping 1, natural frequency w = c / t_s) from a start value F0 and start rate V0:

    F(t) = R - (1 + w t) e^(-w t) D + V0 t e^(-w t),      D = R - F0        (eq 8)

which is eq 7 when F0 = V0 = 0. In normalised time tau = w t every derivative has the form

    F^(n)(t) = (-1)^n w^(n-1) e^(-tau) [ (w D (n-1) - n V0) + (V0 - w D) tau ],   n >= 1,

the identity the settling-time solver relies on. Units: metres for x, y, z and radians for yaw,
seconds for time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# Natural-frequency constant of the 2 % settling time: w = c / t_s.
C_PAPER = 5.83  # as printed in the paper (eq 11)
C_EXACT = 5.83392170191739  # the root of (1 + c) e^(-c) = 0.02

AXES = ("x", "y", "z", "yaw")
N_DERIVATIVES = 5  # orders 0..4: position, velocity, acceleration, jerk, snap
Axes4 = tuple[float, float, float, float]  # one value per axis, in AXES order


def exp_linear_coefficients(distance, start_rate, omega_rad_s, order):
    """(P, Q) with F^(order)(t) = e^(-tau) (P + Q tau), tau = omega t, for order >= 1."""
    sign = -1.0 if order % 2 else 1.0
    scale = sign * omega_rad_s ** (order - 1)
    w_d = omega_rad_s * distance
    return (
        scale * (w_d * (order - 1) - order * start_rate),
        scale * (start_rate - w_d),
    )


@dataclass(frozen=True, slots=True)
class AxisReference:
    """One flat output's reference from `start` (rate `start_rate`) to `target`, frequency omega."""

    target: float
    start: float
    start_rate: float
    omega_rad_s: float
    # (P, Q) of orders 1..4: they do not depend on time, so they are computed once.
    _coefficients: tuple[tuple[float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        coefficients = tuple(
            exp_linear_coefficients(self.distance, self.start_rate, self.omega_rad_s, order)
            for order in range(1, N_DERIVATIVES)
        )
        object.__setattr__(self, "_coefficients", coefficients)

    @property
    def distance(self) -> float:
        """D = R - F0, the distance still to go at t = 0."""
        return self.target - self.start

    def derivative(self, t_s: float, order: int) -> float:
        """F^(order)(t_s) for order 0..4; t_s below 0 is taken as 0 (the reference starts there)."""
        t_s = max(t_s, 0.0)
        w = self.omega_rad_s
        tau = w * t_s
        decay = math.exp(-tau)
        if order == 0:
            return self.target - decay * ((1.0 + tau) * self.distance - self.start_rate * t_s)
        p, q = exp_linear_coefficients(self.distance, self.start_rate, w, order)
        return decay * (p + q * tau)

    def derivatives(self, t_s: float) -> tuple[float, ...]:
        """(F, F', F'', F''', F'''') at t_s: `derivative` of each order, sharing one exp and
        the coefficients (the same operations, so the same numbers; a streamed setpoint needs
        them 50 times a second)."""
        t_s = max(t_s, 0.0)
        tau = self.omega_rad_s * t_s
        decay = math.exp(-tau)
        (p1, q1), (p2, q2), (p3, q3), (p4, q4) = self._coefficients
        return (
            self.target - decay * ((1.0 + tau) * self.distance - self.start_rate * t_s),
            decay * (p1 + q1 * tau), decay * (p2 + q2 * tau), decay * (p3 + q3 * tau),
            decay * (p4 + q4 * tau),
        )  # fmt: skip

    def kinematics(self, t_s: float) -> tuple[float, float, float]:
        """(F, F', F''): the first three of `derivatives`, by the same operations (a streamed
        setpoint needs no more)."""
        t_s = max(t_s, 0.0)
        tau = self.omega_rad_s * t_s
        decay = math.exp(-tau)
        (p1, q1), (p2, q2), _, _ = self._coefficients
        return (
            self.target - decay * ((1.0 + tau) * self.distance - self.start_rate * t_s),
            decay * (p1 + q1 * tau), decay * (p2 + q2 * tau),
        )  # fmt: skip


@dataclass(frozen=True, slots=True)
class TrajectorySample:
    """The reference at one instant, in the paper frame: each field is (x, y, z, yaw).

    Units: m and rad, and their time derivatives per second (velocity m/s, ..., snap m/s^4).
    """

    t_s: float
    position: tuple[float, float, float, float]
    velocity: tuple[float, float, float, float]
    acceleration: tuple[float, float, float, float]
    jerk: tuple[float, float, float, float]
    snap: tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class Trajectory:
    """Four axis references sharing one settling time (one natural frequency)."""

    axes: tuple[AxisReference, AxisReference, AxisReference, AxisReference]
    settling_time_s: float
    c: float

    @classmethod
    def between(
        cls,
        start: tuple[float, float, float, float],
        target: tuple[float, float, float, float],
        settling_time_s: float,
        *,
        start_rate: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        c: float = C_EXACT,
    ) -> Trajectory:
        """The eq 8 reference from `start` moving at `start_rate` to `target` (x, y, z, yaw)."""
        if settling_time_s <= 0.0:
            raise ValueError("settling time must be positive")
        omega = c / settling_time_s
        axes = tuple(
            AxisReference(target=r, start=f0, start_rate=v0, omega_rad_s=omega)
            for r, f0, v0 in zip(target, start, start_rate, strict=True)
        )
        return cls(axes=axes, settling_time_s=settling_time_s, c=c)  # type: ignore[arg-type]

    @classmethod
    def hold(cls, pose: tuple[float, float, float, float], c: float = C_EXACT) -> Trajectory:
        """A trajectory that stays at `pose` (x, y, z, yaw): every derivative zero."""
        return cls.between(pose, pose, 1.0, c=c)

    @property
    def duration_s(self) -> float:
        return self.settling_time_s

    @property
    def omega_rad_s(self) -> float:
        return self.c / self.settling_time_s

    @property
    def target(self) -> tuple[float, float, float, float]:
        return tuple(axis.target for axis in self.axes)  # type: ignore[return-value]

    def at(self, t_s: float) -> TrajectorySample:
        """The reference and its derivatives at t_s seconds after the trajectory's start."""
        by_order = zip(*[axis.derivatives(t_s) for axis in self.axes], strict=True)
        return TrajectorySample(t_s, *by_order)  # type: ignore[arg-type]

    def kinematics(self, t_s: float) -> tuple[Axes4, Axes4, Axes4]:
        """(position, velocity, acceleration) at t_s, each (x, y, z, yaw): those of `at`, the
        same numbers, without the jerk, the snap and the sample (a setpoint streamer's need)."""
        ax, ay, az, ayaw = self.axes
        x, y, z, yaw = (
            ax.kinematics(t_s),
            ay.kinematics(t_s),
            az.kinematics(t_s),
            ayaw.kinematics(t_s),
        )
        return (x[0], y[0], z[0], yaw[0]), (x[1], y[1], z[1], yaw[1]), (x[2], y[2], z[2], yaw[2])
