"""Predict + update cycles per second of the rotor-loss UKF, against what a user would write.

All filters are filterpy's UnscentedKalmanFilter with Merwe scaled sigma points over the same
20-state model (16 model states + w1..w4, 41 sigma points), one 10 ms predict and one attitude
update per cycle, on one core. They differ only in how the sigma points go through the model:

  numpy f(x)       the model written with numpy arrays, called by filterpy per sigma point
                   (the plain alternative the ratio is taken against)
  python f(x)      the shared model's own code uncompiled (its RK4 step and derivative as the
                   Python functions numba compiles), per sigma point
  numba f(x)       the shared model compiled, still called by filterpy per sigma point
  qball_gcs        RotorLossEstimator: all sigma points in one compiled call, vectorised
                   sigma-point construction and cross-covariance

Rates are cycles per second of this process's CPU time (summed over its threads, so a
rate per core, and fair on a machine shared with other work).
Run: python benchmarks/ukf_rate.py [CPU seconds per variant]
"""

from __future__ import annotations

import sys
import time

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from qball_gcs.config.vehicle import load_vehicle_config
from qball_gcs.core import model
from qball_gcs.core.ukf import RotorLossEstimator, UkfTuning
from qball_gcs.shared.rk4 import rk4_stepper

DT_S = 0.01


def numpy_derivative(x, pwm, loss, p):
    """The model of qball_gcs.core.model in numpy: rotation matrix, mixer matrix, vector ops."""
    phi, theta, psi = x[6:9]
    rates = x[9:12]
    cf, sf, ct, st, cp, sp = (
        np.cos(phi),
        np.sin(phi),
        np.cos(theta),
        np.sin(theta),
        np.cos(psi),
        np.sin(psi),
    )
    rot = np.array(
        [
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ]
    )
    forces = p["k"] * (1.0 - loss) * x[12:16]
    mixer = np.array(
        [
            [1, 1, 1, 1],
            [0, 0, p["l"], -p["l"]],
            [p["l"], -p["l"], 0, 0],
            [p["kpsi"]] * 2 + [-p["kpsi"]] * 2,
        ]
    )
    u_z, tau_phi, tau_theta, tau_psi = mixer @ forces
    acc = rot @ np.array([0.0, 0.0, u_z]) / p["m"] - np.array([0.0, 0.0, p["g"]])
    euler_rate = (
        np.array([[1, sf * st / ct, cf * st / ct], [0, cf, -sf], [0, sf / ct, cf / ct]]) @ rates
    )
    inertia = p["inertia"]
    torque = np.array([tau_phi, tau_theta, tau_psi])
    ang_acc = np.linalg.solve(np.diag(inertia), torque - np.cross(rates, inertia * rates))
    motor = p["omega"] * (np.clip(pwm, 0.0, p["sat"]) - x[12:16])
    return np.concatenate([x[3:6], acc, euler_rate, ang_acc, motor])


def make_fx_numpy(params):
    p = dict(
        m=params.mass_kg,
        g=params.gravity_m_s2,
        l=params.arm_length_m,
        k=params.thrust_gain_n,
        kpsi=params.yaw_gain_m,
        inertia=np.array(
            [params.inertia_roll_kg_m2, params.inertia_pitch_kg_m2, params.inertia_yaw_kg_m2]
        ),
        omega=params.motor_bandwidth_rad_s,
        sat=params.pwm_saturation,
    )

    def fx(x, dt, pwm):
        state, loss = x[:16], x[16:]
        k1 = numpy_derivative(state, pwm, loss, p)
        k2 = numpy_derivative(state + 0.5 * dt * k1, pwm, loss, p)
        k3 = numpy_derivative(state + 0.5 * dt * k2, pwm, loss, p)
        k4 = numpy_derivative(state + dt * k3, pwm, loss, p)
        return np.concatenate([state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), loss])

    return fx


def python_rk4_step(state, pwm, loss, consts, dt_s):
    """model.rk4_step as plain Python: the shared RK4 and the model's derivative, uncompiled."""
    out = state.copy()
    _PYTHON_STEP(out, dt_s, np.empty(16), np.empty((4, 16)), (pwm, loss, consts))
    return out


