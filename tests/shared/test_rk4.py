"""The one RK4 (qball_gcs.shared.rk4) against independent oracles: the exact solution of a linear
ODE (the matrix exponential) and its fourth order of convergence, scipy's solve_ivp on the
nonlinear Qball-X4 model, and the three users of the step (model, filter, plant) holding the
same arithmetic bit for bit."""

import math

import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from qball_gcs.core import model
from qball_gcs.core.ukf import propagate_sigmas
from qball_gcs.shared.rk4 import rk4_stepper
from sitl.plant import dynamics

# x' = A x + b u: a lightly damped oscillator and a decay, driven by a held input u
A = np.array([[0.0, 1.0, 0.0], [-4.0, -0.3, 0.0], [0.0, 0.0, -1.5]])
B = np.array([0.0, 1.0, 2.0])


@njit
def _linear_into(state, inputs, out):
    a, b, u = inputs
    for i in range(state.shape[0]):
        acc = b[i] * u
        for j in range(state.shape[0]):
            acc += a[i, j] * state[j]
        out[i] = acc


_linear_step = rk4_stepper(_linear_into, 3)


def _integrate_linear(x0, u, t_s, n_steps):
    state, stage, slopes = x0.copy(), np.empty(3), np.empty((4, 3))
    for _ in range(n_steps):
        _linear_step(state, t_s / n_steps, stage, slopes, (A, B, u))
    return state


def _exact_linear(x0, u, t_s):
    """x(t) = e^(At) x0 + A^-1 (e^(At) - I) b u (A is invertible)."""
    phi = expm(A * t_s)
    return phi @ x0 + np.linalg.solve(A, (phi - np.eye(3)) @ B) * u


def test_a_linear_ode_is_integrated_to_its_exact_solution():
    x0, u = np.array([1.0, -0.5, 0.2]), 0.7
    end = _integrate_linear(x0, u, 2.0, 400)
    assert np.max(np.abs(end - _exact_linear(x0, u, 2.0))) < 1e-9
    assert np.max(np.abs(end - x0)) > 0.5  # it moved


def test_the_error_falls_with_the_fourth_power_of_the_step():
    x0, u, t_s = np.array([1.0, -0.5, 0.2]), 0.7, 2.0
    exact = _exact_linear(x0, u, t_s)
    errors = [np.max(np.abs(_integrate_linear(x0, u, t_s, n) - exact)) for n in (10, 20, 40, 80)]
    orders = [math.log2(coarse / fine) for coarse, fine in zip(errors, errors[1:], strict=False)]
    assert orders == pytest.approx([4.0, 4.0, 4.0], abs=0.15)


def test_the_qball_model_is_integrated_as_solve_ivp_does(qball):
    """A climbing, turning manoeuvre with a rotor fault: model.integrate at 1 ms against scipy's
    DOP853 at tight tolerances on the same derivative."""
    consts = model.model_constants(qball)
    state = model.hover_state(qball, z_m=1.0, psi_rad=0.4)
    state[model.IP : model.IR + 1] = 0.2, -0.1, 0.3
    pwm = qball.hover_pwm * np.array([1.04, 1.0, 1.02, 0.99])
    loss = np.array([0.0, 0.1, 0.0, 0.0])

    def rhs(_t, x):
        return model.state_derivative(x, pwm, loss, consts)

    oracle = solve_ivp(rhs, (0.0, 1.0), state, method="DOP853", rtol=1e-12, atol=1e-12)
    end = model.integrate(state, pwm, loss, consts, 1e-3, 1000)
    # the yaw rate reaches 24 rad/s; a first- or second-order slip would be 1e-4 off, not 1e-9
    assert np.max(np.abs(end - oracle.y[:, -1])) < 1e-8
    assert np.max(np.abs(end - state)) > 1.0


def test_model_filter_and_plant_step_alike_bit_for_bit(qball):
    """model.rk4_step, a sigma point of the filter's predict and the still-air Qball plant are
    one RK4 of one derivative: the same floats."""
    consts = model.model_constants(qball)
    rng = np.random.default_rng(3)
    state = model.hover_state(qball, z_m=1.0, psi_rad=0.2) + rng.normal(0.0, 0.01, model.N_STATE)
    pwm = qball.hover_pwm + rng.normal(0.0, 0.003, 4)
    loss = np.array([0.0, 0.3, 0.0, 0.1])
    expected = model.rk4_step(state, pwm, loss, consts, 0.01)
    assert np.max(np.abs(expected - state)) > 1e-4

    sigma = np.concatenate([state, loss]).reshape(1, -1)
    filtered = propagate_sigmas(sigma, np.array([0.01]), pwm.reshape(1, 4), consts, 0.01)
    assert np.array_equal(filtered[0, : model.N_STATE], expected)

    plant = state.copy()
    still_air = (dynamics.PLANT_QBALL, False, pwm, loss, np.zeros(3), consts, np.zeros(1),
                 np.zeros(2))  # fmt: skip
    dynamics.plant_step(plant, 0.01, np.empty(16), np.empty((4, 16)), *still_air)
    assert np.array_equal(plant, expected)
