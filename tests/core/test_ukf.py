"""The rotor-loss UKF: its fast parts against filterpy and the model, convergence and statistical
consistency on a closed-loop simulation with known parameters, and its handling of timing."""

import numpy as np
import pytest
from closed_loop import Scenario, feed, flyable_vehicle, simulate
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from pydantic import ValidationError
from scipy.stats import chi2

from qball_gcs.core import model, unscented
from qball_gcs.core import ukf as ukf_mod
from qball_gcs.core.ukf import RotorLossEstimator, UkfTuning


@pytest.fixture(scope="module")
def vehicle(qball):
    return flyable_vehicle(qball)


@pytest.fixture(scope="module")
def hover_run(vehicle):
    return simulate(vehicle, Scenario(duration_s=8.0, seed=11))


def _random_cov(rng, n):
    a = rng.normal(size=(n, n)) * 0.1
    return a @ a.T + np.eye(n) * 1e-3


def run_filter(vehicle, samples, tuning=None, state0=None, loss0=None):
    est = RotorLossEstimator(vehicle, tuning, state0=state0, loss0=loss0)
    for s in samples:
        feed(est, s)
    return est


# ---- the fast parts are the same maths as filterpy's and the model's -------------------------


def test_sigma_points_and_weights_equal_filterpy():
    rng = np.random.default_rng(0)
    x, cov = rng.normal(size=20), _random_cov(rng, 20)
    theirs = MerweScaledSigmaPoints(20, alpha=0.5, beta=2.0, kappa=0.0)
    wm, wc, scale = unscented.merwe_weights(20, 0.5, 2.0, 0.0)
    np.testing.assert_array_equal(wm, theirs.Wm)
    np.testing.assert_array_equal(wc, theirs.Wc)
    ours = unscented.merwe_sigma_points(x, cov, scale)
    np.testing.assert_allclose(ours, theirs.sigma_points(x, cov), atol=1e-12)


def test_a_predict_and_update_equal_filterpys_filter():
    """One predict and one update through a nonlinear f and h: the same x, P, innovation and
    inverse innovation covariance as filterpy's UnscentedKalmanFilter, which calls f and h per
    sigma point."""
    rng = np.random.default_rng(1)
    n, m = 20, 6

    def fx(x, dt):
        return x + dt * np.sin(x) * np.roll(x, 1)

    def hx(x):
        return np.array([x[0], x[3] ** 2, np.cos(x[7]), x[1] * x[2], x[12], x[16] + x[19]])

    x0, p0, q, r = rng.normal(size=n), _random_cov(rng, n), _random_cov(rng, n), _random_cov(rng, m)
    z = rng.normal(size=m)
    points = MerweScaledSigmaPoints(n, alpha=0.5, beta=2.0, kappa=0.0)
    theirs = UnscentedKalmanFilter(dim_x=n, dim_z=m, dt=0.1, hx=hx, fx=fx, points=points)
    theirs.x, theirs.P, theirs.Q = x0.copy(), p0.copy(), q
    theirs.predict()
    theirs.update(z, R=r)
    ours = unscented.SigmaPointFilter(n, alpha=0.5, beta=2.0, kappa=0.0)
    ours.x, ours.P = x0.copy(), p0.copy()
    ours.predict(np.array([fx(s, 0.1) for s in ours.draw()]), q)
    ours.update(z, r, np.array([hx(s) for s in ours.sigmas_f]))
    for name in ("x", "P", "y", "SI"):
        np.testing.assert_allclose(getattr(ours, name), getattr(theirs, name), rtol=1e-10,
                                   atol=1e-12, err_msg=name)  # fmt: skip


def _plain_transform(sigmas, wm, wc, noise):
    """The unscented transform as plain sums in Python floats, each over the points in order."""
    sigmas, noise = sigmas.tolist(), noise.tolist()
    n_points, n = len(sigmas), len(sigmas[0])
    mean = [0.0] * n
    for k in range(n_points):
        for i in range(n):
            mean[i] += wm[k] * sigmas[k][i]
    res = [[sigmas[k][i] - mean[i] for i in range(n)] for k in range(n_points)]
    cov = [row[:] for row in noise]
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(n_points):
                acc += res[k][i] * (wc[k] * res[k][j])
            cov[i][j] += acc
            if j != i:
                cov[j][i] += acc
    return np.array(mean), np.array(cov), np.array(res)


