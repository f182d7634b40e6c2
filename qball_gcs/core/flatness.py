"""Differential flatness of the simplified Qball-X4 model (paper eqs 3-5, 18-19) and the mixer.

Flat outputs (x, y, z, yaw) and their derivatives give the attitude, the collective thrust and the
torques the vehicle needs, and through the inverse of the mixer (eq 2) each rotor's PWM:
    theta = x'' / g,  phi = -y'' / g,                                      (eq 3)
    u_z = m (z'' + g),  u_theta = J1 x'''' / g,  u_phi = -J2 y'''' / g,  u_psi = J3 yaw''   (eq 4)
Mixer with effective thrusts f_i = K (1 - w_i) u_i:
    u_z = sum f_i,  u_theta = L (f1 - f2),  u_phi = L (f3 - f4),  u_psi = Kpsi (f1 + f2 - f3 - f4)
Paper frame (x forward, y left, z up). Forces in N, torques in N m, PWM dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass

from qball_gcs.core.params import VehicleParams
from qball_gcs.core.reference import TrajectorySample

HEALTHY = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Wrench:
    """Collective thrust [N] and torques about pitch, roll, yaw [N m] (paper eq 2 left side)."""

    u_z_n: float
    u_theta_nm: float
    u_phi_nm: float
    u_psi_nm: float


def pitch_rad(x_acc_m_s2: float, gravity_m_s2: float) -> float:
    """Pitch the simplified model needs for a forward acceleration (eq 3)."""
    return x_acc_m_s2 / gravity_m_s2


def roll_rad(y_acc_m_s2: float, gravity_m_s2: float) -> float:
    """Roll the simplified model needs for a leftward acceleration (eq 3)."""
    return -y_acc_m_s2 / gravity_m_s2


def wrench_from_flat(
    vehicle: VehicleParams,
    x_snap_m_s4: float,
    y_snap_m_s4: float,
    z_acc_m_s2: float,
    yaw_acc_rad_s2: float,
) -> Wrench:
    """Thrust and torques along a flat trajectory (eq 4)."""
    g = vehicle.gravity_m_s2
    return Wrench(
        u_z_n=vehicle.mass_kg * (z_acc_m_s2 + g),
        u_theta_nm=vehicle.inertia_pitch_kg_m2 * x_snap_m_s4 / g,
        u_phi_nm=-vehicle.inertia_roll_kg_m2 * y_snap_m_s4 / g,
        u_psi_nm=vehicle.inertia_yaw_kg_m2 * yaw_acc_rad_s2,
    )


def rotor_thrusts_from_wrench(vehicle: VehicleParams, wrench: Wrench) -> tuple[float, ...]:
    """Effective rotor thrusts f1..f4 [N] that produce `wrench` (the mixer solved for f_i)."""
    pair_12 = 0.25 * (wrench.u_z_n + wrench.u_psi_nm / vehicle.yaw_gain_m)
    pair_34 = 0.25 * (wrench.u_z_n - wrench.u_psi_nm / vehicle.yaw_gain_m)
    half_theta = 0.5 * wrench.u_theta_nm / vehicle.arm_length_m
    half_phi = 0.5 * wrench.u_phi_nm / vehicle.arm_length_m
    return (pair_12 + half_theta, pair_12 - half_theta, pair_34 + half_phi, pair_34 - half_phi)


def rotor_pwm_from_wrench(
    vehicle: VehicleParams, wrench: Wrench, loss: tuple[float, ...] = HEALTHY
) -> tuple[float, ...]:
    """Commanded PWM u1..u4 giving `wrench` when rotor i keeps (1 - loss[i]) of its thrust.

    A rotor with loss 1 produces nothing; it is reported as an infinite command.
    """
    thrusts = rotor_thrusts_from_wrench(vehicle, wrench)
    k = vehicle.thrust_gain_n
    return tuple(
        f / (k * (1.0 - w)) if w < 1.0 else float("inf") for f, w in zip(thrusts, loss, strict=True)
    )


def wrench_from_rotor_pwm(
    vehicle: VehicleParams, pwm: tuple[float, ...], loss: tuple[float, ...] = HEALTHY
) -> Wrench:
    """The forward mixer (eq 2) with rotor faults: what the rotors produce for commands u1..u4."""
    k = vehicle.thrust_gain_n
    f1, f2, f3, f4 = (k * (1.0 - w) * u for u, w in zip(pwm, loss, strict=True))
    return Wrench(
        u_z_n=f1 + f2 + f3 + f4,
        u_theta_nm=vehicle.arm_length_m * (f1 - f2),
        u_phi_nm=vehicle.arm_length_m * (f3 - f4),
        u_psi_nm=vehicle.yaw_gain_m * (f1 + f2 - f3 - f4),
    )


def feedforward_from_sample(
    vehicle: VehicleParams, sample: TrajectorySample, loss: tuple[float, ...] = HEALTHY
) -> tuple[float, float, tuple[float, ...]]:
    """(pitch_rad, roll_rad, rotor PWM u1..u4) the vehicle needs at one trajectory sample."""
    g = vehicle.gravity_m_s2
    wrench = wrench_from_flat(
        vehicle, sample.snap[0], sample.snap[1], sample.acceleration[2], sample.acceleration[3]
    )
    pwm = rotor_pwm_from_wrench(vehicle, wrench, loss)
    return pitch_rad(sample.acceleration[0], g), roll_rad(sample.acceleration[1], g), pwm
