"""Unscented Kalman filter estimating the Qball-X4 state and each rotor's loss of effectiveness.

Paper section III.C: the losses w1..w4 are estimated as random-walk parameters by a UKF over the
nonlinear model. The filter state, shape (20,), is the 16-state model state of
`qball_gcs.core.model` (x, y, z, vx, vy, vz, phi, theta, psi, p, q, r, motor PWM m1..m4) followed
by w1..w4. Everything is in the paper's frame (world x fwd / y left / z up, body x fwd / y left /
z up); callers convert MAVLink NED/FRD values with `qball_gcs.core.frames` first.

The input is the commanded rotor PWM (dimensionless, zero-order hold between samples); the motor
lag and the PWM saturation are inside the model, so the filter predicts with the code the SITL
plant integrates (`model.rk4_step_into`, the shared RK4 over `model.state_derivative_into`).

The filter is filterpy's: Merwe scaled sigma points and weights, its unscented transform,
predict and update, computed on whole arrays by `core/unscented.py` (tests hold a cycle equal to
filterpy's own UnscentedKalmanFilter). `propagate_sigmas` pushes all 41 sigma points through the
model in one compiled call (filterpy would call a Python f(x) 41 times), and h(x) of every
measurement is evaluated for all points at once. A predict (draw, propagate, transform, redraw,
clip) and an update (h, update, clip) are one compiled call each: the Python around the filter
costs as much as its arithmetic otherwise.

Bounds on w: the mean of w is projected onto [0, 1] after every predict and update (state
clipping). Sigma points are left as drawn: the model is linear in w, so a sigma point slightly
below 0 is a harmless "gain above nominal", and clipping the points would shrink the covariance
and bias the mean of a healthy rotor upwards.

Time is vehicle time in seconds. Each sample predicts the filter to its own time stamp:
a sample older than the filter time is dropped and counted, a sample at the filter time skips the
predict, a repeated (stream, time stamp) pair is dropped as a duplicate, and a long gap is
predicted in several steps of at most `max_predict_step_s`.
"""

from __future__ import annotations

import math

import numpy as np

from qball_gcs.core import model
from qball_gcs.core.params import VehicleParams
from qball_gcs.core.ukf_values import (
    ILOSS,
    N_FILTER,
    N_LOSS,
    STREAMS,
    Estimate,
    SampleCounts,
    StreamStatus,
    UkfTuning,
)
from qball_gcs.core.unscented import (
    _OK,
    _S_NOT_DEFINITE,
    SigmaPointFilter,
    _sigma_points,
    _transform,
    _update,
)
from qball_gcs.shared.compiled import compiled

__all__ = [
    "ILOSS",
    "N_FILTER",
    "N_LOSS",
    "STREAMS",
    "Estimate",
    "RotorLossEstimator",
    "SampleCounts",
    "StreamStatus",
    "UkfTuning",
    "propagate_sigmas",
]


@compiled
def propagate_sigmas(sigmas, seg_dt_s, seg_pwm, consts, max_step_s):
    """Push every sigma point (rows of `sigmas`, shape (n, 20)) through the model.

    The input is piecewise constant: `seg_pwm[k]` (4,) held for `seg_dt_s[k]` seconds, in order,
    integrated in steps of at most `max_step_s`, each `model.rk4_step_into` (the model's RK4,
    the plant's) on the point's row of the output, with stage buffers made once per call.
    w is a random walk, so its part of each sigma point is carried unchanged.
    """
    n_sigma, n = sigmas.shape[0], ILOSS
    out = np.empty_like(sigmas)
    stage, slopes = np.empty(n), np.empty((4, n))
    for i in range(n_sigma):
        state = out[i, :n]
        state[:] = sigmas[i, :n]
        loss = sigmas[i, n:]
        for k in range(seg_dt_s.shape[0]):
            inputs = (seg_pwm[k], loss, consts)
            n_steps = max(1, int(math.ceil(seg_dt_s[k] / max_step_s - 1e-9)))
            h = seg_dt_s[k] / n_steps
            for _ in range(n_steps):
                model.rk4_step_into(state, h, stage, slopes, inputs)
        out[i, n:] = sigmas[i, n:]
    return out


