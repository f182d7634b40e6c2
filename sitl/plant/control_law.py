"""The onboard control law, compiled: reference model, position and attitude LQR, mixer.

Pure numerical code for the numba loop in sitl/plant/lockstep.py. Gains and constants come from
sitl/controller.py (designed with scipy); the array layouts they share are defined here.

Paper frame (x forward, y left, z up). Virtual inputs v = (U_z, tau_theta, tau_phi, tau_psi) [N,
N m]; the motor lag is tracked by an internal copy of it driven by the controller's own commands.
"""

from __future__ import annotations

import math

import numpy as np

from qball_gcs.shared.compiled import compiled

N_POS = 20  # states of the position-mode design
N_ATT = 12  # states of the attitude-mode design

MODE_OFF, MODE_IDLE, MODE_POSITION, MODE_ATTITUDE, MODE_DIRECT = 0, 1, 2, 3, 4

# Setpoint vector layout (paper frame), shape (N_SETPOINT,).
(
    SP_X,
    SP_Y,
    SP_Z,
    SP_VX,
    SP_VY,
    SP_VZ,
    SP_AX,
    SP_AY,
    SP_AZ,
    SP_PSI,
    SP_PHI,
    SP_THETA,
    SP_THRUST,  # attitude mode: collective thrust [N]
    SP_INTEGRATE,  # 1.0: the position setpoint moves with the velocity setpoint (velocity, land)
    SP_Z_FLOOR,  # lowest z the moving setpoint may reach [m]
    SP_SMOOTH,  # 1.0: a position-only setpoint, approached through the reference model
) = range(16)
SP_MOTOR = 16  # direct mode: the four motor PWM commands, passed through (clipped)
N_SETPOINT = 20

# Controller memory layout, shape (N_MEMORY,).
(
    MEM_IX,
    MEM_IY,
    MEM_IZ,
    MEM_IPSI,
    MEM_IPHI_ATT,
    MEM_ITHETA_ATT,
    MEM_IPSI_ATT,
) = range(7)
MEM_MOTOR = 7  # four internal motor-lag estimates
MEM_SAT_BASE = 11  # 1.0 when the last command hit a motor limit in thrust, roll or pitch
MEM_SAT_YAW = 12  # 1.0 when the last yaw torque did not fit (anti-windup per channel)
MEM_REF = 13  # reference-model position (3) and velocity (3), paper frame
N_MEMORY = 19

# Packed controller constants, shape (N_CTRL_CONSTS,).
(
    CC_M,
    CC_G,
    CC_K,
    CC_L,
    CC_KPSI,
    CC_OMEGA,
    CC_SAT,
    CC_IDLE,
    CC_MAX_POS_ERR_XY,
    CC_MAX_POS_ERR_Z,
    CC_MAX_VEL_ERR,
    CC_MAX_TILT,
    CC_MAX_INT_XY,
    CC_MAX_INT_Z,
    CC_MAX_INT_PSI,
    CC_MAX_INT_ATT,
    CC_SMOOTH_OMEGA,
    CC_SMOOTH_SPEED_XY,
    CC_SMOOTH_SPEED_Z,
    CC_SMOOTH_ACCEL,
) = range(20)
N_CTRL_CONSTS = 20


