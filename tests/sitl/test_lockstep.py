"""The compiled loop integrates exactly the shared model: its in-place RK4 against
qball_gcs.core.model.rk4_step, bit for bit, along a perturbed flight with a rotor fault."""

import numpy as np

from qball_gcs.core import model
from sitl.plant.lockstep import rk4_step_inplace


def test_inplace_rk4_is_the_models_rk4_bit_for_bit(qball):
    consts = model.model_constants(qball)
    rng = np.random.default_rng(11)
    reference = model.hover_state(qball, z_m=1.0, psi_rad=0.3)
    state = reference.copy()
    scratch, slopes = np.empty(model.N_STATE), np.empty((4, model.N_STATE))
    loss = np.array([0.0, 0.4, 0.0, 0.1])
    for _ in range(500):
        cmd = qball.hover_pwm + rng.normal(0.0, 0.004, 4)
        reference = model.rk4_step(reference, cmd, loss, consts, 1e-3)
        rk4_step_inplace(state, cmd, loss, consts, 1e-3, scratch, slopes)
    assert np.array_equal(state, reference)
    assert np.abs(reference - model.hover_state(qball, z_m=1.0)).max() > 0.01  # it did move