_PINNED_VAR = 1e-12  # variance of a loss pinned to 0 (kept positive for the Cholesky factor)


# What each measurement reads of a filter state, column by column: a state index, or one of
# _ZERO, _THRUST (the specific force along body z). Without drag the specific force is thrust /
# mass along body z: K sum((1 - w_i) m_i) / m.
_ZERO, _THRUST = -1, -2
_COLUMNS = {
    "position": (model.IX, model.IX + 1, model.IX + 2),
    "attitude": (model.IPHI, model.IPHI + 1, model.IPHI + 2),
    "rates": (model.IP, model.IP + 1, model.IP + 2),
    "imu": (model.IP, model.IP + 1, model.IP + 2, _ZERO, _ZERO, _THRUST),
}
_WHOLE_PARTS = (("position", "position"), ("attitude", "attitude"), ("imu", "imu"))
_NO_POINTS = np.empty((0, N_FILTER))  # sigmas_f before the first draw


@compiled
def measurement_rows(sigmas, columns, thrust_per_kg):
    """h(x) of every sigma point (rows of `sigmas`), shape (n, len(columns)); see _COLUMNS."""
    out = np.zeros((sigmas.shape[0], columns.shape[0]))
    for k in range(sigmas.shape[0]):
        for j in range(columns.shape[0]):
            c = columns[j]
            if c >= 0:
                out[k, j] = sigmas[k, c]
            elif c == _THRUST:
                total = 0.0
                for i in range(N_LOSS):
                    total += (1.0 - sigmas[k, ILOSS + i]) * sigmas[k, model.IMOTOR + i]
                out[k, j] = thrust_per_kg * total
    return out


def _imu_of_sigmas(sigmas, thrust_per_kg):
    """Body rates and specific force of every sigma point, shape (n, 6)."""
    return measurement_rows(sigmas, np.array(_COLUMNS["imu"]), thrust_per_kg)


@compiled
def _all_finite(values):
    return np.all(np.isfinite(values))


@compiled
def _loss_sigma(P):
    """Standard deviation of each loss estimate, from the diagonal of P (negatives as 0)."""
    out = np.empty(N_LOSS)
    for i in range(N_LOSS):
        out[i] = math.sqrt(max(P[ILOSS + i, ILOSS + i], 0.0))
    return out


@compiled
def _clip_unit(x, start):
    """Project x[start:] onto [0, 1] in place; True if that moved anything."""
    moved = False
    for i in range(start, x.shape[0]):
        if x[i] < 0.0:
            x[i], moved = 0.0, True
        elif x[i] > 1.0:
            x[i], moved = 1.0, True
    return moved


@compiled
def _predict_kernel(x, P, scale, wm, wc, q, seg_dt_s, seg_pwm, consts, max_step_s):
    """One predict in one compiled call, in SigmaPointFilter's order: draw the points of x and
    P, propagate_sigmas, unscented transform plus q, redraw sigmas_f from the prior, clip w.
    (x, P, sigmas_f, ok, moved): ok False if a covariance was not positive definite, moved
    True if the clip moved x (sigmas_f were drawn before it)."""
    sigmas, ok = _sigma_points(x, P, scale)
    if not ok:
        return x, P, sigmas, False, False
    propagated = propagate_sigmas(sigmas, seg_dt_s, seg_pwm, consts, max_step_s)
    x_prior, p_prior, _ = _transform(propagated, wm, wc, q)
    sigmas_f, ok = _sigma_points(x_prior, p_prior, scale)
    moved = ok and _clip_unit(x_prior, ILOSS)
    return x_prior, p_prior, sigmas_f, ok, moved


