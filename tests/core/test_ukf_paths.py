"""The estimator on the call kinds the degraded-telemetry pipeline makes, against filterpy.

`FaultPipeline` restarts the estimator at a resume (state0, t0_s), isolates a rotor at once,
gives extra inputs between measurements (interpolated PWM) and one at the filter time, sends
partial stacked groups (IMU with specific force alone, attitude alone, position alone, all),
held (repeated) values, duplicates, gaps longer than one predict step, and reads
`last_nis_per_dim["stacked"]`. The oracle runs the same schedule with filterpy's own
UnscentedKalmanFilter (f and h called per sigma point, its unscented transform, np.linalg.inv)
and h, R and the clip of w written out here, as the estimator had them before the compiled core.
"""

import numpy as np
import pytest
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from qball_gcs.core import model
from qball_gcs.core.ukf import ILOSS, N_FILTER, RotorLossEstimator, propagate_sigmas

_SLICES = {
    "position": slice(model.IX, model.IX + 3),
    "attitude": slice(model.IPHI, model.IPHI + 3),
    "rates": slice(model.IP, model.IP + 3),
}


class _FilterpyCore:
    """SigmaPointFilter's interface on filterpy's UnscentedKalmanFilter."""

    def __init__(self, tuning):
        self._points = MerweScaledSigmaPoints(N_FILTER, alpha=tuning.alpha, beta=tuning.beta,
                                              kappa=tuning.kappa)  # fmt: skip
        self.f = UnscentedKalmanFilter(dim_x=N_FILTER, dim_z=3, dt=0.01, hx=None, fx=None,
                                       points=self._points)  # fmt: skip

    x = property(lambda self: self.f.x, lambda self, v: setattr(self.f, "x", v))
    P = property(lambda self: self.f.P, lambda self, v: setattr(self.f, "P", v))
    sigmas_f = property(
        lambda self: self.f.sigmas_f, lambda self, v: setattr(self.f, "sigmas_f", v)
    )

    def draw(self):
        return self._points.sigma_points(self.f.x, self.f.P)

    def predict(self, propagated, q):
        # filterpy redraws the same points from x and P and calls fx per point: hand them out
        rows = iter(propagated)
        self.f.Q = q
        self.f.predict(fx=lambda _s, _dt: next(rows))


