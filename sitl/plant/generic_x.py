"""A generic quadrotor that is not the estimator's model: quadratic thrust, its own motor lag, drag.

The second plant of qball-sitl, so that fault diagnosis is tried on a vehicle whose physics the
Qball-X4 model (qball_gcs/core/model.py) does not share:
- rotors numbered as the autopilot numbers its outputs: quad X (PX4 and ArduCopter alike)
  1 front right, 2 back left, 3 front left, 4 back right, 1 and 2 turning counter-clockwise seen
  from above; ArduCopter's + frame 1 right, 2 left, 3 front, 4 back, 1 and 2 counter-clockwise;
- each rotor's speed n_i (a fraction of its top speed) follows its command c_i (ESC throttle
  0..1, 1000..2000 us) with a first-order lag n_i' = (c_i - n_i) / tau;
- thrust T_i = (1 - w_i) (k2 n_i^2 + k1 n_i): mostly the square of rotor speed, with a small
  linear term; yaw reaction torque -/+ kappa T_i (a counter-clockwise rotor yaws the body right);
- linear rotor drag on the body-frame air-relative velocity, F = -diag(d_xy, d_xy, d_z) v_air.
Rigid body, frames and the 16-state layout are the Qball model's (paper frame: x forward, y left,
z up; states 12-15 are here the rotor speeds n_i, in output order), so the simulator's ground,
sensors and controller plumbing serve both plants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qball_gcs.core.model import N_STATE
from qball_gcs.shared.compiled import compiled

# Packed constants layout.
(G_M, G_G, G_JX, G_JY, G_JZ, G_K2, G_K1, G_KAPPA, G_TAU, G_DXY, G_DZ) = range(11)
G_RX = 11  # rotor x positions (4)
G_RY = 15  # rotor y positions (4)
G_SPIN = 19  # yaw torque sign per rotor (4): -1 counter-clockwise, +1 clockwise (z up)
G_ALLOC = 23  # (4, 4) thrusts from (U, tau_x, tau_y, tau_z), row-major
N_CONSTS = G_ALLOC + 16

FRAMES = ("x", "plus")


@dataclass(frozen=True)
class Geometry:
    """Rotor positions (paper body frame) and spin signs, in autopilot output order."""

    x_m: tuple[float, float, float, float]
    y_m: tuple[float, float, float, float]
    spin: tuple[float, float, float, float]


def geometry(frame: str, arm_length_m: float) -> Geometry:
    """Quad X or ArduCopter + layout for a centre-to-motor distance."""
    spin = (-1.0, -1.0, 1.0, 1.0)  # outputs 1, 2 counter-clockwise; 3, 4 clockwise
    if frame == "x":
        a = arm_length_m / math.sqrt(2.0)
        return Geometry((a, -a, a, -a), (-a, a, a, -a), spin)
    if frame == "plus":
        d = arm_length_m
        return Geometry((0.0, 0.0, d, -d), (-d, d, 0.0, 0.0), spin)
    raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")


def wrench_matrix(geo: Geometry, kappa_m: float) -> np.ndarray:
    """(4, 4): (U, tau_x, tau_y, tau_z) = M @ rotor thrusts. tau = r x (0, 0, T)."""
    return np.array(
        [
            [1.0] * 4,
            list(geo.y_m),
            [-x for x in geo.x_m],
            [kappa_m * s for s in geo.spin],
        ]
    )


def pack_constants(spec) -> np.ndarray:
    """The compiled functions' constants from a GenericXSpec."""
    geo = geometry(spec.frame, spec.arm_length_m)
    alloc = np.linalg.inv(wrench_matrix(geo, spec.yaw_torque_per_thrust_m))
    head = [
        spec.mass_kg,
        spec.gravity_m_s2,
        spec.inertia_roll_kg_m2,
        spec.inertia_pitch_kg_m2,
        spec.inertia_yaw_kg_m2,
        spec.thrust_quadratic_n,
        spec.thrust_linear_n,
        spec.yaw_torque_per_thrust_m,
        spec.motor_time_constant_s,
        spec.drag_xy_n_s_m,
        spec.drag_z_n_s_m,
    ]
    out = np.concatenate([head, geo.x_m, geo.y_m, geo.spin, alloc.ravel()]).astype(np.float64)
    assert out.shape == (N_CONSTS,)
    return out


def hover_command(spec) -> float:
    """Throttle 0..1 per healthy rotor whose steady thrust carries the weight (inverse curve)."""
    return float(command_for_thrust(spec.mass_kg * spec.gravity_m_s2 / 4.0, pack_constants(spec)))


@compiled
def rotor_thrust(speed, consts):
    """Healthy thrust [N] at normalised rotor speed `speed` (0..1)."""
    n = max(speed, 0.0)
    return consts[G_K2] * n * n + consts[G_K1] * n


@compiled
def command_for_thrust(thrust_n, consts):
    """The throttle whose steady rotor speed gives `thrust_n` (clipped to what a rotor can do)."""
    k2, k1 = consts[G_K2], consts[G_K1]
    t = min(max(thrust_n, 0.0), k2 + k1)
    return (-k1 + math.sqrt(k1 * k1 + 4.0 * k2 * t)) / (2.0 * k2)


