"""The compiled inner loop: controller (zero-order hold) + RK4 plant + ground contact, in lockstep.

Everything here runs inside one numba function so that a simulated second at 1 kHz costs no
Python call per step. State lives in small float arrays the caller owns (see the layouts below);
the function mutates them in place.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import sys
from functools import lru_cache

import numpy as np
from numba import njit

from qball_gcs.core import model as qmodel
from qball_gcs.core.model import IMOTOR, IPSI, IR, IVX, IZ, N_STATE, state_derivative_into
from sitl.plant import control_law, controller
from sitl.plant.control_law import (
    MODE_OFF,
    N_ATT,
    N_CTRL_CONSTS,
    N_MEMORY,
    N_POS,
    N_SETPOINT,
    control_step,
)

# Status vector layout, shape (N_STATUS,).
(
    ST_MODE,  # controller mode (sitl.plant.control_law.MODE_*)
    ST_STEP,  # physics steps taken since start
    ST_NOISE,  # next unused row of the noise buffer
    ST_ON_GROUND,  # 1.0 while resting on the ground
    ST_GROUND_S,  # how long it has rested on the ground [s]
    ST_DISARM_ON_TOUCHDOWN,  # 1.0 in land mode
    ST_TOUCHDOWN_S,  # rest time on the ground after which land mode disarms [s]
) = range(7)
N_STATUS = 7

# The mutable arrays live in one work vector and the fixed ones in another, so that a call from
# Python passes six arguments (numba's dispatch costs per argument). Offsets:
W_STATE = 0
W_SP = W_STATE + qmodel.N_STATE
W_MEM = W_SP + N_SETPOINT
W_STATUS = W_MEM + N_MEMORY
W_PWM = W_STATUS + N_STATUS  # the held motor command (4,)
W_LOSS = W_PWM + 4  # rotor losses w_i (4,)
N_WORK = W_LOSS + 4
N_MODEL_CONSTS = 10
F_CONSTS = 0
F_CC = F_CONSTS + N_MODEL_CONSTS
F_KPOS = F_CC + N_CTRL_CONSTS
F_KATT = F_KPOS + 4 * N_POS
F_NOISE_STD = F_KATT + 3 * N_ATT
N_FIXED = F_NOISE_STD + 12


def pack_fixed(model_consts, gains, noise_std) -> np.ndarray:
    """The fixed vector: model constants, controller constants, both gains, noise stds."""
    if model_consts.shape != (N_MODEL_CONSTS,):
        raise ValueError("model_constants layout changed; update sitl.plant.lockstep")
    return np.concatenate(
        [model_consts, gains.consts, gains.position.ravel(), gains.attitude.ravel(), noise_std]
    ).astype(np.float64)


@njit  # not cached on its own: it calls the model (compiled into kernel()'s cache)
def rk4_step_inplace(state, pwm_cmd, loss, consts, dt_s, scratch, k):
    """qball_gcs.core.model.rk4_step, bit for bit, updating `state` in place.

    The same derivative and the same arithmetic in the same order, without the temporary
    arrays the expression form allocates per step: `scratch` (N_STATE,) holds the stages and
    `k` (4, N_STATE) the four slopes.
    """
    k1, k2, k3, k4 = k[0], k[1], k[2], k[3]
    state_derivative_into(state, pwm_cmd, loss, consts, k1)
    for i in range(N_STATE):
        scratch[i] = state[i] + 0.5 * dt_s * k1[i]
    state_derivative_into(scratch, pwm_cmd, loss, consts, k2)
    for i in range(N_STATE):
        scratch[i] = state[i] + 0.5 * dt_s * k2[i]
    state_derivative_into(scratch, pwm_cmd, loss, consts, k3)
    for i in range(N_STATE):
        scratch[i] = state[i] + dt_s * k3[i]
    state_derivative_into(scratch, pwm_cmd, loss, consts, k4)
    for i in range(N_STATE):
        state[i] = state[i] + dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit  # not cached on its own: it uses the model's layout (compiled into kernel()'s cache)
def _ground_contact(state, psi_before):
    """Project the state onto the ground if it went below it; True when it rests there.

    The ground is rigid, level and sticky: a vehicle that reaches z = 0 stops there, level,
    still and without turning, until the thrust lifts it again.
    """
    if state[IZ] > 0.0:
        return False
    state[IZ] = 0.0
    if psi_before == psi_before:  # not NaN: friction also holds the heading
        state[IPSI] = psi_before
    for i in range(IVX, IR + 1):
        if i != IPSI:
            state[i] = 0.0
    return True


def _source_fingerprint() -> int:
    """Hash of the sources the compiled loop is built from (this module, the law, the model)."""
    digest = hashlib.sha256()
    for module in (qmodel, control_law, controller, sys.modules[__name__]):
        digest.update(inspect.getsource(module).encode())
    return int(digest.hexdigest()[:15], 16)


@lru_cache(maxsize=1)
def kernel():
    """The compiled loop `run_steps`, built on first use.

    numba's on-disk cache only notices edits to the file of the cached function itself, not to
    the functions it calls from other modules (numba issue #1833). The loop therefore closes over
    a fingerprint of all the sources it calls: numba hashes closure variables into its cache key,
    so an edit anywhere recompiles instead of silently running stale code.
    """
    fingerprint = _source_fingerprint()

    @njit(cache=True)
    def step_loop(work, fixed, noise_buf, dt_s, decimation, n_steps):
        """run_steps on the packed vectors (see the W_* and F_* offsets)."""
        if fingerprint < 0:  # never true; only ties the cache entry to the sources
            return -1
        return run_steps(
            work[W_STATE:W_SP],
            work[W_SP:W_MEM],
            work[W_MEM:W_STATUS],
            work[W_STATUS:W_PWM],
            work[W_PWM:W_LOSS],
            work[W_LOSS:N_WORK],
            fixed[F_CONSTS:F_CC],
            fixed[F_KPOS:F_KATT].reshape((4, N_POS)),
            fixed[F_KATT:F_NOISE_STD].reshape((3, N_ATT)),
            fixed[F_CC:F_KPOS],
            noise_buf,
            fixed[F_NOISE_STD:N_FIXED],
            dt_s,
            decimation,
            n_steps,
        )

    return step_loop


@njit
def run_steps(
    state,
    sp,
    mem,
    status,
    pwm_cmd,
    loss,
    consts,
    k_pos,
    k_att,
    cc,
    noise_buf,
    noise_std,
    dt_s,
    decimation,
    n_steps,
):
    """Advance up to `n_steps` physics steps of `dt_s`; the controller runs every `decimation`.

    state (16,) paper frame; sp, mem: controller setpoint and memory; status (N_STATUS,);
    pwm_cmd (4,) the held command; loss (4,) rotor losses w_i; consts: model_constants;
    k_pos, k_att, cc: sitl.plant.controller gains and constants; noise_buf (n, 12) standard normals,
    one row per control update, scaled by noise_std (12,). Returns the steps taken: fewer than
    n_steps only when the noise buffer ran out (refill it and call again).
    """
    meas = np.empty(12)
    scratch = np.empty(N_STATE)
    slopes = np.empty((4, N_STATE))
    weight = consts[0] * consts[1]  # m g (model_constants layout)
    for done in range(n_steps):
        step = int(status[ST_STEP])
        if step % decimation == 0:
            row = int(status[ST_NOISE])
            if row >= noise_buf.shape[0]:
                return done
            for j in range(12):
                meas[j] = state[j] + noise_std[j] * noise_buf[row, j]
            status[ST_NOISE] = row + 1
            control_step(
                meas,
                sp,
                mem,
                int(status[ST_MODE]),
                status[ST_ON_GROUND] != 0.0,
                k_pos,
                k_att,
                cc,
                dt_s * decimation,
                pwm_cmd,
            )
        psi_before = state[IPSI] if status[ST_ON_GROUND] != 0.0 else math.nan
        rk4_step_inplace(state, pwm_cmd, loss, consts, dt_s, scratch, slopes)
        on_ground = _ground_contact(state, psi_before)
        if on_ground:
            # Resting needs the thrust below the weight; otherwise it is lifting off.
            thrust = 0.0
            for i in range(4):
                thrust += consts[3] * (1.0 - loss[i]) * state[IMOTOR + i]
            on_ground = thrust <= weight
        status[ST_ON_GROUND] = 1.0 if on_ground else 0.0
        status[ST_GROUND_S] = status[ST_GROUND_S] + dt_s if on_ground else 0.0
        if status[ST_DISARM_ON_TOUCHDOWN] != 0.0 and status[ST_GROUND_S] >= status[ST_TOUCHDOWN_S]:
            status[ST_MODE] = MODE_OFF
            status[ST_DISARM_ON_TOUCHDOWN] = 0.0
        status[ST_STEP] = step + 1
    return n_steps
