"""Qball-X4 nonlinear model with PWM inputs, first-order motor lag and rotor faults.

One model, shared by the SITL plant (`sitl/`) and the estimator (`core/ukf.py`), so that what the
filter assumes is what the simulator does.

Frame (the paper's): world x forward, y left, z up; body rates p, q, r about body x, y, z; Euler
angles roll phi, pitch theta, yaw psi in ZYX order. Mixer (paper eq 2) with effective thrust
f_i = K (1 - w_i) m_i, where m_i is the lagged motor PWM:
    u_z = sum f_i,  u_theta = L (f1 - f2),  u_phi = L (f3 - f4),  u_psi = Kpsi (f1 + f2 - f3 - f4)
Translation (paper ref [8]): m a = u_z R e3 - m g e3. Rotation: Euler's equations with
Jx = J2 (roll), Jy = J1 (pitch), Jz = J3 (yaw). Motors: m_i' = omega (sat(u_cmd_i) - m_i).

State vector, shape (16,), float64:
    0-2 x, y, z [m]; 3-5 vx, vy, vz [m/s]; 6-8 phi, theta, psi [rad]; 9-11 p, q, r [rad/s];
    12-15 motor PWM m1..m4 [-].
The step functions are compiled with numba: they take the packed constants of
`model_constants(params)` (layout: the C_* indices) rather than the pydantic object. The RK4 is
the shared one (`qball_gcs.shared.rk4`): `rk4_step_into` is it for this model, in place, as the
filter's predict and the SITL plant run it.
"""

from __future__ import annotations

import math

import numpy as np

from qball_gcs.core.params import VehicleParams
from qball_gcs.shared.compiled import compiled
from qball_gcs.shared.rk4 import rk4_stepper

N_STATE = 16
IX, IY, IZ, IVX, IVY, IVZ, IPHI, ITHETA, IPSI, IP, IQ, IR = range(12)
IMOTOR = 12  # first of the four motor states

# Indices into the packed constants (model_constants): mass [kg], gravity [m/s^2], arm length [m],
# thrust gain K [N], yaw gain Kpsi [m], inertias roll, pitch, yaw [kg m^2], motor bandwidth
# [rad/s], PWM saturation [-].
C_MASS, C_GRAVITY, C_ARM, C_THRUST_GAIN, C_YAW_GAIN = range(5)
C_JX, C_JY, C_JZ, C_MOTOR_BANDWIDTH, C_PWM_SATURATION = range(5, 10)
N_CONSTS = 10


def model_constants(params: VehicleParams) -> np.ndarray:
    """Pack parameters for the compiled functions, shape (N_CONSTS,), in C_* order."""
    return np.array(
        [
            params.mass_kg,
            params.gravity_m_s2,
            params.arm_length_m,
            params.thrust_gain_n,
            params.yaw_gain_m,
            params.inertia_roll_kg_m2,
            params.inertia_pitch_kg_m2,
            params.inertia_yaw_kg_m2,
            params.motor_bandwidth_rad_s,
            params.pwm_saturation,
        ],
        dtype=np.float64,
    )


def hover_state(params: VehicleParams, x_m=0.0, y_m=0.0, z_m=0.0, psi_rad=0.0) -> np.ndarray:
    """A state at rest at the given position with every motor at hover PWM."""
    state = np.zeros(N_STATE)
    state[IX], state[IY], state[IZ], state[IPSI] = x_m, y_m, z_m, psi_rad
    state[IMOTOR:] = params.hover_pwm
    return state


@compiled
def state_derivative(state, pwm_cmd, loss, consts):
    """d state / dt for motor commands `pwm_cmd` (4,) and losses of effectiveness `loss` (4,)."""
    out = np.empty(N_STATE)
    state_derivative_into(state, pwm_cmd, loss, consts, out)
    return out


@compiled(inline="always")  # inlined into the RK4 stages: 20 % faster than a call
def state_derivative_into(state, pwm_cmd, loss, consts, out):
    """`state_derivative` written into `out` (N_STATE,): the plant's and the filter's inner loops
    reuse one array instead of allocating one per stage."""
    m, g, arm = consts[C_MASS], consts[C_GRAVITY], consts[C_ARM]
    k, kpsi = consts[C_THRUST_GAIN], consts[C_YAW_GAIN]
    jx, jy, jz = consts[C_JX], consts[C_JY], consts[C_JZ]
    omega, sat = consts[C_MOTOR_BANDWIDTH], consts[C_PWM_SATURATION]
    phi, theta, psi = state[IPHI], state[ITHETA], state[IPSI]
    p, q, r = state[IP], state[IQ], state[IR]
    f1 = k * (1.0 - loss[0]) * state[IMOTOR]
    f2 = k * (1.0 - loss[1]) * state[IMOTOR + 1]
    f3 = k * (1.0 - loss[2]) * state[IMOTOR + 2]
    f4 = k * (1.0 - loss[3]) * state[IMOTOR + 3]
    u_z = f1 + f2 + f3 + f4
    tau_theta = arm * (f1 - f2)
    tau_phi = arm * (f3 - f4)
    tau_psi = kpsi * (f1 + f2 - f3 - f4)

    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)

    out[IX] = state[IVX]
    out[IY] = state[IVY]
    out[IZ] = state[IVZ]
    out[IVX] = u_z / m * (cphi * sth * cpsi + sphi * spsi)
    out[IVY] = u_z / m * (cphi * sth * spsi - sphi * cpsi)
    out[IVZ] = u_z / m * cphi * cth - g
    out[IPHI] = p + (q * sphi + r * cphi) * sth / cth
    out[ITHETA] = q * cphi - r * sphi
    out[IPSI] = (q * sphi + r * cphi) / cth
    out[IP] = (tau_phi + (jy - jz) * q * r) / jx
    out[IQ] = (tau_theta + (jz - jx) * p * r) / jy
    out[IR] = (tau_psi + (jx - jy) * p * q) / jz
    for i in range(4):
        command = min(max(pwm_cmd[i], 0.0), sat)
        out[IMOTOR + i] = omega * (command - state[IMOTOR + i])


@compiled(inline="always")
def _derivative_of_inputs(state, inputs, out):
    """state_derivative_into with the inputs as the shared RK4 hands them: (pwm_cmd, loss,
    consts)."""
    pwm_cmd, loss, consts = inputs
    state_derivative_into(state, pwm_cmd, loss, consts, out)


# One RK4 step of the model in place: rk4_step_into(state, dt_s, stage, slopes, (pwm_cmd, loss,
# consts)), stage (N_STATE,) and slopes (4, N_STATE) scratch (see qball_gcs.shared.rk4).
rk4_step_into = rk4_stepper(_derivative_of_inputs, N_STATE)


@compiled
def rk4_step(state, pwm_cmd, loss, consts, dt_s):
    """One classical Runge-Kutta step of `dt_s` seconds with the inputs held; a new state."""
    out = state.copy()
    rk4_step_into(out, dt_s, np.empty(N_STATE), np.empty((4, N_STATE)), (pwm_cmd, loss, consts))
    return out


@compiled
def integrate(state, pwm_cmd, loss, consts, dt_s, n_steps):
    """`n_steps` RK4 steps of `dt_s` with the inputs held; returns the final state (a new array)."""
    out = state.copy()
    stage, slopes, inputs = np.empty(N_STATE), np.empty((4, N_STATE)), (pwm_cmd, loss, consts)
    for _ in range(n_steps):
        rk4_step_into(out, dt_s, stage, slopes, inputs)
    return out
