"""Reference trajectories against independent oracles: the defining ODE (eq 6), finite
differences, the 2 % settling definition, and continuity at a re-plan (eq 8)."""

import dataclasses
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qball_gcs.core.reference import C_EXACT, C_PAPER, AxisReference, Trajectory

finite = st.floats(-5.0, 5.0, allow_nan=False)
omegas = st.floats(0.2, 10.0)


def test_exact_constant_is_the_two_percent_root():
    assert (1.0 + C_EXACT) * math.exp(-C_EXACT) == pytest.approx(0.02, abs=1e-15)
    assert pytest.approx(C_EXACT, abs=0.004) == C_PAPER


def test_from_rest_is_eq7():
    ref = AxisReference(target=-1.5, start=0.0, start_rate=0.0, omega_rad_s=2.0)
    for t in (0.0, 0.3, 1.0, 4.0):
        eq7 = (1.0 - (1.0 + 2.0 * t) * math.exp(-2.0 * t)) * -1.5
        assert ref.derivative(t, 0) == pytest.approx(eq7, abs=1e-15)
        # the derivatives printed in the notes
        w, r, e = 2.0, -1.5, math.exp(-2.0 * t)
        assert ref.derivative(t, 1) == pytest.approx(r * w**2 * t * e, abs=1e-14)
        assert ref.derivative(t, 2) == pytest.approx(r * w**2 * (1 - w * t) * e, abs=1e-14)
        assert ref.derivative(t, 3) == pytest.approx(r * w**3 * (w * t - 2) * e, abs=1e-14)
        assert ref.derivative(t, 4) == pytest.approx(r * w**4 * (3 - w * t) * e, abs=1e-13)


@given(target=finite, start=finite, rate=finite, omega=omegas, t=st.floats(0.0, 20.0))
def test_solves_the_reference_model_eq6(target, start, rate, omega, t):
    """F'' = -2 w F' - w^2 F + w^2 R, and every higher derivative obeys the same ODE."""
    ref = AxisReference(target, start, rate, omega)
    d = ref.derivatives(t)
    scale = 1.0 + abs(target) + abs(start) + abs(rate) / omega
    for n in range(2, 5):
        forcing = omega**2 * target if n == 2 else 0.0
        rhs = -2.0 * omega * d[n - 1] - omega**2 * d[n - 2] + forcing
        assert d[n] == pytest.approx(rhs, abs=1e-9 * scale * omega**n)


@settings(max_examples=50)
@given(target=finite, start=finite, rate=finite, omega=st.floats(0.3, 3.0), t=st.floats(0.1, 8.0))
def test_derivatives_match_finite_differences(target, start, rate, omega, t):
    ref = AxisReference(target, start, rate, omega)
    h = 1e-4
    for n in range(4):
        central = (ref.derivative(t + h, n) - ref.derivative(t - h, n)) / (2 * h)
        exact = ref.derivative(t, n + 1)
        scale = (1.0 + abs(target - start) + abs(rate)) * (1.0 + omega) ** (n + 1)
        assert central == pytest.approx(exact, abs=1e-6 * scale)


@given(target=finite, start=finite, rate=finite, omega=omegas)
def test_replan_is_continuous_in_position_and_velocity(target, start, rate, omega):
    ref = AxisReference(target, start, rate, omega)
    assert ref.derivative(0.0, 0) == pytest.approx(start, abs=1e-12)
    assert ref.derivative(0.0, 1) == pytest.approx(rate, abs=1e-12)


def test_replanning_mid_leg_continues_the_flown_trajectory():
    """Re-plan at t_rep from the first leg's own state: position and velocity carry over."""
    first = Trajectory.between((0, 0, 0.3, 0), (-1.5, 0.5, 0.3, 0), 5.46)
    t_rep = 2.0
    here = first.at(t_rep)
    second = Trajectory.between(here.position, (-1.5, 0.5, 0.3, 0), 12.0, start_rate=here.velocity)
    there = second.at(0.0)
    np.testing.assert_allclose(there.position, here.position, atol=1e-12)
    np.testing.assert_allclose(there.velocity, here.velocity, atol=1e-12)


def test_settles_to_two_percent_at_the_settling_time():
    traj = Trajectory.between((0, 0, 0, 0), (-1.5, 2.0, 0.5, 1.0), 5.46)
    end = traj.at(5.46)
    for value, target in zip(end.position, (-1.5, 2.0, 0.5, 1.0), strict=True):
        assert abs(value - target) == pytest.approx(0.02 * abs(target), rel=1e-12)
    assert traj.duration_s == 5.46
    assert traj.target == (-1.5, 2.0, 0.5, 1.0)


def test_before_start_is_the_start():
    traj = Trajectory.between((1.0, 0, 0, 0), (2.0, 0, 0, 0), 3.0)
    before, start = traj.at(-1.0), traj.at(0.0)
    assert (before.position, before.velocity, before.acceleration, before.snap) == (
        start.position,
        start.velocity,
        start.acceleration,
        start.snap,
    )


def test_rejects_non_positive_settling_time():
    with pytest.raises(ValueError):
        Trajectory.between((0, 0, 0, 0), (1, 0, 0, 0), 0.0)


@settings(max_examples=200, deadline=None)
@given(target=finite, start=finite, rate=finite, omega=omegas, t=st.floats(-1.0, 20.0))
def test_all_derivatives_at_once_are_each_derivative_to_the_bit(target, start, rate, omega, t):
    ref = AxisReference(target=target, start=start, start_rate=rate, omega_rad_s=omega)
    assert ref.derivatives(t) == tuple(ref.derivative(t, order) for order in range(5))


def test_a_copied_or_unpickled_reference_has_its_own_coefficients():
    """The time-free coefficients are computed at construction: a replace() or a pickle round
    trip (a trajectory sent to a Dask worker) gives the reference of its own fields."""
    ref = AxisReference(target=1.0, start=0.0, start_rate=0.3, omega_rad_s=2.0)
    moved = dataclasses.replace(ref, target=-2.0)
    assert moved.derivatives(0.7) == AxisReference(-2.0, 0.0, 0.3, 2.0).derivatives(0.7)
    assert pickle.loads(pickle.dumps(moved)).derivatives(0.7) == moved.derivatives(0.7)
    assert (
        moved != ref
        and repr(moved) == "AxisReference(target=-2.0, start=0.0, start_rate=0.3, omega_rad_s=2.0)"
    )


poses = st.tuples(finite, finite, finite, finite)


@settings(max_examples=200, deadline=None)
@given(
    start=poses, target=poses, rate=poses, settling_s=st.floats(0.5, 20.0), t=st.floats(-1.0, 30.0)
)
def test_kinematics_are_the_samples_first_three_to_the_bit(start, target, rate, settling_s, t):
    """What the setpoint streamer reads instead of the whole sample: the same floats (repr
    tells -0.0 from 0.0)."""
    trajectory = Trajectory.between(start, target, settling_s, start_rate=rate)
    sample = trajectory.at(t)
    expected = (sample.position, sample.velocity, sample.acceleration)
    assert repr(trajectory.kinematics(t)) == repr(expected)
