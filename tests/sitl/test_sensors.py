"""Sensor readings: frames against the true state, noise statistics against the configuration,
and the accelerometer against physics (rest on the ground, hover)."""

import numpy as np
import pytest

from qball_gcs.core import frames, model
from sitl.plant.sensors import (
    NormalStream,
    SensorNoise,
    read_sensors,
    readings_of,
    specific_force_body,
    specific_force_floats,
)
from sitl.plant.simulation import Simulation


def _state():
    state = np.zeros(model.N_STATE)
    state[:12] = [1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0.05, 0.1, 0.4, 0.01, 0.02, 0.03]
    state[model.IMOTOR :] = [0.02, 0.03, 0.025, 0.027]
    return state


def test_ideal_readings_are_the_true_state_in_ned_frd(qball):
    state = _state()
    force = np.array([0.1, 0.2, 9.0])
    rng = np.random.default_rng(0)
    r = read_sensors(1.5, state, np.full(4, 0.03), force, SensorNoise.none(), rng)
    assert r.t_s == 1.5
    assert r.position_ned_m == pytest.approx((1.0, -2.0, -3.0))
    assert r.velocity_ned_m_s == pytest.approx((0.1, -0.2, -0.3))
    assert r.attitude_rpy_rad == pytest.approx((0.05, -0.1, -0.4))
    assert r.body_rates_frd_rad_s == pytest.approx((0.01, -0.02, -0.03))
    assert r.specific_force_frd_m_s2 == pytest.approx((0.1, -0.2, -9.0))
    assert r.motor_pwm == pytest.approx(tuple(state[model.IMOTOR :]))
    assert r.motor_pwm_cmd == pytest.approx((0.03,) * 4)


def test_noise_statistics_match_the_configuration(qball):
    noise = SensorNoise(
        position_m=0.01, velocity_m_s=0.02, attitude_rad=0.003, gyro_rad_s=0.05, accel_m_s2=0.1
    )
    rng = np.random.default_rng(42)
    state = _state()
    force = np.array([0.0, 0.0, 9.81])
    n = 4000
    samples = {name: [] for name in ("pos", "vel", "att", "gyro", "acc")}
    for _ in range(n):
        r = read_sensors(0.0, state, np.zeros(4), force, noise, rng)
        samples["pos"].append(r.position_ned_m)
        samples["vel"].append(r.velocity_ned_m_s)
        samples["att"].append(r.attitude_rpy_rad)
        samples["gyro"].append(r.body_rates_frd_rad_s)
        samples["acc"].append(r.specific_force_frd_m_s2)
    expected = {
        "pos": ((1.0, -2.0, -3.0), noise.position_m),
        "vel": ((0.1, -0.2, -0.3), noise.velocity_m_s),
        "att": ((0.05, -0.1, -0.4), noise.attitude_rad),
        "gyro": ((0.01, -0.02, -0.03), noise.gyro_rad_s),
        "acc": ((0.0, 0.0, -9.81), noise.accel_m_s2),
    }
    for name, (mean, std) in expected.items():
        data = np.array(samples[name])
        # 4000 samples: the sample std is within ~2.2 % (1 sigma) of the truth; the mean
        # within std / sqrt(n) ~ 1.6 % of std.
        np.testing.assert_allclose(data.std(axis=0), std, rtol=0.08)
        np.testing.assert_allclose(data.mean(axis=0), mean, atol=5 * std / np.sqrt(n))
    corr = np.corrcoef(np.array(samples["pos"]).T)
    assert np.max(np.abs(corr - np.eye(3))) < 0.1  # axes independent


def test_noise_is_seeded(qball):
    a, b, c = (Simulation(qball, seed=s) for s in (7, 7, 8))
    assert a.sensors() == b.sensors()
    assert a.sensors() != c.sensors()


def test_negative_noise_is_refused():
    with pytest.raises(ValueError, match="gyro_rad_s"):
        SensorNoise(gyro_rad_s=-1.0)


