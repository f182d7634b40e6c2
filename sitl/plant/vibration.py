"""IMU vibration: band-limited noise around the propellers' frequency, per IMU axis.

Each axis is white noise through a two-pole band-pass sampled at the physics rate,
    x_k = a1 x_(k-1) + a2 x_(k-2) + g (e_k - e_(k-2)),   a1 = 2 r cos(theta), a2 = -r^2,
with poles r e^(+-i theta): theta = 2 pi f0 dt puts the band at f0, r = exp(-pi B dt) gives it a
-3 dB width of about B, and the zeros at 0 and Nyquist keep it off the slow readings (no drift).
g makes the stationary std the requested rms (the filter's noise gain, from its impulse
response). Telemetry samples it at its stream rate, so (as on a real vehicle) the vibration
aliases into the logged readings.
"""

from __future__ import annotations

import math

import numpy as np

from qball_gcs.shared.compiled import compiled

N_AXES = 6  # accel x, y, z then gyro x, y, z
N_VIB_STATE = 4 * N_AXES  # per axis: x_(k-1), x_(k-2), e_(k-1), e_(k-2)


def resonator(centre_hz: float, bandwidth_hz: float, rms: float, dt_s: float):
    """(a1, a2, g) of the band-pass with stationary std `rms`."""
    if not 0.0 < centre_hz < 0.5 / dt_s:
        raise ValueError(f"vibration centre {centre_hz} Hz must be below Nyquist {0.5 / dt_s} Hz")
    theta = 2.0 * math.pi * centre_hz * dt_s
    r = math.exp(-math.pi * bandwidth_hz * dt_s)
    a1, a2 = 2.0 * r * math.cos(theta), -r * r
    # Unit-gain impulse response until it has died out (r^n below 1e-12).
    n = int(math.ceil(math.log(1e-12) / math.log(r))) + 3
    impulse = np.zeros(n)
    for k in range(n):
        drive = (1.0 if k == 0 else 0.0) - (1.0 if k == 2 else 0.0)
        past1 = impulse[k - 1] if k >= 1 else 0.0
        past2 = impulse[k - 2] if k >= 2 else 0.0
        impulse[k] = a1 * past1 + a2 * past2 + drive
    return a1, a2, rms / math.sqrt(float(np.sum(impulse * impulse)))


def pack(centre_hz, bandwidth_hz, accel_rms_m_s2, gyro_rms_rad_s, dt_s) -> np.ndarray:
    """(N_AXES, 3) coefficients a1, a2, g per axis."""
    table = np.empty((N_AXES, 3))
    for axis in range(N_AXES):
        rms = accel_rms_m_s2 if axis < 3 else gyro_rms_rad_s
        table[axis] = resonator(centre_hz, bandwidth_hz, rms, dt_s)
    return table


@compiled
def vibration_step(state, coeffs, noise6, out):
    """Advance every axis by one physics step; the current values go into out (N_AXES,)."""
    for axis in range(N_AXES):
        i = 4 * axis
        x1, x2, e1, e2 = state[i], state[i + 1], state[i + 2], state[i + 3]
        e = coeffs[axis, 2] * noise6[axis]
        x = coeffs[axis, 0] * x1 + coeffs[axis, 1] * x2 + e - e2
        state[i], state[i + 1], state[i + 2], state[i + 3] = x, x1, e, e1
        out[axis] = x
