"""Independent oracle for the planner's tests: the reference model of eq 6 propagated exactly with
a matrix exponential on a dense grid (no closed form reused), and pitch, roll and rotor PWM
sampled from it through eqs 3-4 and the inverse mixer."""

from __future__ import annotations

import numpy as np

from qball_gcs.core import flatness


def matrix_exponential(a: np.ndarray) -> np.ndarray:
    """exp(a) by scaling and squaring of a Taylor series (small matrices; no closed form)."""
    squarings = max(0, int(np.ceil(np.log2(max(np.abs(a).sum(), 1e-300)))) + 1)
    scaled = a / 2.0**squarings
    term = np.eye(len(a))
    total = term.copy()
    for k in range(1, 20):
        term = term @ scaled / k
        total = total + term
    for _ in range(squarings):
        total = total @ total
    return total


def sampled_derivatives(distance, start_rate, omega, t_s, n_points):
    """F'' and F'''' of one axis (start 0, target `distance`) on n_points over [0, t_s]."""
    a = np.array([[0.0, 1.0], [-(omega**2), -2.0 * omega]])
    (p00, p01), (p10, p11) = matrix_exponential(a * t_s / (n_points - 1)).tolist()  # one exact step
    e0, e1 = -distance, start_rate  # state minus the equilibrium (distance, 0)
    rows = []
    for _ in range(n_points):
        rows.append((e0, e1))
        e0, e1 = p00 * e0 + p01 * e1, p10 * e0 + p11 * e1
    errors = np.array(rows)
    f, f1 = errors[:, 0] + distance, errors[:, 1]
    f2 = -2.0 * omega * f1 - omega**2 * (f - distance)
    f3 = -2.0 * omega * f2 - omega**2 * f1
    f4 = -2.0 * omega * f3 - omega**2 * f2
    return f2, f4


def sampled_quantities(vehicle, distances, start_rates, t_s, c, loss, n_points=2001):
    """(pitch_rad, roll_rad, pwm (4, n)) sampled along the leg."""
    omega = c / t_s
    per_axis = [
        sampled_derivatives(d, v, omega, t_s, n_points)
        for d, v in zip(distances, start_rates, strict=True)
    ]
    (ax, sx), (ay, sy), (az, _), (ayaw, _) = per_axis
    g = vehicle.gravity_m_s2
    wrench = flatness.wrench_from_flat(vehicle, sx, sy, az, ayaw)
    pwm = np.array(flatness.rotor_pwm_from_wrench(vehicle, wrench, loss))
    return flatness.pitch_rad(ax, g), flatness.roll_rad(ay, g), pwm


def worst_relative_excess(vehicle, limits, distances, start_rates, t_s, c, loss):
    """max over limits of (sampled peak - limit) / limit: <= 0 when the leg respects them."""
    pitch, roll, pwm = sampled_quantities(vehicle, distances, start_rates, t_s, c, loss)
    excess = []
    if limits.theta_max_deg is not None:
        bound = limits.rho_theta * limits.theta_max_rad
        excess.append(np.max(np.abs(pitch)) / bound - 1.0)
    if limits.phi_max_deg is not None:
        bound = limits.rho_phi * limits.phi_max_rad
        excess.append(np.max(np.abs(roll)) / bound - 1.0)
    if limits.u_max is not None:
        bound = limits.rho_u * limits.u_max
        excess.append(np.max(pwm) / bound - 1.0)
        excess.append(-np.min(pwm) / bound)
    return max(excess)
