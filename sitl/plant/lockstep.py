"""The compiled plant loop: controller (zero-order hold) + RK4 plant + ground contact, in lockstep.

One loop for every plant qball-sitl flies, as RotorPy's `Multirotor` is one vehicle with its
aerodynamics switched on or off: the Qball-X4 in still air, the Qball in wind (drag), and the
generic X quadrotor (its own physics and command path). Each physics step of `dt_s`:
  1. every `decimation` steps, the controller runs on noisy measurements (one noise row each)
     and its command is held until the next;
  2. in moving air (AF_AIR_ON: the generic plant or any wind) the wind and the vibration take a
     step (one row of the air noise buffer each, sitl/plant/lockstep_aero.py);
  3. the plant takes one step of the shared RK4 (sitl/plant/dynamics.py);
  4. the rigid, sticky ground holds it, and land mode disarms after resting there long enough.
Everything runs in one numba function, so a simulated second at 1 kHz costs no Python call per
step. State lives in two float vectors the caller owns (layouts below); the loop mutates the
work vector in place.
"""

from __future__ import annotations

import math

import numpy as np

from qball_gcs.core import model as qmodel
from qball_gcs.core.model import IPSI, IR, IVX, IZ, N_STATE
from qball_gcs.shared.compiled import compiled
from sitl.plant import lockstep_aero as aero
from sitl.plant.control_law import (
    MODE_OFF,
    N_ATT,
    N_CTRL_CONSTS,
    N_MEMORY,
    N_POS,
    N_SETPOINT,
    control_step,
)
from sitl.plant.dynamics import PLANT_GENERIC_X, plant_step, rotor_thrust_sum, weight_n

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
N_NOISE = 12  # controller measurement noise: standard normals per control update

# The mutable arrays live in one work vector and the fixed ones in another, so that a call from
# Python passes five arguments (numba's dispatch costs per argument). Work vector offsets:
W_STATE = 0
W_SP = W_STATE + N_STATE
W_MEM = W_SP + N_SETPOINT
W_STATUS = W_MEM + N_MEMORY
W_PWM = W_STATUS + N_STATUS  # the held motor command of the controller's mixer (4,)
W_LOSS = W_PWM + 4  # rotor losses w_i (4,)
W_AIR = W_LOSS + 4  # the air and the plant's own command (lockstep_aero's A_* layout)
N_WORK = W_AIR + aero.N_AIR
# Fixed vector offsets:
F_CONSTS = 0  # the Qball model's constants (qball_gcs.core.model.model_constants)
F_CC = F_CONSTS + qmodel.N_CONSTS  # controller constants (sitl.plant.controller)
F_KPOS = F_CC + N_CTRL_CONSTS  # position-mode gain (4, N_POS)
F_KATT = F_KPOS + 4 * N_POS  # attitude-mode gain (3, N_ATT)
F_NOISE_STD = F_KATT + 3 * N_ATT  # standard deviations of the measurement noise (N_NOISE,)
F_DT_S = F_NOISE_STD + N_NOISE  # physics step [s]
F_DECIMATION = F_DT_S + 1  # physics steps per control update
F_AIR = F_DECIMATION + 1  # lockstep_aero's AF_* layout
N_FIXED = F_AIR + aero.N_AIR_FIXED


def pack_fixed(model_consts, gains, noise_std, air_fixed, dt_s: float, decimation: int):
    """The fixed vector: model constants, controller constants and gains, noise stds, the
    physics step and the control decimation, the air (lockstep_aero.pack_air_fixed)."""
    if model_consts.shape != (qmodel.N_CONSTS,):
        raise ValueError("model_constants layout changed; update sitl.plant.lockstep")
    return np.concatenate(
        [model_consts, gains.consts, gains.position.ravel(), gains.attitude.ravel(), noise_std,
         [dt_s, decimation], air_fixed]
    ).astype(np.float64)  # fmt: skip


@compiled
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