def test_accelerometer_reads_minus_g_at_rest_and_in_hover(qball):
    sim = Simulation(qball, noise=SensorNoise.none())
    sim.advance(0.5)
    assert sim.landed
    assert sim.sensors().specific_force_frd_m_s2 == pytest.approx((0.0, 0.0, -9.81), abs=1e-9)
    hover = model.hover_state(qball, z_m=1.0)
    force = specific_force_body(hover, np.zeros(4), qball, on_ground=False)
    assert force == pytest.approx((0.0, 0.0, 9.81))  # paper body frame: z up


def test_accelerometer_sees_the_lost_thrust_of_a_faulty_rotor(qball):
    hover = model.hover_state(qball, z_m=1.0)
    force = specific_force_body(hover, np.array([0.0, 0.4, 0.0, 0.0]), qball, on_ground=False)
    assert force[2] == pytest.approx(9.81 * (1.0 - 0.4 / 4.0))


def test_float_readings_are_the_array_formulas_bit_for_bit():
    """readings_of (floats, the frame flips written out) against the same readings computed on
    numpy arrays through core/frames.py, compared exactly."""
    rng = np.random.default_rng(3)
    noise = SensorNoise(0.01, 0.02, 0.03, 0.04, 0.05)
    for _ in range(200):
        state = rng.normal(size=model.N_STATE) * 4.0  # yaw well outside [-pi, pi)
        pwm, force, normals = rng.uniform(size=4), rng.normal(size=3), rng.standard_normal(15)
        r = readings_of(0.7, state.tolist(), pwm.tolist(), force.tolist(), noise, normals.tolist())
        std = np.repeat([noise.position_m, noise.velocity_m_s, noise.attitude_rad,
                         noise.gyro_rad_s], 3)  # fmt: skip
        x = state[:12] + std * normals[:12]
        f = force + noise.accel_m_s2 * normals[12:]
        roll, pitch, yaw = frames.euler_ned_from_paper(*x[6:9])
        yaw = np.mod(yaw + np.pi, 2.0 * np.pi) - np.pi

        def exact(*values):
            return tuple(float(v) + 0.0 for v in values)

        assert r.position_ned_m == exact(*frames.ned_from_paper(*x[0:3]))
        assert r.velocity_ned_m_s == exact(*frames.ned_from_paper(*x[3:6]))
        assert r.attitude_rpy_rad == exact(roll, pitch, yaw)
        assert r.body_rates_frd_rad_s == exact(*frames.rates_frd_from_paper(*x[9:12]))
        assert r.specific_force_frd_m_s2 == exact(*frames.rates_frd_from_paper(*f))
        assert r.motor_pwm_cmd == exact(*pwm) and r.motor_pwm == exact(*state[model.IMOTOR :])


def test_float_specific_force_is_the_array_formula_bit_for_bit(qball):
    rng = np.random.default_rng(4)
    for on_ground in (False, True):
        for _ in range(200):
            state = rng.uniform(-1.0, 1.0, model.N_STATE)
            loss = rng.uniform(0.0, 1.0, 4) * (rng.uniform(size=4) < 0.5)
            ground = qball.gravity_m_s2 * np.array(
                [-np.sin(state[model.ITHETA]),
                 np.sin(state[model.IPHI]) * np.cos(state[model.ITHETA]),
                 np.cos(state[model.IPHI]) * np.cos(state[model.ITHETA])]
            )  # fmt: skip
            thrust_n = qball.thrust_gain_n * np.sum((1.0 - loss) * state[model.IMOTOR :])
            flying = np.array([0.0, 0.0, thrust_n / qball.mass_kg])
            expected = tuple(float(v) for v in (ground if on_ground else flying))
            got = specific_force_floats(state.tolist(), loss.tolist(), qball, on_ground)
            assert got == expected


def test_the_normal_stream_is_one_draw_per_call_across_refills():
    stream = NormalStream(np.random.default_rng(5), block=40)
    reference = np.random.default_rng(5)
    for _ in range(20):  # 15 a call: blocks of 40 end inside a call
        assert stream.take(15) == reference.standard_normal(15).tolist()
