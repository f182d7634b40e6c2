"""What the plant loop (sitl/plant/lockstep.py) adds in moving air and for the generic X plant.

The wind (mean, Dryden turbulence, gusts) and the IMU vibration, advanced every physics step
from their own noise buffer, and the generic plant's command path. The loop switches them on
with `AF_AIR_ON` (the generic plant, or any wind); the Qball in still air runs without them,
and its drag (sitl/plant/dynamics.py) is on exactly when they are.

The controller (sitl/plant/control_law.py) always commands the Qball-form mixer of the
VehicleParams it was designed on. On the generic plant those are `onboard_params`: the plant's
mass and inertias, thrust_gain_n = a rotor's full thrust (so its "PWM" is a fraction of full
thrust), the motor lag as its bandwidth. Its four commands are turned back into the wrench
they stand for (exact, the mixer is linear), which is then allocated to the plant's rotors and
mapped through the inverse thrust curve to ESC throttle.
"""

from __future__ import annotations

import math

import numpy as np

from qball_gcs.core.model import IMOTOR, IPSI, IVX, IZ, N_STATE
from qball_gcs.core.params import EscMapping, VehicleParams
from qball_gcs.shared.compiled import compiled
from sitl.plant import control_law, controller, generic_x, vibration, wind
from sitl.plant.control_law import (
    CC_K,
    CC_KPSI,
    CC_L,
    MEM_IPSI,
    MEM_IPSI_ATT,
    MODE_DIRECT,
    MODE_OFF,
    SP_MOTOR,
    SP_PSI,
    control_step,
)
from sitl.plant.dynamics import PLANT_GENERIC_X, PLANT_QBALL

N_AIR_NOISE = 3 + vibration.N_AXES  # standard normals per physics step: turbulence, vibration

# Air work vector layout (mutable), shape (N_AIR,).
A_TURB = 0
A_VIB = A_TURB + wind.N_TURB_STATE
A_WIND = A_VIB + vibration.N_VIB_STATE  # wind now, paper world frame [m/s] (3)
A_VIB_OUT = A_WIND + 3  # vibration now: accel x, y, z [m/s^2], gyro x, y, z [rad/s], FLU
A_CMD = A_VIB_OUT + vibration.N_AXES  # what the plant's motors are commanded (4)
A_NOISE_ROW = A_CMD + 4  # next unused row of the air noise buffer
A_YAW_REF = A_NOISE_ROW + 1  # generic plant: the rate-limited heading the controller tracks
N_AIR = A_YAW_REF + 1

# Air fixed vector layout, shape (N_AIR_FIXED,).
AF_PLANT = 0  # sitl.plant.dynamics.PLANT_*
AF_AIR_ON = 1  # 1.0: wind, vibration and the Qball's drag are computed (the generic plant, wind)
AF_MEAN = 2  # mean wind, paper world frame (3)
AF_W20 = 5
AF_MIN_AIRSPEED = 6
AF_QBALL_DRAG = 7  # xy, z
AF_VIB_ON = 9
AF_YAW_RATE = 10  # generic plant: largest heading rate of the setpoint [rad/s]
AF_GX = 11
AF_GUSTS = AF_GX + generic_x.N_CONSTS
AF_VIB = AF_GUSTS + 5 * wind.MAX_GUSTS
N_AIR_FIXED = AF_VIB + 3 * vibration.N_AXES


def onboard_params(spec) -> VehicleParams:
    """The generic plant as the onboard controller's Qball-form design sees it (linearised).

    The arm length makes the Qball mixer's per-rotor share of a roll or pitch torque equal to
    the plant's (sqrt(2) times the arm on an X, the arm on a +), so that both saturate alike.
    """
    arm = spec.arm_length_m * (math.sqrt(2.0) if spec.frame == "x" else 1.0)
    return VehicleParams(
        mass_kg=spec.mass_kg,
        gravity_m_s2=spec.gravity_m_s2,
        arm_length_m=arm,
        thrust_gain_n=spec.max_rotor_thrust_n,
        yaw_gain_m=spec.yaw_torque_per_thrust_m,
        inertia_pitch_kg_m2=spec.inertia_pitch_kg_m2,
        inertia_roll_kg_m2=spec.inertia_roll_kg_m2,
        inertia_yaw_kg_m2=spec.inertia_yaw_kg_m2,
        motor_bandwidth_rad_s=1.0 / spec.motor_time_constant_s,
        pwm_saturation=1.0,
        esc=EscMapping(pwm_us_at_zero=spec.pwm_us_min, pwm_us_at_saturation=spec.pwm_us_max),
    )