@compiled
def run_steps(work, fixed, noise_buf, air_noise, n_steps):
    """Advance up to `n_steps` physics steps (module doc) on the work and fixed vectors (the
    W_* and F_* layouts).

    noise_buf (n, N_NOISE): standard normals, one row per control update, scaled by the noise
    stds; air_noise (m, lockstep_aero.N_AIR_NOISE): one row per physics step in moving air
    (unused in still air). Returns the steps taken: fewer than n_steps when a noise buffer ran
    out (status ST_NOISE, or air[A_NOISE_ROW], at its end): refill that buffer and call again.
    """
    state = work[W_STATE:W_SP]
    sp = work[W_SP:W_MEM]
    mem = work[W_MEM:W_STATUS]
    status = work[W_STATUS:W_PWM]
    pwm_cmd = work[W_PWM:W_LOSS]
    loss = work[W_LOSS:W_AIR]
    air = work[W_AIR:N_WORK]
    qconsts = fixed[F_CONSTS:F_CC]
    cc = fixed[F_CC:F_KPOS]
    k_pos = fixed[F_KPOS:F_KATT].reshape((4, N_POS))
    k_att = fixed[F_KATT:F_NOISE_STD].reshape((3, N_ATT))
    noise_std = fixed[F_NOISE_STD:F_DT_S]
    dt_s = fixed[F_DT_S]
    decimation = int(fixed[F_DECIMATION])
    air_fixed = fixed[F_AIR:N_FIXED]
    plant = int(air_fixed[aero.AF_PLANT])
    in_air = air_fixed[aero.AF_AIR_ON] != 0.0
    gconsts = air_fixed[aero.AF_GX : aero.AF_GUSTS]
    drag = air_fixed[aero.AF_QBALL_DRAG : aero.AF_QBALL_DRAG + 2]
    cmd = air[aero.A_CMD : aero.A_CMD + 4]  # what the plant's motors are commanded
    meas = np.empty(N_NOISE)
    stage, slopes = np.empty(N_STATE), np.empty((4, N_STATE))
    wind_now = np.zeros(3)
    weight = weight_n(plant, qconsts, gconsts)
    air_row = 0
    for done in range(n_steps):
        step = int(status[ST_STEP])
        if in_air:
            air_row = int(air[aero.A_NOISE_ROW])
            if air_row >= air_noise.shape[0]:
                return done
        if step % decimation == 0:
            row = int(status[ST_NOISE])
            if row >= noise_buf.shape[0]:
                return done
            for j in range(N_NOISE):
                meas[j] = state[j] + noise_std[j] * noise_buf[row, j]
            status[ST_NOISE] = row + 1
            mode = int(status[ST_MODE])
            on_ground = status[ST_ON_GROUND] != 0.0
            if plant == PLANT_GENERIC_X:
                max_turn = air_fixed[aero.AF_YAW_RATE] * dt_s * decimation
                aero.generic_control(meas, sp, mem, mode, on_ground, k_pos, k_att, cc,
                                     dt_s * decimation, max_turn, pwm_cmd, air, air_fixed,
                                     cmd)  # fmt: skip
            else:
                control_step(
                    meas, sp, mem, mode, on_ground, k_pos, k_att, cc, dt_s * decimation, pwm_cmd
                )
                for i in range(4):
                    cmd[i] = pwm_cmd[i]
        if in_air:
            air[aero.A_NOISE_ROW] = air_row + 1
            aero.air_step(air, air_fixed, air_noise[air_row], state, step * dt_s, dt_s, wind_now)
        psi_before = state[IPSI] if status[ST_ON_GROUND] != 0.0 else math.nan
        plant_step(state, dt_s, stage, slopes, plant, in_air, cmd, loss, wind_now, qconsts,
                   gconsts, drag)  # fmt: skip
        on_ground = _ground_contact(state, psi_before)
        if on_ground:  # resting needs the thrust below the weight; otherwise it is lifting off
            on_ground = rotor_thrust_sum(plant, state, loss, qconsts, gconsts) <= weight
        status[ST_ON_GROUND] = 1.0 if on_ground else 0.0
        status[ST_GROUND_S] = status[ST_GROUND_S] + dt_s if on_ground else 0.0
        if status[ST_DISARM_ON_TOUCHDOWN] != 0.0 and status[ST_GROUND_S] >= status[ST_TOUCHDOWN_S]:
            status[ST_MODE] = MODE_OFF
            status[ST_DISARM_ON_TOUCHDOWN] = 0.0
        status[ST_STEP] = step + 1
    return n_steps