@compiled
def _update_kernel(x, P, sigmas_f, redraw, scale, wm, wc, z, R, columns, thrust_per_kg):
    """One update in one compiled call: sigmas_f (drawn again from x and P if `redraw`), h of
    every point (measurement_rows), SigmaPointFilter's update, clip w. (x, P, sigmas_f, y, SI,
    nis, status) with unscented's status codes; on failure x and P are the ones given."""
    if redraw:
        sigmas_f, ok = _sigma_points(x, P, scale)
        if not ok:
            return x, P, sigmas_f, z, R, 0.0, _S_NOT_DEFINITE
    rows = measurement_rows(sigmas_f, columns, thrust_per_kg)
    x_post, p_post, y, si, nis, status = _update(x, P, sigmas_f, wm, wc, z, R, rows)
    if status != _OK:
        return x, P, sigmas_f, y, si, nis, status
    _clip_unit(x_post, ILOSS)
    return x_post, p_post, sigmas_f, y, si, nis, status


@compiled
def _cycle_kernel(
    x, P, scale, wm, wc, q, seg_dt_s, seg_pwm, consts, max_step_s, z, R, columns, thrust_per_kg
):
    """_predict_kernel then _update_kernel (the points drawn again if the clip moved x), in one
    compiled call: (x, P, y, SI, nis, status)."""
    x, P, sigmas_f, ok, moved = _predict_kernel(
        x, P, scale, wm, wc, q, seg_dt_s, seg_pwm, consts, max_step_s
    )
    if not ok:
        return x, P, z, R, 0.0, _S_NOT_DEFINITE
    x, P, _, y, si, nis, status = _update_kernel(
        x, P, sigmas_f, moved, scale, wm, wc, z, R, columns, thrust_per_kg
    )
    return x, P, y, si, nis, status