def onboard_weights(spec) -> controller.LqrWeights:
    """LQR weights for the generic plant: the Qball's, but a yaw effort of about 3 N of rotor
    thrust difference (its yaw torque per thrust is 250 times smaller than the Qball's)."""
    return controller.LqrWeights(yaw_torque_n_m=3.0 * spec.yaw_torque_per_thrust_m)


def pack_air_fixed(plant, dt_s: float) -> np.ndarray:
    """The fixed air vector for a PlantSpec at a physics step of dt_s."""
    fixed = np.zeros(N_AIR_FIXED)
    spec, air = plant.generic_x, plant.wind
    generic = plant.model == "generic_x"
    fixed[AF_PLANT] = PLANT_GENERIC_X if generic else PLANT_QBALL
    fixed[AF_AIR_ON] = 1.0 if generic or air.enabled else 0.0
    north, west = wind.toward_unit_paper(air.from_deg)
    fixed[AF_MEAN : AF_MEAN + 3] = air.speed_m_s * north, air.speed_m_s * west, 0.0
    fixed[AF_W20] = air.turbulence_w20_m_s
    fixed[AF_MIN_AIRSPEED] = air.min_airspeed_m_s
    fixed[AF_QBALL_DRAG : AF_QBALL_DRAG + 2] = plant.qball.drag_xy_n_s_m, plant.qball.drag_z_n_s_m
    fixed[AF_GX:AF_GUSTS] = generic_x.pack_constants(spec)
    fixed[AF_GUSTS:AF_VIB] = wind.pack_gusts(air.gust_rows()).ravel()
    if plant.model == "generic_x":
        fixed[AF_YAW_RATE] = math.radians(spec.yaw_rate_max_deg_s)
        vib = (spec.vibration_accel_m_s2, spec.vibration_gyro_rad_s)
        fixed[AF_VIB_ON] = 1.0 if max(vib) > 0 else 0.0
        fixed[AF_VIB:] = vibration.pack(
            spec.vibration_hz, spec.vibration_bandwidth_hz, *vib, dt_s
        ).ravel()
    return fixed


@compiled
def wrench_of_virtual(pwm, cc):
    """(U_z, tau_x, tau_y, tau_z) that the Qball-form mixer's four commands stand for."""
    k, arm, kpsi = cc[CC_K], cc[CC_L], cc[CC_KPSI]
    return (
        k * (pwm[0] + pwm[1] + pwm[2] + pwm[3]),
        k * arm * (pwm[2] - pwm[3]),  # tau_phi, about body x
        k * arm * (pwm[0] - pwm[1]),  # tau_theta, about body y
        k * kpsi * (pwm[0] + pwm[1] - pwm[2] - pwm[3]),
    )


def virtual_of_rotor_speeds(speeds, gconsts, cc) -> np.ndarray:
    """The controller's four mixer commands (Qball form) that stand for these rotor speeds."""
    thrusts = np.array([generic_x.rotor_thrust(float(n), gconsts) for n in speeds])
    alloc = gconsts[generic_x.G_ALLOC :].reshape((4, 4))
    u_z, tau_x, tau_y, tau_z = np.linalg.solve(alloc, thrusts)
    k, arm, kpsi = cc[CC_K], cc[CC_L], cc[CC_KPSI]
    collective, yaw = u_z / (4.0 * k), tau_z / (4.0 * k * kpsi)
    pitch, roll = tau_y / (2.0 * k * arm), tau_x / (2.0 * k * arm)
    return np.array(
        [collective + pitch + yaw, collective - pitch + yaw, collective + roll - yaw,
         collective - roll - yaw]
    )  # fmt: skip


def hover_state(spec, x_m=0.0, y_m=0.0, z_m=0.0, psi_rad=0.0) -> np.ndarray:
    """The generic plant at rest in the air, every rotor at its hover speed."""
    state = np.zeros(N_STATE)
    state[0], state[1], state[2], state[IPSI] = x_m, y_m, z_m, psi_rad
    state[IMOTOR:] = generic_x.hover_command(spec)
    return state