class _Oracle(RotorLossEstimator):
    """The same schedule (inputs, order, chunks, Q); filterpy does the filtering, h and R here."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        core = _FilterpyCore(self.tuning)
        core.x, core.P = self._ukf.x.copy(), self._ukf.P.copy()
        self._ukf = core

    def _h(self, keys):
        def h(s):
            parts = []
            for key in keys:
                if key == "imu":
                    thrust = self._thrust_per_kg * np.sum(
                        (1.0 - s[ILOSS:]) * s[model.IMOTOR : ILOSS]
                    )
                    parts.append(np.r_[s[_SLICES["rates"]], 0.0, 0.0, thrust])
                else:
                    parts.append(s[_SLICES[key]])
            return np.concatenate(parts)

        return h

    def _predict_points(self, seg_dt_s, seg_pwm, q):
        # the points through the shared model (propagate_sigmas), filterpy's predict, the clip
        sigmas = propagate_sigmas(self._ukf.draw(), seg_dt_s, seg_pwm, self._consts,
                                  self.tuning.max_rk4_step_s)  # fmt: skip
        self._ukf.predict(sigmas, q)
        return not self._constrain()

    def _apply(self, nis_key, t_s, z, keys):
        t = self.tuning
        var = {"position": [t.r_position_m**2] * 3, "attitude": [t.r_attitude_rad**2] * 3,
               "rates": [t.r_gyro_rad_s**2] * 3,
               "imu": [t.r_gyro_rad_s**2] * 3 + [t.r_accel_m_s2**2] * 3}  # fmt: skip
        r = np.diag(np.concatenate([var[key] for key in keys]))
        self._predict_to(t_s)
        f = self._ukf.f
        if not self._sigmas_fresh:
            f.sigmas_f = self._ukf.draw()
        f.update(z, R=r, hx=self._h(keys))
        f.P = 0.5 * (f.P + f.P.T)
        self._constrain()
        self._sigmas_fresh = False
        self.last_nis[nis_key] = float(f.y @ f.SI @ f.y)
        self.last_nis_per_dim[nis_key] = self.last_nis[nis_key] / len(z)

    def _constrain(self):
        loss = self._ukf.x[ILOSS:]
        if loss.min() >= 0.0 and loss.max() <= 1.0:
            return False
        np.clip(loss, 0.0, 1.0, out=loss)
        return True


def _calls(params, rng):
    """(method, args, kwargs) as the pipeline makes them after a resume at t0 = 5 s."""
    hover = model.hover_state(params, z_m=1.0)
    pwm = np.full(4, params.hover_pwm)
    yield "isolate", (2,), {}
    yield "input_pwm", (5.0, pwm * [1.0, 0.9, 1.0, 1.0]), {}  # at the filter time
    groups = [("imu",), ("attitude",), ("position",), ("position", "attitude", "imu"),
              ("position", "imu"), ("attitude", "imu")]  # fmt: skip
    held = None
    t = 5.0
    for k in range(18):
        t_prev, t = t, t + (0.3 if k == 9 else 0.04)  # one gap longer than a predict step
        for frac in (0.3, 0.7):  # interpolated inputs between the measurements
            yield (
                "input_pwm",
                (t_prev + frac * (t - t_prev), pwm * (1 + rng.normal(0, 0.01, 4))),
                {},
            )
        parts = {
            "xyz_m": hover[_SLICES["position"]] + rng.normal(0, 0.02, 3),
            "euler_rad": rng.normal(0, 0.01, 3),
            "rates_rad_s": rng.normal(0, 0.02, 3),
            "specific_force_m_s2": np.array([0, 0, 9.81]) + rng.normal(0, 0.05, 3),
        }
        if k % 4 == 3 and held is not None:
            parts["xyz_m"] = held  # a held measurement: the last value again, new stamp
        held = parts["xyz_m"]
        names = {"position": ("xyz_m",), "attitude": ("euler_rad",),
                 "imu": ("rates_rad_s", "specific_force_m_s2")}  # fmt: skip
        kwargs = {n: parts[n] for g in groups[k % len(groups)] for n in names[g]}
        yield "update_stacked", (t,), kwargs
        if k % 5 == 2:
            yield "update_stacked", (t,), kwargs  # a duplicate: dropped
        if k == 12:
            yield "isolate", (2,), {}  # isolated again at a detection


def test_pipeline_call_kinds_equal_filterpys_filter(qball):
    state0 = model.hover_state(qball, z_m=1.0)
    ours = RotorLossEstimator(qball, state0=state0, t0_s=5.0)
    theirs = _Oracle(qball, state0=state0, t0_s=5.0)
    n_updates = 0
    for name, args, kwargs in _calls(qball, np.random.default_rng(7)):
        got = getattr(ours, name)(*args, **kwargs)
        want = getattr(theirs, name)(*args, **kwargs)
        where = f"{name} at {args[0]}"
        assert got == want, where
        assert ours.counts == theirs.counts, where
        np.testing.assert_allclose(ours._ukf.x, theirs._ukf.x, rtol=1e-9, atol=1e-11, err_msg=where)
        # Equal to rounding, not to the bit: filterpy's products go through numpy's BLAS,
        # whose summation order depends on the CPU's kernels, and the update subtracts
        # K S K^T from P, which cancels most of it. Seen on one machine (with and without
        # numba): 1e-8 relative on the loss variances, 1e-12 absolute on entries of 1e-7.
        scale = np.abs(theirs.covariance).max()
        np.testing.assert_allclose(ours.covariance, theirs.covariance, rtol=1e-7,
                                   atol=1e-9 * scale, err_msg=where)  # fmt: skip
        if name == "update_stacked" and got:
            n_updates += 1
            assert ours.last_nis_per_dim["stacked"] == pytest.approx(
                theirs.last_nis_per_dim["stacked"], rel=1e-9), where  # fmt: skip
        e = ours.estimate()
        assert e.loss_sigma == pytest.approx(np.sqrt(np.diag(theirs.covariance)[ILOSS:]), rel=1e-9)
    assert n_updates == 18 and ours.counts.duplicate == 5 and ours.counts.long_gaps == 1
    assert ours.estimate().loss[[0, 2, 3]] == pytest.approx(0.0, abs=1e-9)  # isolated to rotor 2
