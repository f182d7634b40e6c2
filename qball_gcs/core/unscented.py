"""The unscented Kalman filter's arithmetic: Merwe scaled sigma points and weights, the unscented
transform, predict and update, on whole arrays of sigma points.

The formulas, weights and order of operations are filterpy's (`MerweScaledSigmaPoints`,
`unscented_transform`, `UnscentedKalmanFilter.predict` / `update` with the default mean and
residual); tests hold a full cycle equal to filterpy's own filter. What differs is the cost: the
caller hands over the propagated points and the measurement rows as arrays (filterpy calls f(x)
and h(x) once per point and stacks a Python list), each step is a few compiled loops over 20 x
20 matrices (a numpy call on matrices this small costs more in dispatch than in arithmetic), and
nothing is copied for bookkeeping (filterpy keeps x_prior, P_prior, x_post, P_post and a deep
copy of z on every step). The covariances are symmetric positive definite: the Cholesky factor
builds the sigma points and inverts the innovation covariance, and a factor that fails raises
numpy's LinAlgError, as filterpy's would.
"""

from __future__ import annotations

import math

import numpy as np

from qball_gcs.shared.compiled import compiled


def merwe_weights(n: int, alpha: float, beta: float, kappa: float):
    """(Wm, Wc, lambda + n) of Merwe's scaled sigma points for an n-state filter."""
    lambda_ = alpha**2 * (n + kappa) - n
    c = 0.5 / (n + lambda_)
    wm, wc = np.full(2 * n + 1, c), np.full(2 * n + 1, c)
    wc[0] = lambda_ / (n + lambda_) + (1 - alpha**2 + beta)
    wm[0] = lambda_ / (n + lambda_)
    return wm, wc, lambda_ + n


