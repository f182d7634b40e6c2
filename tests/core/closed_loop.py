"""Closed-loop simulation for the estimator tests: plant, a small hover controller, sensors.

The plant is the shared model integrated finer than the filter does (4 RK4 steps per control
period), with random force and torque disturbances and seeded sensor noise; the commands come
from a cascaded PID hover controller that knows nothing of faults, as on the real vehicle.
Samples are produced in the order a telemetry stream would deliver them, each stamped with
vehicle time, in the paper frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qball_gcs.core import model
from qball_gcs.core.params import VehicleParams


def flyable_vehicle(params: VehicleParams) -> VehicleParams:
    """The preset with a thrust-to-yaw ratio of a real rotor and head-room to hover with w = 0.6.

    The preset's yaw_gain_m = 4 m turns a 40 % loss on one rotor into a yaw torque of 5.5 N m
    (137 rad/s^2); the SITL's LQR rides that out, this small test PID would not. 4 / K m is the
    reading of Quanser's "Kpsi = 4 N m" as torque per unit PWM. pwm_saturation 0.1 leaves room
    for the healthy-hover PWM / 0.4 that a 60 % loss needs.
    """
    return params.model_copy(
        update={"yaw_gain_m": 4.0 / params.thrust_gain_n, "pwm_saturation": 0.1}
    )


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the simulated sensors, paper frame."""

    position_m: float = 1e-3
    attitude_rad: float = 3e-3
    gyro_rad_s: float = 5e-3
    accel_m_s2: float = 3e-2


@dataclass(frozen=True)
class Disturbance:
    """White-noise densities of the force and torque disturbances (per unit mass / inertia)."""

    accel_m2_s3: float = 1e-4
    ang_accel_rad2_s3: float = 1e-3


@dataclass(frozen=True)
class Scenario:
    duration_s: float = 10.0
    control_hz: float = 100.0
    position_every: int = 1  # position sample every n control periods
    pwm_every: int = 1  # PWM (SERVO_OUTPUT_RAW) sample every n control periods
    fault_rotor: int | None = None  # 1..4
    fault_w: float = 0.0
    fault_t_s: float = 5.0
    hover_z_m: float = 1.0
    waypoints: tuple[tuple[float, float, float, float], ...] = ()  # (t_s, x, y, z) setpoint steps
    seed: int = 0
    noise: SensorNoise = field(default_factory=SensorNoise)
    disturbance: Disturbance = field(default_factory=Disturbance)
    with_accel: bool = True


class HoverPid:
    """Cascaded PID: position -> attitude set-point -> torques -> per-rotor PWM (paper mixer)."""

    def __init__(self, params: VehicleParams, dt_s: float):
        self.p, self.dt = params, dt_s
        self.integral = np.zeros(6)  # x, y, z, psi, theta, phi

    def __call__(self, meas: np.ndarray, target_xyz: np.ndarray) -> np.ndarray:
        """`meas`: a 12-vector (pos, vel, euler, rates) as the onboard estimator sees it."""
        p = self.p
        pos, vel, (phi, theta, psi), (rp, rq, rr) = meas[0:3], meas[3:6], meas[6:9], meas[9:12]
        err = target_xyz - pos
        self.integral[:3] += err * self.dt
        self.integral[3] += -psi * self.dt
        acc = np.array([2.25, 2.25, 6.0]) * err - np.array([2.7, 2.7, 4.5]) * vel
        acc += np.array([0.4, 0.4, 2.0]) * self.integral[:3]
        acc[:2] = np.clip(acc[:2], -3.0, 3.0)
        theta_ref, phi_ref = acc[0] / p.gravity_m_s2, -acc[1] / p.gravity_m_s2
        thrust = p.mass_kg * (p.gravity_m_s2 + acc[2]) / (np.cos(phi) * np.cos(theta))
        # attitude PID, integral to hold the torque a lost rotor no longer gives
        self.integral[4] += (theta_ref - theta) * self.dt
        self.integral[5] += (phi_ref - phi) * self.dt
        kp, kd, ki = 100.0, 16.0, 100.0
        tau_theta = p.inertia_pitch_kg_m2 * (
            kp * (theta_ref - theta) - kd * rq + ki * self.integral[4]
        )
        tau_phi = p.inertia_roll_kg_m2 * (kp * (phi_ref - phi) - kd * rp + ki * self.integral[5])
        tau_psi = p.inertia_yaw_kg_m2 * (kp * -psi - kd * rr + ki * self.integral[3])
        arm, kpsi = p.arm_length_m, p.yaw_gain_m
        forces = np.array(
            [
                thrust / 4 + tau_theta / (2 * arm) + tau_psi / (4 * kpsi),
                thrust / 4 - tau_theta / (2 * arm) + tau_psi / (4 * kpsi),
                thrust / 4 + tau_phi / (2 * arm) - tau_psi / (4 * kpsi),
                thrust / 4 - tau_phi / (2 * arm) - tau_psi / (4 * kpsi),
            ]
        )
        return np.clip(forces / p.thrust_gain_n, 0.0, p.pwm_saturation)