def test_the_unscented_transform_is_the_plain_sums_bit_for_bit():
    """The compiled loops are arranged for speed, but each sum adds the same terms in the same
    order: rearranging them must not change a flight by one bit."""
    rng = np.random.default_rng(3)
    for n_points, n in ((41, 20), (41, 12), (7, 3), (9, 4)):
        sigmas, noise = rng.normal(size=(n_points, n)), _random_cov(rng, n)
        wm, wc = rng.normal(size=n_points).tolist(), rng.normal(size=n_points).tolist()
        ours = unscented._transform(sigmas, np.array(wm), np.array(wc), noise)
        plain = _plain_transform(sigmas, wm, wc, noise)
        for name, got, want in zip(("mean", "cov", "residuals"), ours, plain, strict=True):
            np.testing.assert_array_equal(got, want, err_msg=f"{name} of {n_points} x {n}")


def test_a_covariance_that_is_not_positive_definite_raises():
    with pytest.raises(np.linalg.LinAlgError):
        unscented.merwe_sigma_points(np.zeros(3), -np.eye(3), 1.0)


def test_sigma_propagation_is_the_model_step_by_step(vehicle):
    rng = np.random.default_rng(2)
    consts = model.model_constants(vehicle)
    sigmas = np.tile(np.concatenate([model.hover_state(vehicle, z_m=1.0), np.zeros(4)]), (5, 1))
    sigmas += rng.normal(size=sigmas.shape) * 0.01
    seg_dt = np.array([0.004, 0.023])  # the second segment needs 3 steps of at most 0.01 s
    seg_pwm = np.array([[0.03, 0.028, 0.029, 0.027], [0.026, 0.031, 0.03, 0.028]])
    out = ukf_mod.propagate_sigmas(sigmas, seg_dt, seg_pwm, consts, 0.01)
    for row_in, row_out in zip(sigmas, out, strict=True):
        state, loss = row_in[:16], row_in[16:]
        state = model.rk4_step(state, seg_pwm[0], loss, consts, 0.004)
        for _ in range(3):
            state = model.rk4_step(state, seg_pwm[1], loss, consts, 0.023 / 3)
        np.testing.assert_array_equal(row_out[:16], state)  # the same operations, bit for bit
        np.testing.assert_array_equal(row_out[16:], loss)


def test_imu_prediction_of_all_points_equals_the_per_point_formula(vehicle):
    rng = np.random.default_rng(3)
    sigmas = rng.uniform(0, 0.05, size=(41, 20))
    rows = ukf_mod._imu_of_sigmas(sigmas, 85.0)
    for s, row in zip(sigmas, rows, strict=True):
        f_z = 85.0 * sum((1 - s[16 + i]) * s[12 + i] for i in range(4))
        np.testing.assert_allclose(row, [s[9], s[10], s[11], 0.0, 0.0, f_z], rtol=1e-12)


def test_prediction_follows_the_input_schedule(vehicle):
    """With a tiny covariance the mean is the model driven by the piecewise-constant PWM."""
    tiny = UkfTuning(
        **{f"p0_{g}": 1e-9 for g in ("position_m", "velocity_m_s", "angle_rad", "rate_rad_s")},
        p0_motor=1e-9,
        p0_loss=1e-9,
        q_position_m2_s=1e-15,
        q_velocity_m2_s3=1e-15,
        q_angle_rad2_s=1e-15,
        q_rate_rad2_s3=1e-15,
        q_motor_1_s=1e-15,
        q_loss_1_s=1e-15,
        r_position_m=1e3,
    )
    x0 = model.hover_state(vehicle, z_m=1.0)
    est = RotorLossEstimator(vehicle, tiny, state0=x0, loss0=[0.0, 0.3, 0.0, 0.0])
    inputs = [(0.0, [0.03, 0.03, 0.03, 0.03]), (0.003, [0.035, 0.02, 0.03, 0.03])]
    inputs.append((0.007, [0.03, 0.04, 0.025, 0.03]))
    for t, pwm in inputs:
        assert est.input_pwm(t, pwm)
    assert est.update_position(0.01, [0.0, 0.0, 1.0])
    consts, loss = model.model_constants(vehicle), np.array([0.0, 0.3, 0.0, 0.0])
    expected = x0
    for (t0, pwm), t1 in zip(inputs, [0.003, 0.007, 0.01], strict=True):
        expected = model.rk4_step(expected, np.array(pwm), loss, consts, t1 - t0)
    np.testing.assert_allclose(est.estimate().state, expected, rtol=1e-6, atol=1e-9)
    assert est.t_s == 0.01