@compiled
def wrap_angle(angle_rad):
    """Angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@compiled
def _clip(value, limit):
    return min(max(value, -limit), limit)


@compiled
def _spread(values):
    high = max(max(values[0], values[1]), max(values[2], values[3]))
    low = min(min(values[0], values[1]), min(values[2], values[3]))
    return high, low


@compiled
def mix(u_z, tau_theta, tau_phi, tau_psi, cc, pwm_out):
    """Invert the mixer (paper eq 2) into `pwm_out` (4,), within [0, pwm_saturation].

    On saturation: if the four commands span more than the PWM range, yaw torque is scaled down
    until they fit (roll and pitch keep priority); then the collective is shifted into range.
    Returns (collective_shifted, yaw_scaled) for per-channel anti-windup.
    """
    k, arm, kpsi, sat = cc[CC_K], cc[CC_L], cc[CC_KPSI], cc[CC_SAT]
    quarter = 0.25 * u_z / k
    d12 = 0.5 * tau_theta / (k * arm)
    d34 = 0.5 * tau_phi / (k * arm)
    yaw = 0.25 * tau_psi / (k * kpsi)
    base = (d12, -d12, d34, -d34)  # a tuple: no array to allocate per control update
    for i in range(4):
        pwm_out[i] = base[i] + (yaw if i < 2 else -yaw)
    high, low = _spread(pwm_out)
    yaw_scaled = False
    if high - low > sat:
        yaw_scaled = True
        b_high, b_low = _spread(base)
        # Bisect the largest yaw fraction whose spread still fits (the spread is monotone in it).
        lo_f, hi_f = 0.0, 1.0
        if b_high - b_low < sat:
            for _ in range(30):
                mid = 0.5 * (lo_f + hi_f)
                for i in range(4):
                    pwm_out[i] = base[i] + mid * (yaw if i < 2 else -yaw)
                high, low = _spread(pwm_out)
                if high - low > sat:
                    hi_f = mid
                else:
                    lo_f = mid
        for i in range(4):
            pwm_out[i] = base[i] + lo_f * (yaw if i < 2 else -yaw)
        high, low = _spread(pwm_out)
    shift = quarter
    if high + shift > sat:
        shift = sat - high
    elif low + shift < 0.0:
        shift = -low
    for i in range(4):
        pwm_out[i] = min(max(pwm_out[i] + shift, 0.0), sat)
    return shift != quarter, yaw_scaled


@compiled
def _lagged_virtual(mem, cc):
    """Virtual inputs (U_z, tau_theta, tau_phi, tau_psi) of the internal motor-lag estimate."""
    k, arm, kpsi = cc[CC_K], cc[CC_L], cc[CC_KPSI]
    m1, m2, m3, m4 = mem[MEM_MOTOR], mem[MEM_MOTOR + 1], mem[MEM_MOTOR + 2], mem[MEM_MOTOR + 3]
    return (
        k * (m1 + m2 + m3 + m4),
        k * arm * (m1 - m2),
        k * arm * (m3 - m4),
        k * kpsi * (m1 + m2 - m3 - m4),
    )


@compiled
def _reference(sp, mem, cc, dt_s, ref):
    """Reference position, velocity, acceleration (9,) into `ref` for the position law.

    A position-only setpoint (SP_SMOOTH) is approached through a critically damped second-order
    model with speed and acceleration limits, so that a step becomes a smooth move that the LQR
    can follow with feed-forward (no integrator windup, no overshoot). Setpoints that carry their
    own velocity (a streamed trajectory) or integrate one (velocity, land) are used as they are.
    """
    if sp[SP_INTEGRATE] != 0.0:
        sp[SP_X] += sp[SP_VX] * dt_s
        sp[SP_Y] += sp[SP_VY] * dt_s
        sp[SP_Z] = max(sp[SP_Z] + sp[SP_VZ] * dt_s, sp[SP_Z_FLOOR])
    if sp[SP_SMOOTH] == 0.0:
        for i in range(3):
            ref[i] = sp[SP_X + i]
            ref[3 + i] = sp[SP_VX + i]
            ref[6 + i] = sp[SP_AX + i]
            mem[MEM_REF + i] = ref[i]
            mem[MEM_REF + 3 + i] = ref[3 + i]
        return
    w = cc[CC_SMOOTH_OMEGA]
    acc = np.empty(3)
    for i in range(3):
        acc[i] = w * w * (sp[SP_X + i] - mem[MEM_REF + i]) - 2.0 * w * mem[MEM_REF + 3 + i]
    _limit_xy_z(acc, cc[CC_SMOOTH_ACCEL], cc[CC_SMOOTH_ACCEL])
    vel = np.empty(3)
    for i in range(3):
        vel[i] = mem[MEM_REF + 3 + i] + acc[i] * dt_s
    _limit_xy_z(vel, cc[CC_SMOOTH_SPEED_XY], cc[CC_SMOOTH_SPEED_Z])
    for i in range(3):
        acc[i] = (vel[i] - mem[MEM_REF + 3 + i]) / dt_s  # what the limits let through
        mem[MEM_REF + i] += vel[i] * dt_s
        mem[MEM_REF + 3 + i] = vel[i]
        ref[i] = mem[MEM_REF + i]
        ref[3 + i] = vel[i]
        ref[6 + i] = acc[i]


@compiled
def _limit_xy_z(vec, limit_xy, limit_z):
    norm = math.sqrt(vec[0] * vec[0] + vec[1] * vec[1])
    if norm > limit_xy:
        vec[0] *= limit_xy / norm
        vec[1] *= limit_xy / norm
    vec[2] = _clip(vec[2], limit_z)


@compiled
def _position_law(meas, sp, mem, cc, k_pos, dt_s, on_ground, integrate, integrate_yaw):
    """Position-mode LQR: returns (U_z, tau_theta, tau_phi, tau_psi).

    On the ground only height is controlled (the ground holds it level and in place): the
    horizontal reference waits at the vehicle until it lifts off, so it climbs off vertically.
    """
    m, g = cc[CC_M], cc[CC_G]
    phi, theta, psi = meas[6], meas[7], meas[8]
    tilt_cos = max(math.cos(phi) * math.cos(theta), 0.5)
    if on_ground:
        for i in range(2):
            mem[MEM_REF + i] = meas[i]
            mem[MEM_REF + 3 + i] = 0.0
    ref = np.empty(9)
    _reference(sp, mem, cc, dt_s, ref)
    if on_ground:
        for i in range(2):
            ref[i], ref[3 + i], ref[6 + i] = meas[i], meas[3 + i], 0.0
    cpsi, spsi = math.cos(psi), math.sin(psi)
    # World errors, bounded so that a far setpoint is approached rather than stepped to;
    # integrators stop while an error is clipped (no windup on a long approach).
    ex = meas[0] - ref[0]
    ey = meas[1] - ref[1]
    norm = math.sqrt(ex * ex + ey * ey)
    integrate_xy = integrate
    if norm > cc[CC_MAX_POS_ERR_XY]:
        ex *= cc[CC_MAX_POS_ERR_XY] / norm
        ey *= cc[CC_MAX_POS_ERR_XY] / norm
        integrate_xy = False
    ez = meas[2] - ref[2]
    integrate_z = integrate and abs(ez) <= cc[CC_MAX_POS_ERR_Z]
    ez = _clip(ez, cc[CC_MAX_POS_ERR_Z])
    evx = _clip(meas[3] - ref[3], cc[CC_MAX_VEL_ERR])
    evy = _clip(meas[4] - ref[4], cc[CC_MAX_VEL_ERR])
    evz = _clip(meas[5] - ref[5], cc[CC_MAX_VEL_ERR])
    epsi = wrap_angle(psi - sp[SP_PSI])
    if integrate_xy:
        mem[MEM_IX] = _clip(mem[MEM_IX] + ex * dt_s, cc[CC_MAX_INT_XY])
        mem[MEM_IY] = _clip(mem[MEM_IY] + ey * dt_s, cc[CC_MAX_INT_XY])
    if integrate_z:
        mem[MEM_IZ] = _clip(mem[MEM_IZ] + ez * dt_s, cc[CC_MAX_INT_Z])
    if integrate_yaw:
        mem[MEM_IPSI] = _clip(mem[MEM_IPSI] + epsi * dt_s, cc[CC_MAX_INT_PSI])
    # The linear model holds in the heading frame: rotate horizontal quantities by -psi.
    ax_h = cpsi * ref[6] + spsi * ref[7]
    ay_h = -spsi * ref[6] + cpsi * ref[7]
    # Flatness feed-forward (eqs 3-5): theta = ax / g, phi = -ay / g, dU_z = m az.
    theta_ff = _clip(ax_h / g, cc[CC_MAX_TILT])
    phi_ff = _clip(-ay_h / g, cc[CC_MAX_TILT])
    duz_ff = m * ref[8]
    uz_lag, tth_lag, tph_lag, tps_lag = _lagged_virtual(mem, cc)
    e = np.empty(N_POS)
    e[0] = cpsi * ex + spsi * ey
    e[1] = -spsi * ex + cpsi * ey
    e[2] = ez
    e[3] = cpsi * evx + spsi * evy
    e[4] = -spsi * evx + cpsi * evy
    e[5] = evz
    e[6] = phi - phi_ff
    e[7] = theta - theta_ff
    e[8] = epsi
    e[9], e[10], e[11] = meas[9], meas[10], meas[11]
    e[12] = uz_lag * tilt_cos - m * g - duz_ff
    e[13], e[14], e[15] = tth_lag, tph_lag, tps_lag
    e[16] = cpsi * mem[MEM_IX] + spsi * mem[MEM_IY]
    e[17] = -spsi * mem[MEM_IX] + cpsi * mem[MEM_IY]
    e[18] = mem[MEM_IZ]
    e[19] = mem[MEM_IPSI]
    v0, v1, v2, v3 = (_gain_row(k_pos, 0, e), _gain_row(k_pos, 1, e), _gain_row(k_pos, 2, e),
                      _gain_row(k_pos, 3, e))  # fmt: skip
    return (m * g + duz_ff + v0) / tilt_cos, v1, v2, v3


@compiled
def _attitude_law(meas, sp, mem, cc, k_att, dt_s, integrate, integrate_yaw):
    """Attitude-mode LQR: returns (U_z, tau_theta, tau_phi, tau_psi); U_z is the setpoint's."""
    ephi = meas[6] - sp[SP_PHI]
    etheta = meas[7] - sp[SP_THETA]
    epsi = wrap_angle(meas[8] - sp[SP_PSI])
    if integrate:
        lim = cc[CC_MAX_INT_ATT]
        mem[MEM_IPHI_ATT] = _clip(mem[MEM_IPHI_ATT] + ephi * dt_s, lim)
        mem[MEM_ITHETA_ATT] = _clip(mem[MEM_ITHETA_ATT] + etheta * dt_s, lim)
    if integrate_yaw:
        mem[MEM_IPSI_ATT] = _clip(mem[MEM_IPSI_ATT] + epsi * dt_s, cc[CC_MAX_INT_PSI])
    _, tth_lag, tph_lag, tps_lag = _lagged_virtual(mem, cc)
    e = np.empty(N_ATT)
    e[0], e[1], e[2] = ephi, etheta, epsi
    e[3], e[4], e[5] = meas[9], meas[10], meas[11]
    e[6], e[7], e[8] = tth_lag, tph_lag, tps_lag
    e[9], e[10], e[11] = mem[MEM_IPHI_ATT], mem[MEM_ITHETA_ATT], mem[MEM_IPSI_ATT]
    return sp[SP_THRUST], _gain_row(k_att, 0, e), _gain_row(k_att, 1, e), _gain_row(k_att, 2, e)