@dataclass(frozen=True)
class Sample:
    kind: str  # "pwm", "position", "attitude", "imu"
    t_s: float
    values: np.ndarray
    extra: np.ndarray | None = None  # specific force for "imu"


@dataclass
class Run:
    """Everything a test needs: the sample stream and the truth at each control tick."""

    samples: list[Sample]
    t_s: np.ndarray
    truth: np.ndarray  # (n, 16) model state at t_s
    loss: np.ndarray  # (n, 4) true w at t_s


def simulate(params: VehicleParams, sc: Scenario) -> Run:
    rng = np.random.default_rng(sc.seed)
    consts = model.model_constants(params)
    dt = 1.0 / sc.control_hz
    n_ticks = int(round(sc.duration_s * sc.control_hz))
    state = model.hover_state(params, z_m=sc.hover_z_m)
    target = np.array([0.0, 0.0, sc.hover_z_m])
    controller = HoverPid(params, dt)
    noise, dist = sc.noise, sc.disturbance
    samples, times, truth, losses = [], [], [], []
    for k in range(n_ticks + 1):
        t = k * dt
        loss = np.zeros(4)
        if sc.fault_rotor is not None and t >= sc.fault_t_s - 1e-9:
            loss[sc.fault_rotor - 1] = sc.fault_w
        for t_wp, *xyz in sc.waypoints:
            if t >= t_wp:
                target = np.array(xyz)
        times.append(t)
        truth.append(state.copy())
        losses.append(loss)
        pos = state[0:3] + rng.normal(0, noise.position_m, 3)
        att = state[6:9] + rng.normal(0, noise.attitude_rad, 3)
        gyro = state[9:12] + rng.normal(0, noise.gyro_rad_s, 3)
        f_z = params.thrust_gain_n * np.sum((1 - loss) * state[12:16]) / params.mass_kg
        accel = np.array([0.0, 0.0, f_z]) + rng.normal(0, noise.accel_m_s2, 3)
        if k % sc.position_every == 0:
            samples.append(Sample("position", t, pos))
        samples.append(Sample("attitude", t, att))
        samples.append(Sample("imu", t, gyro, accel if sc.with_accel else None))
        vel = state[3:6] + rng.normal(0, 0.01, 3)
        pwm = controller(np.concatenate([pos, vel, att, gyro]), target)
        if k % sc.pwm_every == 0:
            samples.append(Sample("pwm", t, pwm))
        # plant: one control period, finer integration, then the disturbance impulses
        state = model.integrate(state, pwm, loss, consts, dt / 4, 4)
        state[3:6] += rng.normal(0, np.sqrt(dist.accel_m2_s3 * dt), 3)
        state[9:12] += rng.normal(0, np.sqrt(dist.ang_accel_rad2_s3 * dt), 3)
    return Run(samples, np.array(times), np.array(truth), np.array(losses))


def feed(estimator, sample: Sample) -> bool:
    """Hand one sample to the estimator through the matching entry point."""
    if sample.kind == "pwm":
        return estimator.input_pwm(sample.t_s, sample.values)
    if sample.kind == "position":
        return estimator.update_position(sample.t_s, sample.values)
    if sample.kind == "attitude":
        return estimator.update_attitude(sample.t_s, sample.values)
    return estimator.update_imu(sample.t_s, sample.values, sample.extra)
