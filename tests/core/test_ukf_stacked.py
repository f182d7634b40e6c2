"""RotorLossEstimator.update_stacked: measurements at one time as one update, against the
separate updates it replaces."""

import numpy as np
import pytest

from qball_gcs.core import model
from qball_gcs.core.ukf import RotorLossEstimator


def _pair(params):
    rng = np.random.default_rng(4)
    state0 = model.hover_state(params, z_m=1.0)
    # w starts inside (0, 1): the projection of w onto [0, 1] between separate updates would
    # otherwise make them differ from one stacked update by more than rounding
    loss0 = np.full(4, 0.5)
    a = RotorLossEstimator(params, state0=state0, loss0=loss0)
    b = RotorLossEstimator(params, state0=state0, loss0=loss0)
    for est in (a, b):
        est.input_pwm(0.0, np.full(4, params.hover_pwm) * [1.02, 0.98, 1.0, 1.0])
    return a, b, rng


def test_linear_parts_stacked_equal_the_separate_updates(qball):
    """Position, attitude and rates are linear in the state: stacking them is the same
    posterior as updating one after the other (the Kalman update of independent noises)."""
    a, b, rng = _pair(qball)
    for k in range(1, 11):
        t = 0.01 * k
        pos, att, rates = rng.normal(0, 0.01, 3), rng.normal(0, 0.01, 3), rng.normal(0, 0.02, 3)
        pos[2] += 1.0
        assert a.update_stacked(t, xyz_m=pos, euler_rad=att, rates_rad_s=rates)
        a.input_pwm(t, np.full(4, qball.hover_pwm))
        assert b.update_position(t, pos) and b.update_attitude(t, att) and b.update_imu(t, rates)
        b.input_pwm(t, np.full(4, qball.hover_pwm))
    ea, eb = a.estimate(), b.estimate()
    assert np.all((ea.loss > 0) & (ea.loss < 1))  # no projection happened on the way
    assert ea.state == pytest.approx(eb.state, abs=1e-7)
    assert ea.loss == pytest.approx(eb.loss, abs=1e-7)
    assert a.covariance == pytest.approx(b.covariance, abs=1e-9)


def test_each_part_is_admitted_on_its_own(qball):
    a, _, _ = _pair(qball)
    pos, att = np.array([0, 0, 1.0]), np.zeros(3)
    assert a.update_stacked(0.01, xyz_m=pos, euler_rad=att)
    # the position again at the same time is a duplicate; the fresh IMU part is still used
    assert a.update_stacked(0.01, xyz_m=pos, rates_rad_s=np.zeros(3))
    assert a.counts.duplicate == 1 and a.counts.accepted == 4  # pwm, pos, att, imu
    # a non-finite part is dropped, the others kept
    assert a.update_stacked(0.02, xyz_m=[np.nan, 0, 1], euler_rad=att)
    assert a.counts.invalid == 1
    assert not a.update_stacked(0.005, euler_rad=att)  # older than the filter: out of order
    assert a.counts.out_of_order == 1