class RotorLossEstimator:
    """UKF over the model state and w1..w4, fed by PWM, position, attitude and IMU samples.

    Every `update_*` / `input_pwm` call returns True if the sample was used and False if it was
    dropped (out of order, duplicate or non-finite; see `counts`). Until the first PWM sample the
    filter has no input to predict with: measurements then update it and advance its time only.
    """

    def __init__(
        self,
        params: VehicleParams,
        tuning: UkfTuning | None = None,
        *,
        state0: np.ndarray | None = None,
        t0_s: float = 0.0,
        loss0: np.ndarray | None = None,
    ):
        self.tuning = tuning or UkfTuning()
        self._params = params
        self._consts = model.model_constants(params)
        self._thrust_per_kg = params.thrust_gain_n / params.mass_kg
        self._ukf = SigmaPointFilter(
            N_FILTER, alpha=self.tuning.alpha, beta=self.tuning.beta, kappa=self.tuning.kappa
        )
        x0 = np.zeros(N_FILTER)
        x0[:ILOSS] = model.hover_state(params) if state0 is None else np.asarray(state0, float)
        x0[ILOSS:] = 0.0 if loss0 is None else np.asarray(loss0, float)
        self._ukf.x = x0
        self._ukf.P = np.diag(self.tuning.initial_std() ** 2)
        self._q_density = self.tuning.process_density().copy()
        self._r = {
            "position": np.eye(3) * self.tuning.r_position_m**2,
            "attitude": np.eye(3) * self.tuning.r_attitude_rad**2,
            "rates": np.eye(3) * self.tuning.r_gyro_rad_s**2,
            "imu": np.diag([self.tuning.r_gyro_rad_s**2] * 3 + [self.tuning.r_accel_m_s2**2] * 3),
        }
        self._max_rk4_step_s = self.tuning.max_rk4_step_s
        self._stacked_parts: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._t_s = float(t0_s)
        self._pwm: np.ndarray | None = None  # input in force from the filter time on
        self._pending: list[tuple[float, np.ndarray]] = []  # later inputs, by time
        self._last_seen: dict[str, float] = {}
        self._accepted = self._out_of_order = self._duplicate = self._long_gaps = 0
        self._resets = self._invalid = 0
        self._p0 = np.diag(self.tuning.initial_std() ** 2)
        self._sigmas_fresh = False
        self._q, self._q_dt_s = None, None
        self.last_nis: dict[str, float] = {}
        self.last_nis_per_dim: dict[str, float] = {}

    # ---- inputs and measurements ------------------------------------------------------------

    def input_pwm(self, t_s: float, pwm) -> bool:
        """Commanded rotor PWM (4,), dimensionless, applied from `t_s` until the next sample."""
        t_s = float(t_s)
        pwm = np.array(pwm, dtype=np.float64)
        if pwm.shape != (4,):  # the usual 4-tuple needs no reshaped view (it costs a third more)
            pwm = pwm.reshape(4)
        latest = self._pending[-1][0] if self._pending else self._t_s
        if not (self._finite(pwm, t_s) and self._admit("pwm", t_s, latest)):
            return False
        if t_s == self._t_s:
            self._pwm = pwm
        else:
            self._pending.append((t_s, pwm))
        return True

    def update_position(self, t_s: float, xyz_m) -> bool:
        """World position (3,) [m], paper frame."""
        return self._measure("position", t_s, np.asarray(xyz_m, float))

    def update_attitude(self, t_s: float, euler_rad) -> bool:
        """Euler angles (phi, theta, psi) [rad], paper frame. Yaw is unwrapped to the estimate."""
        z = np.array(euler_rad, dtype=np.float64)
        psi_est = self._ukf.x[model.IPSI]
        z[2] = psi_est + math.remainder(z[2] - psi_est, 2.0 * math.pi)
        return self._measure("attitude", t_s, z)

    def update_imu(self, t_s: float, rates_rad_s, specific_force_m_s2=None) -> bool:
        """Body rates (p, q, r) [rad/s] and optionally specific force (3,) [m/s^2], body frame."""
        rates = np.asarray(rates_rad_s, float)
        if specific_force_m_s2 is None:
            return self._measure("imu", t_s, rates, "rates")
        z = np.concatenate([rates, np.asarray(specific_force_m_s2, float)])
        return self._measure("imu", t_s, z, "imu")

    def update_stacked(
        self,
        t_s: float,
        *,
        xyz_m=None,
        euler_rad=None,
        rates_rad_s=None,
        specific_force_m_s2=None,
    ) -> bool:
        """Position, attitude and IMU measured at one vehicle time, as ONE filter update.

        Same arguments and frames as `update_position`, `update_attitude` and `update_imu`; any
        may be left out. Stacking z (block-diagonal R) gives the same posterior as the separate
        updates for the linear parts (position, angles, rates) and costs one filterpy update
        instead of three. Each part is admitted as its own update would be (order, duplicates,
        finite); returns True if any part was used (`last_nis["stacked"]` then holds the NIS).
        """
        t_s = float(t_s)
        parts = (xyz_m, euler_rad, rates_rad_s, specific_force_m_s2)
        if all(part is not None for part in parts):  # what the pipeline sends: one array
            z = np.array([*xyz_m, *euler_rad, *rates_rad_s, *specific_force_m_s2], np.float64)
            if z.shape == (12,) and math.isfinite(t_s) and _all_finite(z):
                psi_est = self._ukf.x[model.IPSI]
                z[5] = psi_est + math.remainder(z[5] - psi_est, 2.0 * math.pi)
                return self._stack_admitted(t_s, z, _WHOLE_PARTS)
        parts = []
        if xyz_m is not None:
            parts.append(("position", np.asarray(xyz_m, float), "position"))
        if euler_rad is not None:
            z = np.array(euler_rad, dtype=np.float64)
            psi_est = self._ukf.x[model.IPSI]
            z[2] = psi_est + math.remainder(z[2] - psi_est, 2.0 * math.pi)
            parts.append(("attitude", z, "attitude"))
        if rates_rad_s is not None:
            if specific_force_m_s2 is None:
                parts.append(("imu", np.asarray(rates_rad_s, float), "rates"))
            else:
                z = np.concatenate([rates_rad_s, specific_force_m_s2]).astype(np.float64)
                parts.append(("imu", z, "imu"))
        if not parts:
            return False
        if not (math.isfinite(t_s) and all(_all_finite(p[1]) for p in parts)):
            parts = [p for p in parts if self._finite(p[1], t_s)]  # drop the bad parts only
        if not parts:
            return False
        z = np.concatenate([p[1] for p in parts])
        return self._stack_admitted(t_s, z, tuple((stream, key) for stream, _, key in parts))

    def _stack_admitted(self, t_s, z, parts: tuple[tuple[str, str], ...]) -> bool:
        """Admit each (stream, key) part of the stacked z (in order, not before the filter time)
        and apply the ones admitted as one update; False if none was."""
        not_before = self._t_s
        admitted = [self._admit(stream, t_s, not_before) for stream, _ in parts]
        if not any(admitted):
            return False
        if not all(admitted):  # keep z's blocks of the admitted parts
            blocks, i = [], 0
            for (_, key), used in zip(parts, admitted, strict=True):
                size = len(_COLUMNS[key])
                if used:
                    blocks.append(z[i : i + size])
                i += size
            z = np.concatenate(blocks)
        keys = tuple(key for (_, key), used in zip(parts, admitted, strict=True) if used)
        self._apply("stacked", t_s, z, keys)
        return True

    def _stacked(self, keys: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Block-diagonal R and the columns of h of the stacked parts `keys`, built once per
        combination."""
        found = self._stacked_parts.get(keys)
        if found is None:
            blocks = [self._r[key] for key in keys]
            size = sum(len(b) for b in blocks)
            r, i = np.zeros((size, size)), 0
            for block in blocks:
                r[i : i + len(block), i : i + len(block)] = block
                i += len(block)
            columns = np.array([c for key in keys for c in _COLUMNS[key]], dtype=np.int64)
            found = self._stacked_parts[keys] = (r, columns)
        return found

    def isolate(self, rotor: int) -> None:
        """From now on only `rotor` (1..4) may have lost effectiveness: the single-fault
        hypothesis once a fault is isolated. The other losses are pinned to 0 (their variance
        and random walk all but removed), so what the model cannot explain during the upset a
        loss causes goes to that rotor or to the state's process noise, not to its neighbours."""
        ukf = self._ukf
        for j in range(N_LOSS):
            if j == rotor - 1:
                continue
            i = ILOSS + j
            ukf.x[i] = 0.0
            ukf.P[i, :] = 0.0
            ukf.P[:, i] = 0.0
            ukf.P[i, i] = _PINNED_VAR
            self._q_density[i] = _PINNED_VAR
        self._q_dt_s = None  # rebuild Q with the new density
        self._sigmas_fresh = False

    # ---- outputs ------------------------------------------------------------------------------

    @property
    def t_s(self) -> float:
        """Vehicle time the estimate refers to [s]."""
        return self._t_s

    def estimate(self) -> Estimate:
        x = self._ukf.x.copy()  # one copy, viewed in two parts (the filter moves on in place)
        return Estimate(self._t_s, x[:ILOSS], x[ILOSS:], _loss_sigma(self._ukf.P))

    @property
    def covariance(self) -> np.ndarray:
        """Full filter covariance (20, 20), a copy."""
        return self._ukf.P.copy()

    @property
    def counts(self) -> SampleCounts:
        return SampleCounts(
            self._accepted,
            self._out_of_order,
            self._duplicate,
            self._long_gaps,
            self._invalid,
            self._resets,
        )

    def stream_status(self, t_s: float | None = None) -> StreamStatus:
        """Required streams never seen, or not seen within their timeout before `t_s`."""
        now = self._t_s if t_s is None else float(t_s)
        timeouts = {
            "pwm": self.tuning.pwm_timeout_s,
            "position": self.tuning.position_timeout_s,
            "attitude": self.tuning.attitude_timeout_s,
            "imu": self.tuning.imu_timeout_s,
        }
        required = self.tuning.required_streams
        missing = tuple(s for s in required if s not in self._last_seen)
        stale = tuple(
            s for s in required if s in self._last_seen and now - self._last_seen[s] > timeouts[s]
        )
        return StreamStatus(now, missing, stale)

    # ---- internals ----------------------------------------------------------------------------

    def _finite(self, values: np.ndarray, t_s: float) -> bool:
        if math.isfinite(t_s) and _all_finite(values):
            return True
        self._invalid += 1
        return False

    def _admit(self, stream: str, t_s: float, not_before_s: float) -> bool:
        if self._last_seen.get(stream) == t_s:
            self._duplicate += 1
            return False
        if t_s < not_before_s:
            self._out_of_order += 1
            return False
        self._last_seen[stream] = t_s
        self._accepted += 1
        return True

    def _measure(self, stream, t_s, z, key=None) -> bool:
        """Predict to `t_s` and update with `z`, measured as `key` of _COLUMNS (default: the
        stream)."""
        t_s = float(t_s)
        if not (self._finite(z, t_s) and self._admit(stream, t_s, self._t_s)):
            return False
        self._apply(stream, t_s, z, (key or stream,))
        return True

    def _apply(self, nis_key, t_s, z, keys: tuple[str, ...]) -> None:
        """Predict to `t_s`, update with `z`, measured as the _COLUMNS `keys`, stacked."""
        x_before = self._ukf.x  # predict and update make new arrays: this one stays as it is
        try:
            last_chunk = self._predict_to(t_s, defer_last=True)
            self._predict_update_points(last_chunk, z, *self._stacked(keys))
        except np.linalg.LinAlgError:
            self._reset(x_before, t_s)
            return
        self._sigmas_fresh = False
        nis = self._ukf.nis
        self.last_nis[nis_key] = nis
        self.last_nis_per_dim[nis_key] = nis / len(z)  # about 1 if consistent

    def _predict_update_points(self, chunk, z, r, columns) -> None:
        """The predict of `chunk` ((seg_dt_s, seg_pwm, q) of _predict_points, or None: no
        predict) and then the update of _update_points, in one compiled call (_cycle_kernel)."""
        if chunk is None:
            return self._update_points(z, r, columns)
        ukf, (seg_dt_s, seg_pwm, q) = self._ukf, chunk
        x, p, y, si, nis, status = _cycle_kernel(
            ukf.x, ukf.P, ukf.scale, ukf.Wm, ukf.Wc, q, seg_dt_s, seg_pwm, self._consts,
            self._max_rk4_step_s, z, r, columns, self._thrust_per_kg,
        )  # fmt: skip
        if status != _OK:
            raise np.linalg.LinAlgError(f"predict or update failed (status {status})")
        ukf.x, ukf.P, ukf.y, ukf.SI, ukf.nis, ukf.sigmas_f = x, p, y, si, nis, None

    def _update_points(self, z, r, columns) -> None:
        """SigmaPointFilter's update with h of the `columns` and noise r, then the clip of w
        (see _update_kernel); sigmas_f are drawn again unless fresh from the predict (a second
        update at the same time, or x was clipped). Raises LinAlgError as the filter would."""
        ukf, fresh = self._ukf, self._sigmas_fresh
        x, p, sigmas_f, y, si, nis, status = _update_kernel(
            ukf.x, ukf.P, ukf.sigmas_f if fresh else _NO_POINTS, not fresh, ukf.scale,
            ukf.Wm, ukf.Wc, z, r, columns, self._thrust_per_kg,
        )  # fmt: skip
        if status != _OK:
            raise np.linalg.LinAlgError(f"update failed (status {status})")
        ukf.x, ukf.P, ukf.sigmas_f, ukf.y, ukf.SI, ukf.nis = x, p, sigmas_f, y, si, nis

    def _reset(self, x_good: np.ndarray, t_s: float) -> None:
        """Numerical failure (covariance lost definiteness): keep the last good mean, restart P.

        Counted in `counts.resets`; rare in practice, but a live service must not die of it.
        """
        self._resets += 1
        ukf = self._ukf
        ukf.x = x_good
        ukf.P = self._p0.copy()
        self._constrain()
        self._t_s = max(self._t_s, t_s)
        self._sigmas_fresh = False

    def _predict_to(self, t_s: float, defer_last: bool = False):
        """Predict from the filter time to `t_s` with the input schedule; no-op if equal.
        With `defer_last` the last chunk's (seg_dt_s, seg_pwm, q) is returned instead of
        predicted (None if there is none), for the caller to predict with its update."""
        if t_s <= self._t_s:
            return None
        if self._pwm is None and not self._pending:
            self._t_s = t_s  # no input yet: nothing to predict with, measurements still update
            return None
        if t_s - self._t_s > self.tuning.max_predict_step_s:
            self._long_gaps += 1
        while self._t_s < t_s:
            t_end = min(t_s, self._t_s + self.tuning.max_predict_step_s)
            chunk = self._predict_chunk(t_end, defer_last and t_end == t_s)
        return chunk

    def _predict_chunk(self, t_end_s: float, defer: bool = False):
        """Advance the filter time to `t_end_s` and predict over the inputs in force; with
        `defer` return _predict_points' arguments instead (None if there is nothing to
        predict)."""
        seg_dt, seg_pwm = [], []
        t, pwm, pending = self._t_s, self._pwm, self._pending
        while pending and pending[0][0] <= t_end_s:
            t_next, pwm_next = pending.pop(0)
            if pwm is not None and t_next > t:
                seg_dt.append(t_next - t)
                seg_pwm.append(pwm)
            t, pwm = t_next, pwm_next
        if t_end_s > t and pwm is not None:
            seg_dt.append(t_end_s - t)
            seg_pwm.append(pwm)
        dt = t_end_s - self._t_s
        self._t_s, self._pwm = t_end_s, pwm
        if not seg_dt:
            return None
        # telemetry mostly comes at one rate: build Q once per dt (to the nanosecond, as stamps
        # in whole milliseconds give intervals that differ in the last bits)
        if self._q_dt_s is None or abs(dt - self._q_dt_s) > 1e-9:
            self._q, self._q_dt_s = np.diag(self._q_density * dt), dt
        # one segment (an input per measurement) is a view of that input, not a new array
        seg_pwm = seg_pwm[0].reshape(1, 4) if len(seg_pwm) == 1 else np.array(seg_pwm)
        chunk = (np.array(seg_dt), seg_pwm, self._q)
        if defer:
            return chunk
        # predict redraws sigmas_f from the prior; they stay valid unless the clip moved x
        self._sigmas_fresh = self._predict_points(*chunk)
        return None

    def _predict_points(self, seg_dt_s, seg_pwm, q) -> bool:
        """SigmaPointFilter's draw and predict with every sigma point through the model over
        the input segments (propagate_sigmas), then the clip of w, in one compiled call (see
        _predict_kernel). True if sigmas_f fit the clipped x. Raises LinAlgError as the filter
        would (a covariance not positive definite)."""
        ukf = self._ukf
        x, p, sigmas_f, ok, moved = _predict_kernel(
            ukf.x, ukf.P, ukf.scale, ukf.Wm, ukf.Wc, q, seg_dt_s, seg_pwm, self._consts,
            self._max_rk4_step_s,
        )  # fmt: skip
        if not ok:
            raise np.linalg.LinAlgError("covariance not positive definite")
        ukf.x, ukf.P, ukf.sigmas_f = x, p, sigmas_f
        return not moved

    def _constrain(self) -> bool:
        """Project the mean of w onto [0, 1]; True if that moved it."""
        return _clip_unit(self._ukf.x, ILOSS)
