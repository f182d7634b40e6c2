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
    inputs = (dynamics.PLANT_QBALL, in_air, cmd, loss, np.array(wind), consts, np.zeros(1),
              np.array(drag))  # fmt: skip
    dynamics.plant_step(state, dt_s, np.empty(N), np.empty((4, N)), *inputs)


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
    still = model.state_derivative(state, cmd, loss, consts)
    moving = np.empty(N)
    dynamics.qball_in_air_into(state, (cmd, loss, wind, consts, drag), moving)
    phi, theta, psi = state[model.IPHI : model.IPSI + 1]
    rot = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()  # body -> world
    air_body = rot.T @ (state[model.IVX : model.IVZ + 1] - wind)
    expected = rot @ (-np.array([drag[0], drag[0], drag[1]]) * air_body) / qball.mass_kg
    extra = moving - still
    assert extra[model.IVX : model.IVZ + 1] == pytest.approx(expected, abs=1e-12)
    assert np.linalg.norm(expected) > 0.1
    rest = np.r_[0:3, 6:N]
    assert np.array_equal(moving[rest], still[rest])  # drag moves nothing but the velocity


def _rk4_by_hand(derivative, state, dt_s):
    """The classical RK4 as numpy expressions, the order of operations of the shared step."""
    k1 = derivative(state)
    k2 = derivative(state + 0.5 * dt_s * k1)
    k3 = derivative(state + 0.5 * dt_s * k2)
    k4 = derivative(state + dt_s * k3)
    return state + dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@pytest.mark.parametrize("plant", ["qball in wind", "generic_x"])
def test_the_plants_in_moving_air_step_their_own_derivative(qball, plant):
    from sitl.plant import generic_x

    spec = load_vehicle_config("generic_x_sim").plant.generic_x
    gconsts, consts = generic_x.pack_constants(spec), model.model_constants(qball)
    wind, drag = np.array([2.0, -1.0, 0.3]), np.array([0.3, 0.15])
    if plant == "generic_x":
        state, kind = la.hover_state(spec, z_m=1.0, psi_rad=0.5), dynamics.PLANT_GENERIC_X
        cmd = np.array([0.5, 0.45, 0.48, 0.47])
    else:
        state, kind = model.hover_state(qball, z_m=1.0, psi_rad=0.5), dynamics.PLANT_QBALL
        cmd = qball.hover_pwm * np.array([1.02, 1.0, 0.98, 1.0])
    state[model.IVX], state[model.IP] = 0.7, 0.2
    loss = np.array([0.0, 0.2, 0.0, 0.0])

    def derivative(x):
        if plant == "generic_x":
            return generic_x.state_derivative(x, cmd, loss, wind, gconsts)
        out = np.empty(N)
        dynamics.qball_in_air_into(x, (cmd, loss, wind, consts, drag), out)
        return out

    stepped = state.copy()
    dynamics.plant_step(stepped, 0.01, np.empty(N), np.empty((4, N)), kind, True, cmd, loss, wind,
                        consts, gconsts, drag)  # fmt: skip
    assert np.array_equal(stepped, _rk4_by_hand(derivative, state, 0.01))
    assert np.max(np.abs(stepped - state)) > 1e-3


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