@compiled
def _update_wind(air, air_fixed, noise_row, state, t_s, dt_s, wind_now):
    """Mean + turbulence (in the mean wind's axes) + gusts, into air[A_WIND] and wind_now."""
    mean = air_fixed[AF_MEAN : AF_MEAN + 3]
    for i in range(3):
        wind_now[i] = mean[i]
    w20 = air_fixed[AF_W20]
    if w20 > 0.0:
        speed = math.sqrt(mean[0] * mean[0] + mean[1] * mean[1])
        ux, uy = (mean[0] / speed, mean[1] / speed) if speed > 0.0 else (1.0, 0.0)
        airspeed = 0.0
        for i in range(3):
            airspeed += (state[IVX + i] - mean[i]) ** 2
        turb = np.empty(3)
        wind.turbulence_step(
            air[A_TURB : A_TURB + wind.N_TURB_STATE],
            noise_row[0:3],
            state[IZ],
            math.sqrt(airspeed),
            w20,
            air_fixed[AF_MIN_AIRSPEED],
            dt_s,
            turb,
        )
        # u along the mean wind, v to its right (paper frame: y is left), w up.
        wind_now[0] += turb[0] * ux + turb[1] * uy
        wind_now[1] += turb[0] * uy - turb[1] * ux
        wind_now[2] += turb[2]
    for g in range(wind.MAX_GUSTS):
        row = AF_GUSTS + 5 * g
        if air_fixed[row + 1] > 0.0:
            speed = wind.gust_speed(t_s, air_fixed[row], air_fixed[row + 1], air_fixed[row + 2])
            wind_now[0] += speed * air_fixed[row + 3]
            wind_now[1] += speed * air_fixed[row + 4]
    for i in range(3):
        air[A_WIND + i] = wind_now[i]


@compiled
def _slew_heading(air, sp, meas_psi, on_ground, max_step_rad):
    """Move the tracked heading towards the setpoint's by at most max_step_rad; returns the
    setpoint's own heading (put back after the control step).

    A heading step is a yaw-torque step; this plant's yaw torque per thrust is small, so a
    step saturates every motor. Autopilots rate-limit heading setpoints for the same reason
    (PX4 MPC_YAWRAUTO_MAX). On the ground the tracked heading follows the vehicle's.
    """
    target = sp[SP_PSI]
    if on_ground:
        air[A_YAW_REF] = meas_psi
    gap = control_law.wrap_angle(target - air[A_YAW_REF])
    air[A_YAW_REF] = control_law.wrap_angle(
        air[A_YAW_REF] + min(max(gap, -max_step_rad), max_step_rad)
    )
    sp[SP_PSI] = air[A_YAW_REF]
    return target


@compiled
def air_step(air, air_fixed, noise_row, state, t_s, dt_s, wind_now):
    """One physics step of the air: the wind now into air[A_WIND] and `wind_now` (3,), and the
    vibration (if on) into air[A_VIB_OUT]; `noise_row` (N_AIR_NOISE,) standard normals."""
    _update_wind(air, air_fixed, noise_row, state, t_s, dt_s, wind_now)
    if air_fixed[AF_VIB_ON] != 0.0:
        vibration.vibration_step(
            air[A_VIB : A_VIB + vibration.N_VIB_STATE],
            air_fixed[AF_VIB:N_AIR_FIXED].reshape((vibration.N_AXES, 3)),
            noise_row[3:N_AIR_NOISE],
            air[A_VIB_OUT : A_VIB_OUT + vibration.N_AXES],
        )


@compiled
def generic_control(meas, sp, mem, mode, on_ground, k_pos, k_att, cc, dt_s, max_turn_rad,
                    pwm_cmd, air, air_fixed, cmd):  # fmt: skip
    """The generic plant's control update of period `dt_s`: control_step on the heading slewed
    by at most `max_turn_rad`, then its Qball-form commands `pwm_cmd` turned into the plant's
    rotor throttles `cmd` (4,)."""
    target_psi = _slew_heading(air, sp, meas[IPSI], on_ground, max_turn_rad)
    slewing = sp[SP_PSI] != target_psi
    held = (mem[MEM_IPSI], mem[MEM_IPSI_ATT])
    control_step(meas, sp, mem, mode, on_ground, k_pos, k_att, cc, dt_s, pwm_cmd)
    sp[SP_PSI] = target_psi
    if slewing:  # the lag behind a moving heading is no offset to integrate away
        mem[MEM_IPSI], mem[MEM_IPSI_ATT] = held
    if mode == MODE_DIRECT:  # open loop: the throttles as given, in output order
        for i in range(4):
            cmd[i] = min(max(sp[SP_MOTOR + i], 0.0), 1.0)
    elif mode == MODE_OFF:
        for i in range(4):
            cmd[i] = 0.0
    else:
        u_z, tau_x, tau_y, tau_z = wrench_of_virtual(pwm_cmd, cc)
        generic_x.allocate(u_z, tau_x, tau_y, tau_z, air_fixed[AF_GX:AF_GUSTS], cmd)
