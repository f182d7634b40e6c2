"""The simulated vehicle end to end: ground, arming, hover, position steps, the Fig 2 rotor
fault, landing, attitude mode, determinism. Oracles are physics (where it must end up and why),
not recorded numbers."""

import math

import numpy as np
import pytest

from qball_gcs.core import model
from sitl.plant.faults import FaultSchedule, ScheduledFault
from sitl.plant.sensors import SensorNoise
from sitl.plant.simulation import Simulation

HOVER_NED = (0.0, 0.0, -0.3)


def _hovering(params, seed=0, **kwargs):
    sim = Simulation(params, seed=seed, **kwargs)
    sim.arm()
    sim.command_position(HOVER_NED)
    sim.advance(6.0)
    return sim


def _trace(sim, duration_s, every_s=0.01):
    rows = []
    for _ in range(round(duration_s / every_s)):
        sim.advance(every_s)
        rows.append(np.concatenate([[sim.t_s], sim.true_state]))
    return np.array(rows)


def test_starts_disarmed_at_rest_on_the_ground(qball):
    sim = Simulation(qball)
    assert not sim.armed and sim.landed and sim.t_s == 0.0 and sim.mode == "disarmed"
    sim.command_position((0.0, 0.0, -1.0))  # ignored until armed: motors stay off
    sim.advance(2.0)
    state = sim.true_state
    assert state[model.IZ] == 0.0 and np.all(state[model.IMOTOR :] == 0.0)
    assert sim.t_s == pytest.approx(2.0)


def test_armed_idle_stays_on_the_ground(qball):
    sim = Simulation(qball)
    sim.arm()
    sim.advance(2.0)
    assert sim.armed and sim.landed and sim.mode == "idle"
    assert 0.0 < sim.sensors().motor_pwm[0] < qball.hover_pwm


def test_hover_holds(qball):
    sim = _hovering(qball)
    trace = _trace(sim, 10.0, 0.05)
    error = np.linalg.norm(trace[:, 1:4] - [0.0, 0.0, 0.3], axis=1)
    assert error.max() < 0.01
    assert not sim.landed
    readings = sim.sensors()
    assert readings.position_ned_m == pytest.approx(HOVER_NED, abs=0.01)
    assert readings.motor_pwm == pytest.approx((qball.hover_pwm,) * 4, rel=0.05)


def test_a_1_5_m_step_arrives(qball):
    sim = _hovering(qball)
    sim.command_position((1.5, 0.0, -0.3))
    trace = _trace(sim, 8.0)
    x, z = trace[:, 1 + model.IX], trace[:, 1 + model.IZ]
    arrived = np.flatnonzero(np.abs(x - 1.5) < 0.05)
    assert arrived.size and trace[arrived[0], 0] - trace[0, 0] < 5.0
    assert abs(x[-1] - 1.5) < 0.01
    assert x.max() < 1.5 + 0.05  # no large overshoot
    assert np.abs(z - 0.3).max() < 0.05  # height held during the move
    assert np.degrees(np.abs(trace[:, 1 + model.ITHETA])).max() < 25.0


def test_east_and_down_follow_ned(qball):
    sim = _hovering(qball)
    sim.command_position((0.0, 1.0, -0.8), yaw_rad=math.radians(30))
    sim.advance(8.0)
    readings = sim.sensors()
    assert readings.position_ned_m == pytest.approx((0.0, 1.0, -0.8), abs=0.02)
    assert readings.attitude_rpy_rad[2] == pytest.approx(math.radians(30), abs=0.01)
    state = sim.true_state
    assert state[model.IY] == pytest.approx(-1.0, abs=0.02)  # paper frame: y left


def test_fig2_partial_rotor_loss_dips_then_recovers_the_position(qball):
    """Paper Fig 2: w2 = 0.4 at 31.5 s in hover; height drops, then integral action restores it."""
    sim = Simulation(qball, noise=SensorNoise())
    sim.schedule_faults(FaultSchedule.parse(["2:0.4@31.5"]))
    sim.arm()
    sim.command_position(HOVER_NED)
    sim.advance(31.0)
    assert sim.rotor_loss == (0.0, 0.0, 0.0, 0.0)
    t_fault = 31.5
    trace = _trace(sim, 16.0)
    assert sim.rotor_loss == (0.0, 0.4, 0.0, 0.0)
    before = trace[:, 0] < t_fault
    assert np.abs(trace[before, 1 + model.IZ] - 0.3).max() < 0.005  # steady hover until then
    z = trace[:, 1 + model.IZ]
    error = np.linalg.norm(trace[:, 1:4] - [0.0, 0.0, 0.3], axis=1)
    assert 0.3 - z.min() > 0.03  # it dips ...
    assert z.min() > 0.0  # ... without touching the ground
    late = trace[:, 0] > t_fault + 10.0
    assert error[late].max() < 0.03  # and holds its position again
    yaw = trace[:, 1 + model.IPSI]
    assert np.degrees(np.abs(yaw).max()) > 2.0  # the lost yaw torque turns it ...
    assert np.degrees(np.abs(yaw[late]).max()) < 1.0  # ... and the yaw integrator turns it back
    # The faulty rotor now works harder: (1 - w2) m2 = hover, so m2 = hover / 0.6.
    motors = sim.true_state[model.IMOTOR :]
    assert motors[1] == pytest.approx(qball.hover_pwm / 0.6, rel=0.03)
    assert motors[0] == pytest.approx(qball.hover_pwm, rel=0.03)