@compiled
def _cholesky_lower(a, scale=1.0):
    """(L, ok): L lower triangular with L L^T = scale * a; ok False when that is not positive
    definite. Each element is scaled as it is read: the same products as forming scale * a
    first, without that matrix."""
    n = a.shape[0]
    low = np.zeros((n, n))
    for j in range(n):
        d = scale * a[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        if not d > 0.0:
            return low, False
        d = math.sqrt(d)
        low[j, j] = d
        for i in range(j + 1, n):
            t = scale * a[i, j]
            for k in range(j):
                t -= low[i, k] * low[j, k]
            low[i, j] = t / d
    return low, True


@compiled
def _sigma_points(x, P, scale):
    """(sigmas, ok) of merwe_sigma_points; U's row k is L's column k."""
    n = x.shape[0]
    low, ok = _cholesky_lower(P, scale)
    sigmas = np.empty((2 * n + 1, n))
    sigmas[0] = x
    for k in range(n):
        for j in range(n):
            sigmas[1 + k, j] = x[j] + low[j, k]
            sigmas[1 + n + k, j] = x[j] - low[j, k]
    return sigmas, ok


@compiled
def _add_symmetric(cov, i, j, value):
    """cov[i, j] += value and, off the diagonal, cov[j, i] += value."""
    cov[i, j] += value
    if j != i:
        cov[j, i] += value


@compiled
def _transform(sigmas, wm, wc, noise_cov):
    """(mean, cov, residuals) of unscented_transform, in loops (the matrices are small)."""
    n_points, n = sigmas.shape
    mean = np.zeros(n)
    for k in range(n_points):
        for i in range(n):
            mean[i] += wm[k] * sigmas[k, i]
    residuals = sigmas - mean
    # cov[i, j] = noise + the sum over k, in order, of residuals[k, i] * (wc[k] * residuals[k, j]):
    # the products wc[k] * residuals[k, j] are made once, the residuals are read as contiguous
    # rows of their transpose, and four sums of a row of cov run side by side (each still adds
    # its own terms in k order), so no sum waits on the one before it
    res_t = np.empty((n, n_points))
    weighted_t = np.empty((n, n_points))
    for k in range(n_points):
        for j in range(n):
            res_t[j, k] = residuals[k, j]
            weighted_t[j, k] = wc[k] * residuals[k, j]
    cov = noise_cov.copy()
    for i in range(n):
        r_i = res_t[i]
        j = i
        while j + 4 <= n:
            w0, w1, w2, w3 = weighted_t[j], weighted_t[j + 1], weighted_t[j + 2], weighted_t[j + 3]
            a0 = a1 = a2 = a3 = 0.0
            for k in range(n_points):
                a0 += r_i[k] * w0[k]
                a1 += r_i[k] * w1[k]
                a2 += r_i[k] * w2[k]
                a3 += r_i[k] * w3[k]
            _add_symmetric(cov, i, j, a0)
            _add_symmetric(cov, i, j + 1, a1)
            _add_symmetric(cov, i, j + 2, a2)
            _add_symmetric(cov, i, j + 3, a3)
            j += 4
        for rest in range(j, n):
            w_rest = weighted_t[rest]
            acc = 0.0
            for k in range(n_points):
                acc += r_i[k] * w_rest[k]
            _add_symmetric(cov, i, rest, acc)
    return mean, cov, residuals


@compiled
def _spd_inverse(a):
    """(a^-1, ok) of a symmetric positive definite a, from its Cholesky factor."""
    n = a.shape[0]
    low, ok = _cholesky_lower(a)
    inv_low = np.zeros((n, n))  # L^-1, lower triangular, by forward substitution
    if not ok:
        return inv_low, False
    for j in range(n):
        inv_low[j, j] = 1.0 / low[j, j]
        for i in range(j + 1, n):
            t = 0.0
            for k in range(j, i):
                t -= low[i, k] * inv_low[k, j]
            inv_low[i, j] = t / low[i, i]
    out = np.empty((n, n))  # a^-1 = L^-T L^-1
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(j, n):
                acc += inv_low[k, i] * inv_low[k, j]
            out[i, j] = acc
            out[j, i] = acc
    return out, True


_OK, _S_NOT_DEFINITE, _NOT_FINITE = 0, 1, 2


@compiled
def _update(x, P, sigmas_f, wm, wc, z, R, rows):
    """(x, P, y, SI, nis, status) of the Kalman update: x + K y, P - K S K^T with K = Pxz S^-1,
    P made symmetric again after the subtraction; nis = y^T S^-1 y."""
    n, m = x.shape[0], z.shape[0]
    zp, S, dz = _transform(rows, wm, wc, R)
    SI, ok = _spd_inverse(S)
    if not ok:
        return x, P, z, SI, 0.0, _S_NOT_DEFINITE
    pxz = np.zeros((n, m))
    for k in range(sigmas_f.shape[0]):
        for i in range(n):
            dx = (sigmas_f[k, i] - x[i]) * wc[k]
            for j in range(m):
                pxz[i, j] += dx * dz[k, j]
    K = pxz @ SI
    y = z - zp
    x_new = x + K @ y
    P_new = P - K @ (S @ K.T)
    P_new = 0.5 * (P_new + P_new.T)
    nis = y @ (SI @ y)
    if not np.all(np.isfinite(x_new)):
        return x_new, P_new, y, SI, nis, _NOT_FINITE
    return x_new, P_new, y, SI, nis, _OK


def merwe_sigma_points(x: np.ndarray, P: np.ndarray, scale: float) -> np.ndarray:
    """Rows x, x + U_k, x - U_k, with U the upper Cholesky factor of scale * P; shape (2n+1, n).

    Raises numpy's LinAlgError when P is not positive definite."""
    sigmas, ok = _sigma_points(x, P, scale)
    if not ok:
        raise np.linalg.LinAlgError("covariance not positive definite")
    return sigmas


def unscented_transform(sigmas, wm, wc, noise_cov):
    """Weighted mean and covariance of the rows of `sigmas`, plus `noise_cov`."""
    mean, cov, _ = _transform(sigmas, wm, wc, noise_cov)
    return mean, cov


class SigmaPointFilter:
    """Mean `x`, covariance `P`, and the sigma points `sigmas_f` drawn from them after a predict.

    predict: `draw()` the points, propagate them (the caller's f, all at once), `predict(points,
    Q)`. update: `update(z, R, rows)` with `rows` = h of every row of `sigmas_f`. After an
    update `y` is the innovation, `SI` the inverse of its covariance and `nis` y^T SI y.
    """

    __slots__ = ("x", "P", "sigmas_f", "y", "SI", "nis", "Wm", "Wc", "scale")

    def __init__(self, n: int, *, alpha: float, beta: float, kappa: float):
        self.Wm, self.Wc, self.scale = merwe_weights(n, alpha, beta, kappa)  # scale: lambda + n
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self.sigmas_f: np.ndarray | None = None
        self.y: np.ndarray | None = None
        self.SI: np.ndarray | None = None
        self.nis = math.nan

    def draw(self) -> np.ndarray:
        """Sigma points of the current x and P."""
        return merwe_sigma_points(self.x, self.P, self.scale)

    def predict(self, propagated: np.ndarray, Q: np.ndarray) -> None:
        """The prior from the propagated points and process noise Q; redraws `sigmas_f`."""
        self.x, self.P, _ = _transform(propagated, self.Wm, self.Wc, Q)
        self.sigmas_f = self.draw()

    def update(self, z: np.ndarray, R: np.ndarray, rows: np.ndarray) -> None:
        """The posterior given measurement z (noise R); `rows` is h(sigmas_f), shape (2n+1, m).

        P is made symmetric again (the K S K^T subtraction leaves rounding asymmetry). Raises
        LinAlgError, leaving x and P as they were, when the innovation covariance is not
        positive definite or the new mean is not finite."""
        x, P, y, SI, nis, status = _update(
            self.x, self.P, self.sigmas_f, self.Wm, self.Wc, z, R, rows
        )
        if status == _S_NOT_DEFINITE:
            raise np.linalg.LinAlgError("innovation covariance not positive definite")
        if status == _NOT_FINITE:
            raise np.linalg.LinAlgError("non-finite state after update")
        self.x, self.P, self.y, self.SI, self.nis = x, P, y, SI, nis