def _python_derivative(state, inputs, out):
    pwm, loss, consts = inputs
    model.state_derivative_into.py_func(state, pwm, loss, consts, out)


_PYTHON_STEP = rk4_stepper(_python_derivative, 16).py_func


def make_fx_model(params, step):
    consts = model.model_constants(params)

    def fx(x, dt, pwm):
        return np.concatenate([step(x[:16], pwm, x[16:], consts, dt), x[16:]])

    return fx


def stock_filter(params, fx, tuning):
    points = MerweScaledSigmaPoints(20, alpha=tuning.alpha, beta=tuning.beta, kappa=tuning.kappa)
    f = UnscentedKalmanFilter(20, 3, DT_S, hx=lambda s: s[6:9], fx=fx, points=points)
    f.x = np.concatenate([model.hover_state(params, z_m=1.0), np.zeros(4)])
    f.P = np.diag(tuning.initial_std() ** 2)
    f.Q = np.diag(tuning.process_density() * DT_S)
    f.R = np.eye(3) * tuning.r_attitude_rad**2
    pwm = np.full(4, params.hover_pwm)

    def cycle(k, z):
        f.predict(pwm=pwm)
        f.update(z)

    return cycle


def ours(params, tuning):
    est = RotorLossEstimator(params, tuning, state0=model.hover_state(params, z_m=1.0))
    pwm = np.full(4, params.hover_pwm)

    def cycle(k, z):
        est.input_pwm(k * DT_S, pwm)
        est.update_attitude((k + 1) * DT_S, z)  # predicts 10 ms, then updates

    return cycle


def check_same_model(params) -> None:
    """The numpy alternative must be the same model, or the comparison means nothing."""
    rng = np.random.default_rng(1)
    x = np.concatenate([model.hover_state(params, z_m=1.0), rng.uniform(0, 0.3, 4)])
    x[3:12] += rng.normal(0, 0.2, 9)
    pwm = rng.uniform(0.02, 0.04, 4)
    a = make_fx_numpy(params)(x, DT_S, pwm)
    b = make_fx_model(params, model.rk4_step)(x, DT_S, pwm)
    c = make_fx_model(params, python_rk4_step)(x, DT_S, pwm)
    if not np.allclose(a, b, rtol=1e-10, atol=1e-12):
        raise SystemExit("numpy model differs from qball_gcs.core.model")
    if not np.array_equal(b, c):
        raise SystemExit("the uncompiled model differs from the compiled one")


def rate(cycle, seconds):
    rng = np.random.default_rng(0)
    zs = rng.normal(0.0, 0.003, size=(200_000, 3))
    for k in range(3):  # warm-up, includes any JIT compilation
        cycle(k, zs[k])
    # CPU time of this process: on a shared machine wall time would count other people's work
    k, start = 3, time.process_time()
    while time.process_time() - start < seconds:
        for _ in range(10):
            cycle(k, zs[k])
            k += 1
    return (k - 3) / (time.process_time() - start)


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 3.0
    params = load_vehicle_config("qball_x4").vehicle
    tuning = UkfTuning()
    check_same_model(params)
    variants = {
        "numpy f(x)": stock_filter(params, make_fx_numpy(params), tuning),
        "python f(x)": stock_filter(params, make_fx_model(params, python_rk4_step), tuning),
        "numba f(x)": stock_filter(params, make_fx_model(params, model.rk4_step), tuning),
        "qball_gcs": ours(params, tuning),
    }
    rates = {name: rate(cycle, seconds) for name, cycle in variants.items()}
    base = rates["numpy f(x)"]
    print(f"UKF predict + update per second, 20 states, {seconds:.0f} s per variant, one core")
    for name, value in rates.items():
        print(f"  {name:12s} {value:9.0f} /s   x{value / base:6.1f} vs numpy f(x)")
    print(f"ratio qball_gcs / numpy f(x): {rates['qball_gcs'] / base:.1f}")


if __name__ == "__main__":
    main()
