"""Flatness and the mixer: the inverse against the forward mixer, the paper's printed eq 19, and
the feed-forward PWM integrated through the simplified model (eq 1) reproducing the trajectory."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from qball_gcs.core import flatness
from qball_gcs.core.flatness import Wrench
from qball_gcs.core.reference import Trajectory

losses = st.tuples(*[st.floats(0.0, 0.9)] * 4)
wrenches = st.builds(
    Wrench,
    st.floats(0.0, 30.0),
    st.floats(-2.0, 2.0),
    st.floats(-2.0, 2.0),
    st.floats(-0.5, 0.5),
)


@given(wrench=wrenches, loss=losses)
def test_inverse_mixer_inverts_the_forward_mixer(qball, wrench, loss):
    pwm = flatness.rotor_pwm_from_wrench(qball, wrench, loss)
    back = flatness.wrench_from_rotor_pwm(qball, pwm, loss)
    for got, want in zip(
        (back.u_z_n, back.u_theta_nm, back.u_phi_nm, back.u_psi_nm),
        (wrench.u_z_n, wrench.u_theta_nm, wrench.u_phi_nm, wrench.u_psi_nm),
        strict=True,
    ):
        assert got == pytest.approx(want, abs=1e-9)


def test_matches_paper_eq19(qball):
    """u1 = mg/4K + J1 F2''''/(2gKL), u2 = mg/4K - ..., u3 = mg/4K - J2 F3''''/(2gKL), u4 = +."""
    snap_x, snap_y = 3.0, -2.0
    wrench = flatness.wrench_from_flat(qball, snap_x, snap_y, 0.0, 0.0)
    u = flatness.rotor_pwm_from_wrench(qball, wrench)
    g, k, arm = qball.gravity_m_s2, qball.thrust_gain_n, qball.arm_length_m
    hover = qball.mass_kg * g / (4 * k)
    dx = qball.inertia_pitch_kg_m2 * snap_x / (2 * g * k * arm)
    dy = qball.inertia_roll_kg_m2 * snap_y / (2 * g * k * arm)
    assert u == pytest.approx((hover + dx, hover - dx, hover - dy, hover + dy), abs=1e-15)


def test_lost_rotor_cannot_be_commanded(qball):
    wrench = flatness.wrench_from_flat(qball, 0.0, 0.0, 0.0, 0.0)
    assert flatness.rotor_pwm_from_wrench(qball, wrench, (0, 1.0, 0, 0))[1] == math.inf


def test_faulty_rotor_needs_more_pwm_for_the_same_thrust(qball):
    wrench = flatness.wrench_from_flat(qball, 0.0, 0.0, 0.0, 0.0)
    u = flatness.rotor_pwm_from_wrench(qball, wrench, (0, 0.4, 0, 0))
    assert u[1] == pytest.approx(qball.hover_pwm / 0.6)
    assert u[0] == pytest.approx(qball.hover_pwm)


def test_feedforward_flies_the_simplified_model(qball):
    """Integrate eq 1 driven by the feed-forward PWM through the forward mixer: the position
    follows the planned trajectory (pins the signs of flatness, mixer and attitude)."""
    traj = Trajectory.between((0, 0, 0.3, 0), (-1.5, 0.8, 0.5, 0.3), 5.46)
    g, m = qball.gravity_m_s2, qball.mass_kg
    j1, j2, j3 = qball.inertia_pitch_kg_m2, qball.inertia_roll_kg_m2, qball.inertia_yaw_kg_m2

    def rhs(t, s):
        x, vx, th, dth, y, vy, ph, dph, z, vz, psi, dpsi = s
        _, _, pwm = flatness.feedforward_from_sample(qball, traj.at(t))
        wr = flatness.wrench_from_rotor_pwm(qball, pwm)
        return [
            vx,
            g * th,
            dth,
            wr.u_theta_nm / j1,
            vy,
            -g * ph,
            dph,
            wr.u_phi_nm / j2,
            vz,
            wr.u_z_n / m - g,
            dpsi,
            wr.u_psi_nm / j3,
        ]

    s0 = traj.at(0.0)
    state0 = []
    for axis, sign in ((0, 1.0), (1, -1.0)):  # x with theta = x''/g, y with phi = -y''/g
        state0 += [
            s0.position[axis],
            s0.velocity[axis],
            sign * s0.acceleration[axis] / g,
            sign * s0.jerk[axis] / g,
        ]
    state0 += [s0.position[2], s0.velocity[2], s0.position[3], s0.velocity[3]]
    sol = solve_ivp(rhs, (0, 5.46), state0, rtol=1e-10, atol=1e-12, dense_output=True)
    for t in np.linspace(0, 5.46, 12):
        want = traj.at(t).position
        got = sol.sol(t)
        assert (got[0], got[4], got[8], got[10]) == pytest.approx(want, abs=1e-6)
        pitch, roll, _ = flatness.feedforward_from_sample(qball, traj.at(t))
        assert got[2] == pytest.approx(pitch, abs=1e-6)
        assert got[6] == pytest.approx(roll, abs=1e-6)