@compiled
def _gain_row(gain, i, e):
    """Row i of -gain @ e, summed left to right (no array allocated for the product)."""
    acc = 0.0
    for j in range(gain.shape[1]):
        acc -= gain[i, j] * e[j]
    return acc


@compiled
def control_step(meas, sp, mem, mode, on_ground, k_pos, k_att, cc, dt_s, pwm_out):
    """One control update.

    meas: measured x, y, z, vx, vy, vz, phi, theta, psi, p, q, r (12,), paper frame.
    sp: setpoint (N_SETPOINT,), updated in place when it integrates a velocity.
    mem: controller memory (N_MEMORY,), updated in place (integrators, reference, motor lag).
    on_ground: integrators are frozen while the vehicle rests on the ground.
    Writes the four PWM commands into pwm_out (4,), held for dt_s seconds.
    """
    if mode <= MODE_IDLE or mode == MODE_DIRECT:  # no feedback
        for i in range(4):
            if mode == MODE_DIRECT:
                pwm_out[i] = min(max(sp[SP_MOTOR + i], 0.0), cc[CC_SAT])
            else:
                pwm_out[i] = 0.0 if mode == MODE_OFF else cc[CC_IDLE]
        for i in range(MEM_MOTOR):
            mem[i] = 0.0
        mem[MEM_SAT_BASE] = 0.0
        mem[MEM_SAT_YAW] = 0.0
    else:
        integrate = mem[MEM_SAT_BASE] == 0.0 and not on_ground
        integrate_yaw = mem[MEM_SAT_YAW] == 0.0 and not on_ground
        if mode == MODE_POSITION:
            u_z, tau_theta, tau_phi, tau_psi = _position_law(
                meas, sp, mem, cc, k_pos, dt_s, on_ground, integrate, integrate_yaw
            )
        else:
            u_z, tau_theta, tau_phi, tau_psi = _attitude_law(
                meas, sp, mem, cc, k_att, dt_s, integrate, integrate_yaw
            )
        base_limited, yaw_limited = mix(u_z, tau_theta, tau_phi, tau_psi, cc, pwm_out)
        mem[MEM_SAT_BASE] = 1.0 if base_limited else 0.0
        mem[MEM_SAT_YAW] = 1.0 if yaw_limited else 0.0
    # Internal copy of the motor lag, exact for a command held over dt_s.
    decay = math.exp(-cc[CC_OMEGA] * dt_s)
    for i in range(4):
        mem[MEM_MOTOR + i] = pwm_out[i] + (mem[MEM_MOTOR + i] - pwm_out[i]) * decay
