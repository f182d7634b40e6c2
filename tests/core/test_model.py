"""The nonlinear model against independent checks: hover equilibrium, free fall, motor lag,
the mixer's torque signs and the small-angle model of paper eq 1."""

import math

import numpy as np
import pytest

from qball_gcs.core import model


def _consts(params):
    return model.model_constants(params)


def test_hover_is_an_equilibrium(qball):
    state = model.hover_state(qball, z_m=0.3)
    deriv = model.state_derivative(state, np.full(4, qball.hover_pwm), np.zeros(4), _consts(qball))
    assert np.max(np.abs(deriv)) < 1e-12


def test_motors_off_fall_at_g(qball):
    state = model.hover_state(qball, z_m=10.0)
    state[model.IMOTOR :] = 0.0
    end = model.integrate(state, np.zeros(4), np.zeros(4), _consts(qball), 1e-3, 1000)
    assert end[model.IZ] == pytest.approx(10.0 - 0.5 * qball.gravity_m_s2, abs=1e-9)


def test_motor_lag_is_first_order(qball):
    state = model.hover_state(qball)
    state[model.IMOTOR :] = 0.0
    cmd = np.full(4, 0.04)
    t_s = 0.1
    end = model.integrate(state, cmd, np.zeros(4), _consts(qball), 1e-4, 1000)
    expected = 0.04 * (1.0 - math.exp(-qball.motor_bandwidth_rad_s * t_s))
    assert end[model.IMOTOR] == pytest.approx(expected, rel=1e-9)


def test_commands_saturate(qball):
    state = model.hover_state(qball)
    deriv = model.state_derivative(state, np.full(4, 1.0), np.zeros(4), _consts(qball))
    omega = qball.motor_bandwidth_rad_s
    assert deriv[model.IMOTOR] == pytest.approx(omega * (qball.pwm_saturation - qball.hover_pwm))


def test_small_angle_model_matches_paper_eq1(qball):
    """Near hover the full model reduces to eq 1: x'' = g theta, y'' = -g phi, J1 q' = u_theta."""
    consts = _consts(qball)
    state = model.hover_state(qball)
    state[model.ITHETA], state[model.IPHI] = 1e-4, -2e-4
    delta = 1e-4
    state[model.IMOTOR :] += np.array([delta, -delta, delta, -delta])
    cmd = state[model.IMOTOR :].copy()
    deriv = model.state_derivative(state, cmd, np.zeros(4), consts)
    g, k, arm = qball.gravity_m_s2, qball.thrust_gain_n, qball.arm_length_m
    assert deriv[model.IVX] == pytest.approx(g * 1e-4, rel=1e-6)
    assert deriv[model.IVY] == pytest.approx(-g * -2e-4, rel=1e-6)
    assert deriv[model.IQ] == pytest.approx(k * arm * 2 * delta / qball.inertia_pitch_kg_m2)
    assert deriv[model.IP] == pytest.approx(k * arm * 2 * delta / qball.inertia_roll_kg_m2)


def test_rotor_loss_scales_thrust(qball):
    state = model.hover_state(qball)
    loss = np.array([0.0, 0.4, 0.0, 0.0])
    deriv = model.state_derivative(state, state[model.IMOTOR :], loss, _consts(qball))
    lost_force_n = 0.4 * qball.thrust_gain_n * qball.hover_pwm
    assert deriv[model.IVZ] == pytest.approx(-lost_force_n / qball.mass_kg)
    assert deriv[model.IQ] == pytest.approx(
        qball.arm_length_m * lost_force_n / qball.inertia_pitch_kg_m2
    )
