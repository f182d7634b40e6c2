"""Frame conversions: round trips, and agreement with the model's physics near hover."""

import math

import numpy as np
import pytest

from qball_gcs.core import frames, model


def test_round_trips():
    vec = (1.0, -2.0, 3.0)
    assert frames.paper_from_ned(*frames.ned_from_paper(*vec)) == vec
    assert frames.euler_paper_from_ned(*frames.euler_ned_from_paper(*vec)) == vec
    assert frames.rates_paper_from_frd(*frames.rates_frd_from_paper(*vec)) == vec


def test_nose_up_pitch_brakes_northward_in_ned(qball):
    """A multicopter pitched nose-up (NED pitch > 0) accelerates south."""
    state = model.hover_state(qball)
    _, theta, _ = frames.euler_paper_from_ned(0.0, math.radians(5), 0.0)
    state[model.ITHETA] = theta
    deriv = model.state_derivative(
        state, state[model.IMOTOR :], np.zeros(4), model.model_constants(qball)
    )
    north_acc, _, _ = frames.ned_from_paper(deriv[model.IVX], deriv[model.IVY], deriv[model.IVZ])
    assert north_acc < 0
    assert north_acc == pytest.approx(-qball.gravity_m_s2 * math.tan(math.radians(5)), rel=1e-2)


def test_right_roll_accelerates_east(qball):
    state = model.hover_state(qball)
    phi, _, _ = frames.euler_paper_from_ned(math.radians(5), 0.0, 0.0)
    state[model.IPHI] = phi
    deriv = model.state_derivative(
        state, state[model.IMOTOR :], np.zeros(4), model.model_constants(qball)
    )
    _, east_acc, _ = frames.ned_from_paper(deriv[model.IVX], deriv[model.IVY], deriv[model.IVZ])
    assert east_acc > 0
