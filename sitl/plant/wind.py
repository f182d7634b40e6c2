"""Wind for the simulated plants: a mean wind, Dryden turbulence and discrete 1-cosine gusts.

Turbulence is the low-altitude Dryden form of MIL-F-8785C / MIL-HDBK-1797 (heights in feet inside
the spec's formulas, metres at this module's edge):
    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,
with W20 the wind speed at 20 ft (6 m) that sets the intensity (15 kt light, 30 moderate, 45
severe). It is white noise through the Dryden forming filters, in time through the frozen-field
hypothesis (a correlation length L is passed in L / V seconds at airspeed V):
    u: sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u/V) s)             (first order)
    v, w: sigma sqrt(L / (pi V)) (1 + sqrt(3) (L/V) s) / (1 + (L/V) s)^2   (second order)
A hovering vehicle has no airspeed of its own; V has a floor (min_airspeed_m_s) so that the field
still moves past it. The spec's model is valid from 10 ft up: lower heights use 10 ft.
Axes: u along the mean wind (north when there is none), v to its right, w up.

Gusts are 1-cosine pulses in time: A/2 (1 - cos(2 pi (t - t0) / D)) for t0 <= t <= t0 + D, peak A
at the middle.
"""

from __future__ import annotations

import math

import numpy as np

from qball_gcs.shared.compiled import compiled

FT_PER_M = 1.0 / 0.3048
MIN_HEIGHT_FT = 10.0
SQRT3 = math.sqrt(3.0)
MAX_GUSTS = 8

# Turbulence filter state layout, shape (N_TURB_STATE,): u; v's two lag stages; w's two stages.
TS_U, TS_VA, TS_VB, TS_WA, TS_WB = range(5)
N_TURB_STATE = 5


@compiled
def dryden_low_altitude(height_m, w20_m_s):
    """(sigma_u, sigma_v, sigma_w) [m/s] and (L_u, L_v, L_w) [m] at a height above ground."""
    h_ft = max(height_m * FT_PER_M, MIN_HEIGHT_FT)
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * w20_m_s
    sigma_uv = sigma_w / base**0.4
    length_uv_m = h_ft / base**1.2 / FT_PER_M
    length_w_m = h_ft / FT_PER_M
    return sigma_uv, sigma_uv, sigma_w, length_uv_m, length_uv_m, length_w_m


@compiled
def _first_order(x, noise, sigma, tau_s, dt_s):
    """Exact step of a first-order Gauss-Markov process with stationary std sigma."""
    phi = math.exp(-dt_s / tau_s)
    return phi * x + sigma * math.sqrt(1.0 - phi * phi) * noise


@compiled
def _second_order(state, ia, ib, noise, sigma, tau_s, dt_s):
    """One step of (1 + sqrt(3) T s) / (1 + T s)^2 on white noise, output std sigma.

    Two equal first-order stages a -> b; the output is b + sqrt(3) T b' = sqrt(3) a +
    (1 - sqrt(3)) b. White noise of two-sided intensity q gives variance q / T at the output, so
    q = sigma^2 T; stage a alone then has variance q / (2 T) = sigma^2 / 2.
    """
    a = state[ia]
    state[ia] = _first_order(a, noise, sigma / math.sqrt(2.0), tau_s, dt_s)
    phi = math.exp(-dt_s / tau_s)
    # b follows the mean of a over the step (trapezoid), exact to second order in dt / T.
    state[ib] = phi * state[ib] + (1.0 - phi) * 0.5 * (a + state[ia])
    return SQRT3 * state[ia] + (1.0 - SQRT3) * state[ib]


@compiled
def turbulence_step(state, noise3, height_m, airspeed_m_s, w20_m_s, min_airspeed_m_s, dt_s, out):
    """Advance the Dryden filters by dt_s; writes (u, v, w) [m/s] into `out` (3,)."""
    su, sv, sw, lu, lv, lw = dryden_low_altitude(height_m, w20_m_s)
    speed = max(airspeed_m_s, min_airspeed_m_s)
    state[TS_U] = _first_order(state[TS_U], noise3[0], su, lu / speed, dt_s)
    out[0] = state[TS_U]
    out[1] = _second_order(state, TS_VA, TS_VB, noise3[1], sv, lv / speed, dt_s)
    out[2] = _second_order(state, TS_WA, TS_WB, noise3[2], sw, lw / speed, dt_s)


@compiled
def turbulence_series(noise, height_m, airspeed_m_s, w20_m_s, dt_s):
    """u, v, w (n, 3) from n rows of standard normals, starting from a stationary state."""
    su, sv, sw, _, _, _ = dryden_low_altitude(height_m, w20_m_s)
    state = np.zeros(N_TURB_STATE)
    state[TS_U] = su * noise[0, 0]
    out = np.empty((noise.shape[0], 3))
    for k in range(noise.shape[0]):
        turbulence_step(state, noise[k], height_m, airspeed_m_s, w20_m_s, 0.0, dt_s, out[k])
    return out


@compiled
def gust_speed(t_s, start_s, amplitude_m_s, duration_s):
    """The 1-cosine gust's speed [m/s] at t_s (zero outside its pulse)."""
    phase = (t_s - start_s) / duration_s
    if phase < 0.0 or phase > 1.0:
        return 0.0
    return 0.5 * amplitude_m_s * (1.0 - math.cos(2.0 * math.pi * phase))


def toward_unit_paper(from_deg: float) -> tuple[float, float]:
    """Unit vector (x north, y west) of a wind blowing FROM `from_deg` (clockwise from north)."""
    toward = math.radians(from_deg + 180.0)
    north, east = math.cos(toward), math.sin(toward)
    return north, -east


def pack_gusts(gusts) -> np.ndarray:
    """(MAX_GUSTS, 5): start, amplitude, duration, direction x, y (paper frame); unused rows 0."""
    if len(gusts) > MAX_GUSTS:
        raise ValueError(f"at most {MAX_GUSTS} gusts, got {len(gusts)}")
    table = np.zeros((MAX_GUSTS, 5))
    for row, (start_s, amplitude_m_s, duration_s, from_deg) in enumerate(gusts):
        table[row, :3] = start_s, amplitude_m_s, duration_s
        table[row, 3:] = toward_unit_paper(from_deg)
    return table
