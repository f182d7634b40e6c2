"""Exact extrema, over a whole leg, of any quantity that is linear in the flat outputs' derivatives.

Pitch, roll and every rotor's PWM along a reference (core/reference.py) are
    q(t) = offset + sum_{axis, order} coef * F_axis^(order)(t),
and because all axes share one natural frequency w, each derivative is e^(-tau) (P + Q tau) in
normalised time tau = w t. So is their sum, whose derivative e^(-tau) (Q - P - Q tau) vanishes
only at tau* = 1 - P / Q (a maximum when Q > 0). The maximum of q over [0, t_s] is therefore the
largest of q at tau = 0, tau = c and tau* (when inside): closed form, with the start velocity of
eq 8 included. P and Q are polynomials in w, kept as coefficient lists so that a solver can
evaluate them for any settling time cheaply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from qball_gcs.core.flatness import HEALTHY
from qball_gcs.core.params import VehicleParams

X, Y, Z, YAW = range(4)
ROTORS = ("rotor1", "rotor2", "rotor3", "rotor4")


@dataclass(frozen=True, slots=True)
class LinearQuantity:
    """q = offset + sum coef * F_axis^(order), terms as ((axis index, order), coef)."""

    name: str
    offset: float
    terms: tuple[tuple[tuple[int, int], float], ...]

    def scaled(self, factor: float) -> LinearQuantity:
        terms = tuple((key, coef * factor) for key, coef in self.terms)
        return LinearQuantity(self.name, self.offset * factor, terms)


def pitch_quantity(vehicle: VehicleParams) -> LinearQuantity:
    """theta = x'' / g (eq 3), rad."""
    return LinearQuantity("pitch", 0.0, (((X, 2), 1.0 / vehicle.gravity_m_s2),))


def roll_quantity(vehicle: VehicleParams) -> LinearQuantity:
    """phi = -y'' / g (eq 3), rad."""
    return LinearQuantity("roll", 0.0, (((Y, 2), -1.0 / vehicle.gravity_m_s2),))


def rotor_quantities(
    vehicle: VehicleParams, loss: tuple[float, ...] = HEALTHY
) -> tuple[LinearQuantity, ...]:
    """Commanded PWM u_i = f_i / (K (1 - w_i)) along the trajectory (eqs 2, 4, 18-19).

    f_i = m (z'' + g) / 4 +- J3 yaw'' / (4 Kpsi) +- J1 x'''' / (2 g L) or -+ J2 y'''' / (2 g L).
    Rotors with loss 1 are left out: they cannot be commanded to anything (the caller says so).
    """
    m, g, arm = vehicle.mass_kg, vehicle.gravity_m_s2, vehicle.arm_length_m
    z_acc = m / 4.0
    yaw_acc = vehicle.inertia_yaw_kg_m2 / (4.0 * vehicle.yaw_gain_m)
    x_snap = vehicle.inertia_pitch_kg_m2 / (2.0 * g * arm)
    y_snap = -vehicle.inertia_roll_kg_m2 / (2.0 * g * arm)
    # (yaw sign, x-snap sign, y-snap sign) per rotor, from the mixer.
    signs = ((1, 1, 0), (1, -1, 0), (-1, 0, 1), (-1, 0, -1))
    quantities = []
    for name, (s_yaw, s_x, s_y), w in zip(ROTORS, signs, loss, strict=True):
        thrust = LinearQuantity(
            name,
            m * g / 4.0,
            (
                ((Z, 2), z_acc),
                ((YAW, 2), s_yaw * yaw_acc),
                ((X, 4), s_x * x_snap),
                ((Y, 4), s_y * y_snap),
            ),
        )
        quantities.append(
            thrust.scaled(1.0 / (vehicle.thrust_gain_n * (1.0 - w))) if w < 1 else None
        )
    return tuple(quantities)


@dataclass(frozen=True, slots=True)
class ExpLinearForm:
    """q(tau) = offset + e^(-tau) (P(w) + Q(w) tau); P, Q as coefficients of w^0..w^4."""

    name: str
    offset: float
    p_poly: tuple[float, float, float, float, float]
    q_poly: tuple[float, float, float, float, float]

    def negated(self) -> ExpLinearForm:
        return ExpLinearForm(
            self.name,
            -self.offset,
            tuple(-a for a in self.p_poly),  # type: ignore[arg-type]
            tuple(-a for a in self.q_poly),  # type: ignore[arg-type]
        )

    def coefficients(self, omega_rad_s: float) -> tuple[float, float]:
        """(P, Q) at natural frequency omega (Horner)."""
        p0, p1, p2, p3, p4 = self.p_poly
        q0, q1, q2, q3, q4 = self.q_poly
        w = omega_rad_s
        return (
            p0 + w * (p1 + w * (p2 + w * (p3 + w * p4))),
            q0 + w * (q1 + w * (q2 + w * (q3 + w * q4))),
        )

    def maximum(self, omega_rad_s: float, c: float) -> tuple[float, float]:
        """(max of q over tau in [0, c], the tau where it is reached)."""
        p, q = self.coefficients(omega_rad_s)
        best, best_tau = p, 0.0
        at_end = math.exp(-c) * (p + c * q)
        if at_end > best:
            best, best_tau = at_end, c
        if q > 0.0:
            tau_star = 1.0 - p / q
            if 0.0 < tau_star < c:
                inside = q * math.exp(-tau_star)
                if inside > best:
                    best, best_tau = inside, tau_star
        return self.offset + best, best_tau


def exp_linear_form(
    quantity: LinearQuantity, distances: tuple[float, ...], start_rates: tuple[float, ...]
) -> ExpLinearForm:
    """The quantity along the eq 8 reference for these distances D and start rates V0 per axis.

    From reference.py, F^(n) = (-1)^n e^(-tau) [ (n-1) D w^n - n V0 w^(n-1)
                                             + (V0 w^(n-1) - D w^n) tau ].
    """
    p_poly = [0.0] * 5
    q_poly = [0.0] * 5
    for (axis, order), coef in quantity.terms:
        if coef == 0.0:
            continue
        k = coef * (-1.0 if order % 2 else 1.0)
        d, v0 = distances[axis], start_rates[axis]
        p_poly[order] += k * (order - 1) * d
        p_poly[order - 1] -= k * order * v0
        q_poly[order - 1] += k * v0
        q_poly[order] -= k * d
    return ExpLinearForm(quantity.name, quantity.offset, tuple(p_poly), tuple(q_poly))  # type: ignore[arg-type]