# ---- estimation on a closed-loop simulation ---------------------------------------------------


def test_converges_to_healthy_from_a_wrong_start(vehicle, hover_run):
    start = hover_run.truth[0].copy()
    start[0:3] += [0.03, -0.03, 0.02]
    est = run_filter(vehicle, hover_run.samples, state0=start, loss0=[0.1, 0.1, 0.1, 0.1])
    e = est.estimate()
    assert np.all(np.abs(e.loss) < 0.03)
    np.testing.assert_allclose(e.state[0:3], hover_run.truth[-1][0:3], atol=3e-3)
    np.testing.assert_allclose(e.state[6:9], hover_run.truth[-1][6:9], atol=5e-3)
    assert np.all(e.loss_sigma < 0.05)


def test_losses_stay_within_bounds(vehicle, hover_run):
    est = RotorLossEstimator(vehicle, state0=hover_run.truth[0])
    for s in hover_run.samples:
        feed(est, s)
        loss = est.estimate().loss
        assert np.all(loss >= 0.0) and np.all(loss <= 1.0)


def test_estimation_error_is_consistent(vehicle):
    """NEES of the rigid-body state and NIS of every stream, Monte Carlo over seeded runs.

    The filter is tuned to the simulation's own noise (a filter is consistent with a truth model,
    not in general); for M runs the run-averaged NEES at each time is chi2(M n) / M.
    """
    sc = Scenario(duration_s=4.0)
    n_runs, n_dim = 6, 12
    tuning = UkfTuning(
        q_velocity_m2_s3=sc.disturbance.accel_m2_s3,
        q_rate_rad2_s3=sc.disturbance.ang_accel_rad2_s3,
        q_position_m2_s=1e-9,
        q_angle_rad2_s=1e-9,
        r_position_m=sc.noise.position_m,
        r_attitude_rad=sc.noise.attitude_rad,
        r_gyro_rad_s=sc.noise.gyro_rad_s,
        r_accel_m_s2=sc.noise.accel_m_s2,
    )
    nees, nis = [], {"position": [], "attitude": [], "imu": []}
    for seed in range(n_runs):
        run = simulate(vehicle, Scenario(duration_s=sc.duration_s, seed=100 + seed))
        est = RotorLossEstimator(vehicle, tuning, state0=run.truth[0])
        per_run = []
        for s in run.samples:
            feed(est, s)
            if s.kind == "pwm":
                i = int(round(est.t_s * sc.control_hz))
                err = est.estimate().state[:n_dim] - run.truth[i][:n_dim]
                cov = est.covariance[:n_dim, :n_dim]
                per_run.append(err @ np.linalg.solve(cov, err))
            elif s.t_s >= 0.5:
                nis[s.kind].append(est.last_nis[s.kind])
        nees.append(per_run[50:])  # after the first 0.5 s
    avg = np.mean(nees, axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], n_runs * n_dim) / n_runs
    assert lo < avg.mean() < hi
    assert np.mean((avg > lo) & (avg < hi)) > 0.8
    for kind, dim in (("position", 3), ("attitude", 3), ("imu", 6)):
        values = np.array(nis[kind])
        assert 0.6 * dim < values.mean() < 1.4 * dim, kind


# ---- timing: duplicates, out-of-order samples, gaps, missing streams -------------------------


def _first(run, seconds):
    return [s for s in run.samples if s.t_s < seconds]


def test_duplicates_are_dropped_and_change_nothing(vehicle, hover_run):
    samples = _first(hover_run, 2.0)
    clean = run_filter(vehicle, samples, state0=hover_run.truth[0])
    doubled = [s for s in samples for _ in range(2)]
    dup = run_filter(vehicle, doubled, state0=hover_run.truth[0])
    assert dup.counts.duplicate == len(samples)
    assert dup.counts.accepted == clean.counts.accepted == len(samples)
    np.testing.assert_array_equal(dup.estimate().state, clean.estimate().state)
    np.testing.assert_array_equal(dup.covariance, clean.covariance)


