"""The generic X plant against analytic oracles: hover, motor lag, drag, motor order, faults.

Each oracle is worked out here from the plant's stated physics (thrust k2 n^2 + k1 n, first-order
rotor speed, linear drag, PX4 / ArduPilot motor layout), not read back from the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from qball_gcs.config.plant import GenericXSpec, PlantSpec
from qball_gcs.core import model
from sitl.plant import generic_x as gx
from sitl.plant import lockstep_aero as la
from sitl.plant.sensors import SensorNoise
from sitl.plant.simulation import Simulation
from sitl.vehicle import telemetry

SPEC = GenericXSpec()
PLANT = PlantSpec(model="generic_x")


def _analytic_hover(spec: GenericXSpec) -> float:
    """k2 c^2 + k1 c = m g / 4, the positive root."""
    k2, k1, t = spec.thrust_quadratic_n, spec.thrust_linear_n, spec.mass_kg * spec.gravity_m_s2 / 4
    return (-k1 + math.sqrt(k1 * k1 + 4 * k2 * t)) / (2 * k2)


def _sim(plant=PLANT, **kwargs) -> Simulation:
    return Simulation(la.onboard_params(plant.generic_x), plant=plant, **kwargs)


def _in_the_air(velocity=(0.0, 0.0, 0.0), height_m=50.0, **kwargs) -> Simulation:
    """Level, high above the ground, rotors at hover, driven open loop at hover throttle."""
    sim = _sim(noise=SensorNoise.none(), **kwargs)
    state = la.hover_state(SPEC, z_m=height_m)
    state[model.IVX : model.IVZ + 1] = velocity
    sim.set_true_state(state)
    sim.arm()
    sim.command_motors([_analytic_hover(SPEC)] * 4)
    return sim


def test_hover_thrust_equals_weight_at_the_analytic_hover_command():
    consts = gx.pack_constants(SPEC)
    hover = _analytic_hover(SPEC)
    assert gx.hover_command(SPEC) == pytest.approx(hover, rel=1e-12)
    assert 4 * gx.rotor_thrust(hover, consts) == pytest.approx(SPEC.mass_kg * 9.81, rel=1e-12)
    state = la.hover_state(SPEC, z_m=1.0)
    rates = gx.state_derivative(state, np.full(4, hover), np.zeros(4), np.zeros(3), consts)
    assert np.abs(rates).max() < 1e-12  # a true equilibrium: nothing moves


def test_hovering_closed_loop_settles_on_the_analytic_hover_command():
    sim = _sim(noise=SensorNoise.none())
    sim.arm()
    sim.command_position((0.0, 0.0, -1.0))
    sim.advance(10.0)
    readings = sim.sensors()
    assert readings.position_ned_m == pytest.approx((0.0, 0.0, -1.0), abs=1e-3)
    assert readings.motor_pwm == pytest.approx([_analytic_hover(SPEC)] * 4, rel=1e-3)


def test_motor_lag_step_response_is_exp_minus_t_over_tau():
    sim = _in_the_air()
    start, target, tau = _analytic_hover(SPEC), 0.7, SPEC.motor_time_constant_s
    sim.command_motors([target] * 4)
    t0 = sim.t_s
    for _ in range(8):
        sim.advance(0.01)
        expected = target + (start - target) * math.exp(-(sim.t_s - t0) / tau)
        assert sim.true_state[model.IMOTOR :] == pytest.approx([expected] * 4, abs=1e-9)


def test_drag_decay_matches_the_analytic_exponential():
    v0 = (2.0, -1.0, 0.0)  # paper frame: north and east at once, level flight
    sim = _in_the_air(velocity=v0)
    rate = SPEC.drag_xy_n_s_m / SPEC.mass_kg
    for _ in range(3):
        sim.advance(1.0)
        decay = math.exp(-rate * sim.t_s)
        state = sim.true_state
        assert state[model.IVX : model.IVY + 1] == pytest.approx(
            [v0[0] * decay, v0[1] * decay], rel=1e-6
        )
        assert abs(state[model.IVZ]) < 1e-9 and abs(state[model.ITHETA]) < 1e-9


def test_climb_rate_decays_with_the_vertical_drag():
    sim = _in_the_air(velocity=(0.0, 0.0, 1.0))
    sim.advance(2.0)
    expected = math.exp(-SPEC.drag_z_n_s_m / SPEC.mass_kg * 2.0)
    assert sim.true_state[model.IVZ] == pytest.approx(expected, rel=1e-6)


# --- motor order ------------------------------------------------------------------------------


def _throttles(u_z, tau_x=0.0, tau_y=0.0, tau_z=0.0, frame="x") -> np.ndarray:
    consts = gx.pack_constants(GenericXSpec(frame=frame))
    out = np.empty(4)
    gx.allocate(u_z, tau_x, tau_y, tau_z, consts, out)
    return out


WEIGHT_N = SPEC.mass_kg * 9.81


@pytest.mark.parametrize("frame", ["x", "plus"])
def test_allocation_round_trips_through_the_thrust_curve(frame):
    spec = GenericXSpec(frame=frame)
    consts = gx.pack_constants(spec)
    wrench = (WEIGHT_N * 1.1, 0.2, -0.15, 0.03)
    cmd = _throttles(*wrench, frame=frame)
    thrusts = [gx.rotor_thrust(c, consts) for c in cmd]
    back = gx.wrench_matrix(gx.geometry(frame, spec.arm_length_m), spec.yaw_torque_per_thrust_m)
    assert back @ thrusts == pytest.approx(wrench, abs=1e-9)


def test_quad_x_outputs_are_in_px4_and_ardupilot_order():
    """1 front right, 2 back left, 3 front left, 4 back right; 1 and 2 turn counter-clockwise.

    In the paper frame (x forward, y left, z up) rolling right is +tau_x, nose up -tau_y and
    yawing right (clockwise from above) -tau_z.
    """
    hover = _throttles(WEIGHT_N)
    roll_right = _throttles(WEIGHT_N, tau_x=0.2) - hover
    nose_up = _throttles(WEIGHT_N, tau_y=-0.2) - hover
    yaw_right = _throttles(WEIGHT_N, tau_z=-0.05) - hover
    left, front, ccw = [1, 2], [0, 2], [0, 1]  # 0-based outputs
    assert all(roll_right[i] > 0 for i in left) and all(roll_right[i] < 0 for i in (0, 3))
    assert all(nose_up[i] > 0 for i in front) and all(nose_up[i] < 0 for i in (1, 3))
    assert all(yaw_right[i] > 0 for i in ccw) and all(yaw_right[i] < 0 for i in (2, 3))


def test_plus_frame_outputs_are_in_ardupilot_order():
    """ArduCopter +: 1 right, 2 left, 3 front, 4 back; 1 and 2 turn counter-clockwise."""
    hover = _throttles(WEIGHT_N, frame="plus")
    roll_right = _throttles(WEIGHT_N, tau_x=0.2, frame="plus") - hover
    nose_up = _throttles(WEIGHT_N, tau_y=-0.2, frame="plus") - hover
    yaw_right = _throttles(WEIGHT_N, tau_z=-0.05, frame="plus") - hover
    assert roll_right[1] > 0 > roll_right[0] and abs(roll_right[2]) < 1e-12
    assert nose_up[2] > 0 > nose_up[3] and abs(nose_up[0]) < 1e-12
    assert yaw_right[0] > 0 and yaw_right[1] > 0 and yaw_right[2] < 0 and yaw_right[3] < 0


def test_servo_output_raw_reports_the_outputs_in_microseconds_in_output_order():
    sim = _in_the_air()
    throttles = (0.41, 0.52, 0.63, 0.74)
    sim.command_motors(throttles)
    sim.advance(0.01)
    vehicle = la.onboard_params(SPEC)
    ctx = telemetry.TelemetryContext(vehicle, autopilot=None, rules=None)
    message = telemetry.servo_output_raw(ctx, sim.sensors())
    raw = (message.servo1_raw, message.servo2_raw, message.servo3_raw, message.servo4_raw)
    assert raw == (1410, 1520, 1630, 1740)
    assert [vehicle.us_to_pwm(us) for us in raw] == pytest.approx(throttles, abs=1e-9)


def test_a_nose_down_move_speeds_up_the_back_rotors():
    sim = _sim(noise=SensorNoise.none())
    sim.arm()
    sim.command_position((0.0, 0.0, -1.0))
    sim.advance(8.0)
    sim.command_position((5.0, 0.0, -1.0))  # north: pitch nose down first
    sim.advance(0.01)  # the first command: the pitch-down torque (the counter-torque follows)
    cmd = sim.sensors().motor_pwm_cmd
    assert min(cmd[1], cmd[3]) > max(cmd[0], cmd[2]) + 0.1  # back left, back right above front
    sim.advance(0.3)
    assert sim.sensors().attitude_rpy_rad[1] < math.radians(-5.0)  # NED pitch: nose down


# --- faults -----------------------------------------------------------------------------------


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
def test_a_partial_rotor_loss_is_held_and_thrust_still_carries_the_weight(rotor):
    sim = _sim(noise=SensorNoise.none())
    sim.arm()
    sim.command_position((0.0, 0.0, -1.0))
    sim.advance(6.0)
    sim.set_rotor_loss(rotor, 0.3)
    sim.advance(10.0)
    state = sim.true_state
    assert state[: model.IZ + 1] == pytest.approx([0.0, 0.0, 1.0], abs=0.01)
    consts = gx.pack_constants(SPEC)
    loss = np.zeros(4)
    loss[rotor - 1] = 0.3
    thrusts = [(1 - loss[i]) * gx.rotor_thrust(state[model.IMOTOR + i], consts) for i in range(4)]
    assert sum(thrusts) == pytest.approx(WEIGHT_N, rel=1e-3)
    # The damaged rotor is driven harder than its healthy diagonal twin.
    twin = {1: 2, 2: 1, 3: 4, 4: 3}[rotor]
    assert state[model.IMOTOR + rotor - 1] > state[model.IMOTOR + twin - 1] + 0.05


def test_a_lost_rotor_brings_the_vehicle_down():
    sim = _sim(noise=SensorNoise.none())
    sim.arm()
    sim.command_position((0.0, 0.0, -1.0))
    sim.advance(6.0)
    sim.set_rotor_loss(2, 1.0)
    sim.advance(3.0)
    assert sim.landed or sim.true_state[model.IZ] < 0.5


def test_the_same_seed_flies_the_same_flight():
    def flight(seed):
        sim = _sim(seed=seed)
        sim.arm()
        sim.command_position((0.0, 0.0, -1.0))
        sim.advance(3.0)
        return sim.true_state, sim.sensors()

    assert np.array_equal(flight(3)[0], flight(3)[0])
    assert flight(3)[1] == flight(3)[1]
    assert not np.array_equal(flight(3)[0], flight(4)[0])


def test_inject_failure_and_the_schedule_reach_the_generic_plants_rotors():
    from qball_gcs.shared.events import EventLog
    from sitl.plant.faults import FaultSchedule
    from sitl.vehicle.fault_injection import FaultInjector
    from sitl.vehicle.mavconst import ACCEPTED
    from sitl.vehicle.modes import Style
    from sitl.vehicle.params import ParamTable

    sim = _sim(noise=SensorNoise.none())
    sim.schedule_faults(FaultSchedule.parse(["4:0.2@3.0"]))
    params = ParamTable(Style.PX4)
    params.set("SYS_FAILURE_EN", 1)
    injector = FaultInjector(sim, params, EventLog(quiet=True), lambda severity, text: None)
    sim.arm()
    sim.command_position((0.0, 0.0, -1.0))
    sim.advance(2.0)
    assert injector.inject_failure(101, 5, 2, 0.3) == ACCEPTED  # output 2: partial, w = 0.3
    sim.advance(2.0)
    assert sim.rotor_loss == (0.0, 0.3, 0.0, 0.2)
    sim.advance(8.0)
    assert sim.true_state[: model.IZ + 1] == pytest.approx([0.0, 0.0, 1.0], abs=0.01)


def test_a_heading_step_is_flown_at_the_rate_limit_without_saturating_the_motors():
    sim = _sim(noise=SensorNoise.none())
    sim.arm()
    sim.command_position((0.0, 0.0, -1.0))
    sim.advance(6.0)
    sim.command_position((0.0, 0.0, -1.0), yaw_rad=math.radians(90.0))
    rates, throttles = [], []
    for _ in range(300):
        sim.advance(0.01)
        readings = sim.sensors()
        rates.append(readings.body_rates_frd_rad_s[2])
        throttles.append(readings.motor_pwm_cmd)
    assert math.degrees(max(rates)) < SPEC.yaw_rate_max_deg_s * 1.4  # the LQR catches up
    assert np.min(throttles) > 0.0 and np.max(throttles) < 1.0
    assert math.degrees(sim.sensors().attitude_rpy_rad[2]) == pytest.approx(90.0, abs=1.0)