def test_without_integral_action_the_fault_leaves_an_offset(qball):
    """The oracle for the previous test: the recovery is the integrators' doing."""
    from sitl.plant.controller import ControllerLimits

    no_integral = ControllerLimits(
        max_integral_xy_m_s=0.0, max_integral_z_m_s=0.0, max_integral_yaw_rad_s=0.0
    )
    sim = _hovering(qball, limits=no_integral)
    sim.set_rotor_loss(2, 0.4)
    sim.advance(15.0)
    offset = np.linalg.norm(sim.true_state[:3] - [0.0, 0.0, 0.3])
    assert offset > 0.05


def test_scheduled_fault_takes_effect_at_its_step(qball):
    sim = Simulation(qball, physics_hz=1000.0)
    sim.schedule_faults(FaultSchedule.parse(["2:0.4@1.2345", "3:1@5"]))
    sim.advance(1.0)
    assert sim.rotor_loss == (0.0, 0.0, 0.0, 0.0) and sim.take_applied_faults() == []
    sim.advance(1.0)
    assert sim.rotor_loss == (0.0, 0.4, 0.0, 0.0)
    (applied,) = sim.take_applied_faults()
    assert (applied.rotor, applied.w) == (2, 0.4)
    assert applied.t_s == pytest.approx(1.235)  # first whole step at or after 1.2345 s
    assert sim.take_applied_faults() == []


def test_land_ends_disarmed_on_the_ground(qball):
    sim = _hovering(qball)
    sim.command_position((0.5, -0.5, -1.0))
    sim.advance(6.0)
    sim.command_land()
    assert sim.mode == "land"
    trace = _trace(sim, 6.0, 0.05)
    assert not sim.armed and sim.landed and sim.mode == "disarmed"
    state = sim.true_state
    assert state[model.IZ] == 0.0
    assert state[:2] == pytest.approx([0.5, 0.5], abs=0.05)  # landed where it was (paper y = -east)
    # It came down at about the land speed, not in a free fall.
    vz = trace[:, 1 + model.IVZ]
    assert vz.min() > -0.6


def test_ground_never_lets_it_sink_and_disarm_in_flight_falls(qball):
    sim = _hovering(qball)
    sim.disarm()
    trace = _trace(sim, 2.0)
    assert trace[:, 1 + model.IZ].min() >= 0.0
    assert sim.landed and not sim.armed


def test_attitude_setpoint_tilts_and_accelerates_north(qball):
    sim = _hovering(qball)
    start = sim.sensors()
    hover_thrust = qball.hover_pwm / qball.pwm_saturation  # normalised thrust that holds weight
    pitch = math.radians(-5.0)  # NED: nose down
    sim.command_attitude(0.0, pitch, 0.0, hover_thrust / math.cos(pitch))
    sim.advance(1.5)
    readings = sim.sensors()
    assert readings.attitude_rpy_rad[1] == pytest.approx(pitch, abs=math.radians(0.5))
    assert readings.attitude_rpy_rad[0] == pytest.approx(0.0, abs=math.radians(0.5))
    assert readings.velocity_ned_m_s[0] > 0.5  # north'' = -g pitch_ned > 0
    assert abs(readings.position_ned_m[2] - start.position_ned_m[2]) < 0.1
    assert sim.mode == "attitude"


def test_velocity_command_moves_at_that_velocity(qball):
    sim = _hovering(qball)
    sim.command_velocity((0.5, 0.0, 0.0))
    sim.advance(4.0)
    assert sim.sensors().velocity_ned_m_s[0] == pytest.approx(0.5, abs=0.03)
    hold_at = sim.true_state[:3]
    sim.command_hold()
    sim.advance(5.0)
    state = sim.true_state
    assert np.linalg.norm(state[model.IVX : model.IVZ + 1]) < 0.02
    assert np.linalg.norm(state[:3] - hold_at) < 0.25  # braked, then came back to the hold point


def test_deterministic_for_a_seed_whatever_the_advance_sizes(qball):
    def flight(seed, chunk_s):
        sim = Simulation(qball, seed=seed)
        sim.arm()
        sim.command_position((1.0, 0.5, -0.5))
        sim.schedule_faults(FaultSchedule.parse(["2:0.3@2.5"]))
        for _ in range(round(4.0 / chunk_s)):
            sim.advance(chunk_s)
        return sim.true_state

    a = flight(5, 0.001)
    b = flight(5, 0.25)
    c = flight(6, 0.25)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_controller_at_a_lower_rate_with_zero_order_hold(qball):
    sim = _hovering(qball, control_hz=250.0)
    sim.command_position((1.0, 0.0, -0.3))
    sim.advance(6.0)
    assert sim.true_state[model.IX] == pytest.approx(1.0, abs=0.02)
    with pytest.raises(ValueError, match="divide"):
        Simulation(qball, control_hz=300.0)