def test_late_samples_are_dropped_and_counted(vehicle, hover_run):
    samples = _first(hover_run, 2.0)
    # every 20th attitude sample arrives after the next tick's attitude: too late, dropped
    late = {i for i, s in enumerate(samples) if s.kind == "attitude" and i % 80 == 1}
    reordered, held = [], []
    for i, s in enumerate(samples):
        if i in late:
            held.append(s)
            continue
        reordered.append(s)
        if held and s.kind == "attitude":
            reordered.extend(held)
            held.clear()
    est = run_filter(vehicle, reordered, state0=hover_run.truth[0])
    without = run_filter(
        vehicle, [s for i, s in enumerate(samples) if i not in late], state0=hover_run.truth[0]
    )
    assert est.counts.out_of_order == len(late) > 0
    np.testing.assert_array_equal(est.estimate().state, without.estimate().state)


def test_late_input_is_dropped(vehicle):
    est = RotorLossEstimator(vehicle)
    assert est.input_pwm(0.0, [0.03] * 4)
    assert est.update_attitude(0.02, [0.0, 0.0, 0.0])
    assert not est.input_pwm(0.01, [0.04] * 4)
    assert est.input_pwm(0.03, [0.04] * 4)
    assert not est.input_pwm(0.025, [0.04] * 4)  # older than an input already queued
    assert est.counts.out_of_order == 2


def test_a_telemetry_gap_is_bridged_and_reported(vehicle, hover_run):
    gap = (3.0, 4.2)
    samples = [s for s in hover_run.samples if not gap[0] <= s.t_s < gap[1]]
    est = RotorLossEstimator(vehicle, state0=hover_run.truth[0])
    stale_in_gap = None
    for s in samples:
        if s.t_s >= gap[1] and stale_in_gap is None:
            stale_in_gap = est.stream_status(gap[1] - 0.01)
        feed(est, s)
    assert est.counts.long_gaps >= 1
    assert set(stale_in_gap.stale) == {"pwm", "position", "attitude", "imu"}
    assert est.stream_status().ok
    e = est.estimate()
    np.testing.assert_allclose(e.state[0:3], hover_run.truth[-1][0:3], atol=3e-3)
    assert np.all(e.loss < 0.03)


def test_reports_a_stream_it_never_got(vehicle, hover_run):
    no_pwm = [s for s in _first(hover_run, 1.0) if s.kind != "pwm"]
    est = run_filter(vehicle, no_pwm, state0=hover_run.truth[0])
    status = est.stream_status()
    assert status.missing == ("pwm",) and not status.ok
    assert est.t_s == pytest.approx(0.99)  # measurements still advance the filter time


def test_pwm_goes_stale_after_its_timeout(vehicle):
    est = RotorLossEstimator(vehicle, UkfTuning(required_streams=("pwm", "attitude")))
    est.input_pwm(0.0, [vehicle.hover_pwm] * 4)
    for k in range(1, 80):
        est.update_attitude(0.01 * k, [0.0, 0.0, 0.0])
    assert est.stream_status(0.4).ok
    assert est.stream_status(0.79).stale == ("pwm",)


def test_unknown_required_stream_is_rejected():
    with pytest.raises(ValidationError, match="unknown required streams"):
        UkfTuning(required_streams=("pwm", "gps"))


def test_non_finite_samples_are_dropped(vehicle):
    est = RotorLossEstimator(vehicle)
    assert est.input_pwm(0.0, [vehicle.hover_pwm] * 4)
    assert not est.update_attitude(0.01, [np.nan, 0.0, 0.0])
    assert not est.input_pwm(0.01, [np.inf, 0.0, 0.0, 0.0])
    assert not est.update_position(float("nan"), [0.0, 0.0, 0.0])
    assert est.counts.invalid == 3 and est.counts.accepted == 1
    assert est.update_attitude(0.01, [0.0, 0.0, 0.0])
    assert np.all(np.isfinite(est.estimate().state))


def test_a_broken_covariance_is_reset_not_fatal(vehicle, hover_run):
    samples = _first(hover_run, 2.0)
    est = RotorLossEstimator(vehicle, state0=hover_run.truth[0])
    for s in samples[:200]:
        feed(est, s)
    est._ukf.P = -np.eye(20)  # what a numerical failure would leave behind
    for s in samples[200:]:
        feed(est, s)
    assert est.counts.resets == 1
    e = est.estimate()
    np.testing.assert_allclose(e.state[0:3], hover_run.truth[199][0:3], atol=5e-3)
    assert np.all(np.isfinite(est.covariance))
