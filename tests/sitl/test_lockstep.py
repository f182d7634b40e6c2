"""The one compiled plant loop (sitl/plant/lockstep.py) and its derivative with switches
(sitl/plant/dynamics.py): still air integrates exactly the shared model, the Qball's drag in wind
is the linear drag an independent rotation gives, and a flight does not depend on where the
loop stopped to have its noise buffers refilled."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from qball_gcs.config.plant import PlantSpec, WindSpec
from qball_gcs.config.vehicle import load_vehicle_config
from qball_gcs.core import model
from sitl.plant import dynamics
from sitl.plant import lockstep_aero as la
from sitl.plant.simulation import Simulation

N = model.N_STATE


def _plant_step(state, cmd, loss, consts, dt_s, *, in_air=False, wind=(0.0, 0.0, 0.0),
                drag=(0.0, 0.0)):  # fmt: skip
    dynamics.plant_step(state, dt_s, np.empty(N), np.empty((4, N)), dynamics.PLANT_QBALL, in_air,
                        cmd, loss, np.array(wind), consts, np.zeros(1), np.array(drag))  # fmt: skip


def test_the_still_air_plant_steps_as_the_model_bit_for_bit(qball):
    """Along a perturbed flight with a rotor fault."""
    consts = model.model_constants(qball)
    rng = np.random.default_rng(11)
    reference = model.hover_state(qball, z_m=1.0, psi_rad=0.3)
    state = reference.copy()
    loss = np.array([0.0, 0.4, 0.0, 0.1])
    for _ in range(500):
        cmd = qball.hover_pwm + rng.normal(0.0, 0.004, 4)
        reference = model.rk4_step(reference, cmd, loss, consts, 1e-3)
        _plant_step(state, cmd, loss, consts, 1e-3)
    assert np.array_equal(state, reference)
    assert np.abs(reference - model.hover_state(qball, z_m=1.0)).max() > 0.01  # it did move


def test_the_qball_drag_in_wind_is_the_linear_drag_on_the_air_relative_velocity(qball):
    """d v / dt in moving air minus in still air = R diag(-d_xy, -d_xy, -d_z) R^T (v - wind) / m,
    R from scipy's ZYX Euler rotation."""
    consts = model.model_constants(qball)
    state = model.hover_state(qball, z_m=1.0)
    state[model.IPHI : model.IPSI + 1] = 0.2, -0.15, 1.1
    state[model.IVX : model.IVZ + 1] = 1.0, -0.5, 0.3
    wind, drag = np.array([3.0, 1.0, -0.4]), np.array([0.3, 0.15])
    cmd, loss = np.full(4, qball.hover_pwm), np.zeros(4)
    still, moving = np.empty(N), np.empty(N)
    args = (cmd, loss, wind, consts, np.zeros(1), drag)
    dynamics.plant_derivative_into(state, dynamics.PLANT_QBALL, False, *args, still)
    dynamics.plant_derivative_into(state, dynamics.PLANT_QBALL, True, *args, moving)
    phi, theta, psi = state[model.IPHI : model.IPSI + 1]
    rot = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()  # body -> world
    air_body = rot.T @ (state[model.IVX : model.IVZ + 1] - wind)
    expected = rot @ (-np.array([drag[0], drag[0], drag[1]]) * air_body) / qball.mass_kg
    extra = moving - still
    assert extra[model.IVX : model.IVZ + 1] == pytest.approx(expected, abs=1e-12)
    assert np.linalg.norm(expected) > 0.1
    rest = np.r_[0:3, 6:N]
    assert np.array_equal(moving[rest], still[rest])  # drag moves nothing but the velocity


def test_the_generic_plants_derivative_is_its_own_model():
    spec = load_vehicle_config("generic_x_sim").plant.generic_x
    from sitl.plant import generic_x

    gconsts = generic_x.pack_constants(spec)
    state = la.hover_state(spec, z_m=1.0, psi_rad=0.5)
    state[model.IVX] = 0.7
    cmd, loss, wind = np.array([0.5, 0.45, 0.48, 0.47]), np.array([0.0, 0.2, 0.0, 0.0]), np.ones(3)
    out = np.empty(N)
    dynamics.plant_derivative_into(state, dynamics.PLANT_GENERIC_X, True, cmd, loss, wind,
                                   np.zeros(model.N_CONSTS), gconsts, np.zeros(2), out)  # fmt: skip
    assert np.array_equal(out, generic_x.state_derivative(state, cmd, loss, wind, gconsts))


@pytest.mark.parametrize("config", ["qball_x4", "generic_x_sim"])
def test_a_windy_flight_does_not_depend_on_where_the_loop_was_refilled(config):
    """13 s in turbulence and a gust: past the end of the first air noise buffer (8192 physics
    steps) and of the controller's (2048 updates), flown in 1 s and in odd 0.37 s chunks."""
    preset = load_vehicle_config(config)
    air = WindSpec(speed_m_s=3.0, from_deg=60.0, turbulence_w20_m_s=15.43)
    plant = (preset.plant or PlantSpec()).model_copy(update={"wind": air})
    onboard = la.onboard_params(plant.generic_x) if config == "generic_x_sim" else preset.vehicle

    def fly(chunk_s):
        sim = Simulation(onboard, seed=4, plant=plant, control_hz=250.0)
        sim.arm()
        sim.command_position((0.5, -0.5, -1.0))
        trail = []
        while sim.t_s < 13.0 - 1e-9:
            sim.advance(min(chunk_s, 13.0 - sim.t_s))
            trail.append((sim.t_s, sim.true_state))
        return sim.true_state, trail

    whole, trail = fly(1.0)
    odd, _ = fly(0.37)
    assert np.array_equal(whole, odd)
    assert abs(whole[model.IZ] - 1.0) < 0.3  # it flew there, in the wind
    assert np.std([s[model.IVX] for t, s in trail if t > 5.0]) > 0.005  # turbulence moved it