def test_bad_inputs_are_refused(qball):
    sim = Simulation(qball)
    with pytest.raises(ValueError):
        sim.advance(-1.0)
    with pytest.raises(ValueError):
        sim.command_position((0.0, float("nan"), 0.0))
    with pytest.raises(ValueError):
        sim.set_rotor_loss(5, 0.1)
    with pytest.raises(ValueError):
        sim.set_rotor_loss(1, 1.5)


@pytest.mark.parametrize(
    ("extra", "axis", "sign"),
    [
        ((1, -1, 0, 0), 1, -1),  # rotor 1 (aft) over rotor 2 (forward): nose down, NED pitch < 0
        ((0, 0, 1, -1), 0, +1),  # rotor 3 (left) over rotor 4 (right): right side down, roll > 0
    ],
)
def test_open_loop_motor_commands_tilt_as_the_mixer_says(qball, extra, axis, sign):
    sim = _hovering(qball, noise=SensorNoise.none())
    pwm = qball.hover_pwm + 0.0005 * np.array(extra)
    sim.command_motors(pwm)
    assert sim.mode == "motors"
    sim.advance(0.4)
    readings = sim.sensors()
    assert readings.motor_pwm_cmd == pytest.approx(tuple(pwm))
    assert sign * readings.attitude_rpy_rad[axis] > math.radians(2.0)
    # Tilting moves it the way a multicopter moves: north'' = -g pitch, east'' = g roll.
    horizontal = readings.velocity_ned_m_s[0] if axis == 1 else readings.velocity_ned_m_s[1]
    assert horizontal * (-1 if axis == 1 else 1) * readings.attitude_rpy_rad[axis] > 0


def test_from_the_ground_straight_to_a_target_lifts_off_and_arrives(qball):
    """The MAVSDK scenario: armed on the ground, offboard to 1.5 m north and 0.3 m up."""
    sim = Simulation(qball)
    sim.arm()
    sim.command_position((1.5, 0.0, -0.3))
    trace = _trace(sim, 8.0)
    psi = trace[:, 1 + model.IPSI]
    assert np.degrees(np.abs(psi).max()) < 2.0  # no turning on the ground or after
    assert trace[:, 1 + model.IZ].min() >= 0.0
    lifted = np.flatnonzero(trace[:, 1 + model.IZ] > 0.01)
    assert lifted.size and trace[lifted[0], 0] < 1.0
    assert sim.sensors().position_ned_m == pytest.approx((1.5, 0.0, -0.3), abs=0.05)


def test_one_advance_of_several_durations_is_those_advances_one_by_one(qball):
    """advance(a, b, ...) (the lockstep flight's quiet substeps) takes the same steps as one
    advance() each, through a scheduled fault and a landing's disarm, to the bit."""
    sims = [_hovering(qball, seed=3) for _ in range(2)]
    for sim in sims:
        sim.schedule_faults([ScheduledFault(t_s=6.105, rotor=2, w=0.3)])
    for k in range(300):
        if k == 100:
            for sim in sims:
                sim.command_land()
        durations = (0.01, 0.01, 0.003 * (k % 3))
        sims[0].advance(*durations)
        for duration_s in durations:
            sims[1].advance(duration_s)
        assert sims[0].t_s == sims[1].t_s and sims[0].armed == sims[1].armed
        assert sims[0].true_state.tobytes() == sims[1].true_state.tobytes()
    assert not sims[0].armed  # it landed and disarmed on the way


def test_a_paper_frame_setpoint_flies_as_its_ned_command_position(qball):
    """command_paper (the lockstep stream's) is command_position without the NED round trip:
    the same flight, bit for bit, and the same refusal of a non-finite setpoint."""
    position, velocity, accel = (
        (0.4, -0.2, 0.5, 0.3),
        (0.1, -0.05, 0.2, 0.0),
        (-0.01, 0.3, 0.0, 0.0),
    )
    (x, y, z, psi), (vx, vy, vz, _), (ax, ay, az, _) = position, velocity, accel
    ned, paper = _hovering(qball), _hovering(qball)
    ned.command_position((x, -y, -z), (vx, -vy, -vz), (ax, -ay, -az), -psi)
    paper.command_paper(position, velocity, accel)
    ned.advance(2.0)
    paper.advance(2.0)
    assert ned.true_state.tobytes() == paper.true_state.tobytes()
    with pytest.raises(ValueError, match="velocity must be three finite numbers"):
        paper.command_paper(position, (0.0, math.nan, 0.0, 0.0), accel)