@compiled
def _rotation(phi, theta, psi, rot):
    """Body-to-world rotation, ZYX Euler angles (paper frame)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    rot[0, 0] = cpsi * cth
    rot[0, 1] = cpsi * sth * sphi - spsi * cphi
    rot[0, 2] = cpsi * sth * cphi + spsi * sphi
    rot[1, 0] = spsi * cth
    rot[1, 1] = spsi * sth * sphi + cpsi * cphi
    rot[1, 2] = spsi * sth * cphi - cpsi * sphi
    rot[2, 0] = -sth
    rot[2, 1] = cth * sphi
    rot[2, 2] = cth * cphi


@compiled
def body_force(state, loss, wind, consts, rot, force):
    """Thrust plus drag on the body [N], paper body frame, into `force` (3,); returns torques.

    Returns (tau_x, tau_y, tau_z) of the rotors [N m]; `rot` (3, 3) gets the rotation.
    """
    _rotation(state[6], state[7], state[8], rot)
    thrust = 0.0
    tau_x = tau_y = tau_z = 0.0
    for i in range(4):
        t = (1.0 - loss[i]) * rotor_thrust(state[12 + i], consts)
        thrust += t
        tau_x += consts[G_RY + i] * t
        tau_y -= consts[G_RX + i] * t
        tau_z += consts[G_KAPPA] * consts[G_SPIN + i] * t
    for j in range(3):
        air = 0.0
        for i in range(3):  # body components of the air-relative velocity: R^T (v - wind)
            air += rot[i, j] * (state[3 + i] - wind[i])
        force[j] = -(consts[G_DZ] if j == 2 else consts[G_DXY]) * air
    force[2] += thrust
    return tau_x, tau_y, tau_z


@compiled
def state_derivative(state, cmd, loss, wind, consts):
    """d state / dt for throttle commands `cmd` (4,), losses `loss` (4,), wind (3,) [m/s]."""
    out = np.empty(N_STATE)
    state_derivative_into(state, cmd, loss, wind, consts, out)
    return out


@compiled(inline="always")  # inlined into the RK4 stages, as the Qball model's
def state_derivative_into(state, cmd, loss, wind, consts, out):
    """`state_derivative` written into `out` (N_STATE,), as the plant's RK4 stages want it."""
    m, g = consts[G_M], consts[G_G]
    jx, jy, jz = consts[G_JX], consts[G_JY], consts[G_JZ]
    rot = np.empty((3, 3))
    force = np.empty(3)
    tau_x, tau_y, tau_z = body_force(state, loss, wind, consts, rot, force)
    phi, theta = state[6], state[7]
    p, q, r = state[9], state[10], state[11]
    sphi, cphi = math.sin(phi), math.cos(phi)
    cth = math.cos(theta)
    for i in range(3):
        out[i] = state[3 + i]
        out[3 + i] = (rot[i, 0] * force[0] + rot[i, 1] * force[1] + rot[i, 2] * force[2]) / m
    out[5] -= g
    out[6] = p + (q * sphi + r * cphi) * math.tan(theta)
    out[7] = q * cphi - r * sphi
    out[8] = (q * sphi + r * cphi) / cth
    out[9] = (tau_x + (jy - jz) * q * r) / jx
    out[10] = (tau_y + (jz - jx) * p * r) / jy
    out[11] = (tau_z + (jx - jy) * p * q) / jz
    for i in range(4):
        out[12 + i] = (min(max(cmd[i], 0.0), 1.0) - state[12 + i]) / consts[G_TAU]


@compiled
def specific_force(state, loss, wind, consts):
    """What an accelerometer at the centre of mass reads in flight, paper body frame [m/s^2]."""
    rot = np.empty((3, 3))
    force = np.empty(3)
    body_force(state, loss, wind, consts, rot, force)
    return force / consts[G_M]


@compiled
def _spread(values):
    return values.max(), values.min()


@compiled
def allocate(u_z, tau_x, tau_y, tau_z, consts, cmd_out):
    """Rotor throttles for a wrench, through the thrust curve's inverse, into `cmd_out` (4,).

    Thrusts within [0, max]: if roll, pitch and yaw torques span more than a rotor's range, yaw
    is scaled down first (roll and pitch keep priority); then the collective is shifted into
    range, as the controller's own mixer does.
    """
    t_max = consts[G_K2] + consts[G_K1]
    base = np.empty(4)
    yaw = np.empty(4)
    for i in range(4):
        row = G_ALLOC + 4 * i
        base[i] = consts[row + 1] * tau_x + consts[row + 2] * tau_y
        yaw[i] = consts[row + 3] * tau_z
    fraction = 1.0
    high, low = _spread(base + yaw)
    if high - low > t_max:
        lo_f, hi_f = 0.0, 1.0
        b_high, b_low = _spread(base)
        if b_high - b_low < t_max:
            for _ in range(30):
                mid = 0.5 * (lo_f + hi_f)
                h, lw = _spread(base + mid * yaw)
                if h - lw > t_max:
                    hi_f = mid
                else:
                    lo_f = mid
        fraction = lo_f
    thrusts = base + fraction * yaw
    high, low = _spread(thrusts)
    shift = 0.0
    for i in range(4):
        shift += consts[G_ALLOC + 4 * i] * u_z
    shift *= 0.25  # the collective's share per rotor (equal on a symmetric frame)
    if high + shift > t_max:
        shift = t_max - high
    elif low + shift < 0.0:
        shift = -low
    for i in range(4):
        cmd_out[i] = command_for_thrust(thrusts[i] + shift, consts)
