"""The unscented Kalman filter's arithmetic: Merwe scaled sigma points and weights, the unscented
transform, predict and update, on whole arrays of sigma points.

The formulas, weights and order of operations are filterpy's (`MerweScaledSigmaPoints`,
`unscented_transform`, `UnscentedKalmanFilter.predict` / `update` with the default mean and
residual); tests hold a full cycle equal to filterpy's own filter. What differs is the cost: the
caller hands over the propagated points and the measurement rows as arrays (filterpy calls f(x)
and h(x) once per point and stacks a Python list), the points are built with one LAPACK call,
and nothing is copied for bookkeeping (filterpy keeps x_prior, P_prior, x_post, P_post and a
deep copy of z on every step). At 50 updates a second that bookkeeping cost about as much as
the arithmetic.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dpotrf


def merwe_weights(n: int, alpha: float, beta: float, kappa: float):
    """(Wm, Wc, lambda + n) of Merwe's scaled sigma points for an n-state filter."""
    lambda_ = alpha**2 * (n + kappa) - n
    c = 0.5 / (n + lambda_)
    wm, wc = np.full(2 * n + 1, c), np.full(2 * n + 1, c)
    wc[0] = lambda_ / (n + lambda_) + (1 - alpha**2 + beta)
    wm[0] = lambda_ / (n + lambda_)
    return wm, wc, lambda_ + n


def merwe_sigma_points(x: np.ndarray, P: np.ndarray, scale: float) -> np.ndarray:
    """Rows x, x + U_k, x - U_k, with U the upper Cholesky factor of scale * P; shape (2n+1, n).

    Raises numpy's LinAlgError when P is not positive definite."""
    n = x.shape[0]
    upper, info = dpotrf(scale * P, lower=0, clean=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"covariance not positive definite (dpotrf info {info})")
    sigmas = np.empty((2 * n + 1, n))
    sigmas[0] = x
    np.add(x, upper, out=sigmas[1 : n + 1])
    np.subtract(x, upper, out=sigmas[n + 1 :])
    return sigmas


def unscented_transform(sigmas, wm, wc, noise_cov):
    """Weighted mean and covariance of the rows of `sigmas`, plus `noise_cov`; also the
    residuals (s_k - mean), which the cross-covariance reuses."""
    mean = wm @ sigmas
    residuals = sigmas - mean
    # = residuals^T diag(wc) residuals, without building the diagonal: the same products
    cov = residuals.T @ (wc[:, None] * residuals)
    cov += noise_cov
    return mean, cov, residuals


class SigmaPointFilter:
    """Mean `x`, covariance `P`, and the sigma points `sigmas_f` drawn from them after a predict.

    predict: `draw()` the points, propagate them (the caller's f, all at once), `predict(points,
    Q)`. update: `update(z, R, rows)` with `rows` = h of every row of `sigmas_f`. After an
    update `y` is the innovation and `SI` the inverse of its covariance.
    """

    __slots__ = ("x", "P", "sigmas_f", "y", "SI", "Wm", "Wc", "_scale")

    def __init__(self, n: int, *, alpha: float, beta: float, kappa: float):
        self.Wm, self.Wc, self._scale = merwe_weights(n, alpha, beta, kappa)
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self.sigmas_f: np.ndarray | None = None
        self.y: np.ndarray | None = None
        self.SI: np.ndarray | None = None

    def draw(self) -> np.ndarray:
        """Sigma points of the current x and P."""
        return merwe_sigma_points(self.x, self.P, self._scale)

    def predict(self, propagated: np.ndarray, Q: np.ndarray) -> None:
        """The prior from the propagated points and process noise Q; redraws `sigmas_f`."""
        self.x, self.P, _ = unscented_transform(propagated, self.Wm, self.Wc, Q)
        self.sigmas_f = self.draw()

    def update(self, z: np.ndarray, R: np.ndarray, rows: np.ndarray) -> None:
        """The posterior given measurement z (noise R); `rows` is h(sigmas_f), shape (2n+1, m)."""
        zp, S, dz = unscented_transform(rows, self.Wm, self.Wc, R)
        SI = np.linalg.inv(S)
        # cross-covariance sum_k wc_k (x_k - x)(z_k - zp)^T, as one product
        pxz = ((self.sigmas_f - self.x) * self.Wc[:, None]).T @ dz
        K = pxz @ SI
        self.y = z - zp
        self.x = self.x + K @ self.y
        self.P = self.P - K @ (S @ K.T)
        self.SI = SI
