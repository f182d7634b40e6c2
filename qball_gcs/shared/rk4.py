"""The one classical Runge-Kutta step (RK4), compiled, for every model that is integrated: the
Qball-X4 model (core/model.py) and through it the filter's predict (core/ukf.py), and the SITL
plant in every configuration (sitl/plant/lockstep.py).

`rk4_stepper(derivative_into)` compiles the step for one derivative function
`derivative_into(state, *inputs, out)`, which writes d state / dt into `out` (same shape as
`state`). The step is made by a factory, not given the derivative as an argument: numba cannot
cache a function that takes a function as a value (its address is a dynamic global), while a
call to a function it closes over is an ordinary, cacheable (and inlinable) call. The factory's
steps are not cached on their own: they are compiled into the cached kernels that call them.

Arithmetic, in this order, with the inputs held over the step:
    k1 = f(x), k2 = f(x + 0.5 h k1), k3 = f(x + 0.5 h k2), k4 = f(x + h k3),
    x <- x + h / 6 (k1 + 2 k2 + 2 k3 + k4)
Pure: no I/O, nothing allocated (the stages go into the caller's buffers).
"""

from __future__ import annotations

from numba import njit

__all__ = ["rk4_stepper"]


def rk4_stepper(derivative_into):
    """The compiled in-place step `step(state, dt_s, stage, slopes, *inputs)` for
    `derivative_into(state, *inputs, out)`: `state` (n,) is advanced by `dt_s` seconds;
    `stage` (n,) and `slopes` (4, n) are scratch buffers the caller owns."""

    def step(state, dt_s, stage, slopes, *inputs):
        k1, k2, k3, k4 = slopes[0], slopes[1], slopes[2], slopes[3]
        n = state.shape[0]
        derivative_into(state, *inputs, k1)
        for i in range(n):
            stage[i] = state[i] + 0.5 * dt_s * k1[i]
        derivative_into(stage, *inputs, k2)
        for i in range(n):
            stage[i] = state[i] + 0.5 * dt_s * k2[i]
        derivative_into(stage, *inputs, k3)
        for i in range(n):
            stage[i] = state[i] + dt_s * k3[i]
        derivative_into(stage, *inputs, k4)
        for i in range(n):
            state[i] = state[i] + dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])

    step.__doc__ = f"One RK4 step of {derivative_into.__name__}, in place (see rk4_stepper)."
    return njit(step)
