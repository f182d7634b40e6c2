"""The one classical Runge-Kutta step (RK4), compiled, for every model that is integrated: the
Qball-X4 model (core/model.py) and through it the filter's predict (core/ukf.py), and the SITL
plant in every configuration (sitl/plant/lockstep.py).

`rk4_stepper(derivative_into, n_state)` compiles the step for one derivative function
`derivative_into(state, inputs, out)`, which writes d state / dt into `out` (n_state,) given
the tuple `inputs` that the caller hands the step. How, and why so (each measured against the
step written out by hand, on the Qball-X4 model):
- the step is made by a factory, not given the derivative as an argument: numba cannot cache a
  function that takes a function as a value (its address is a dynamic global), while a call to
  a function it closes over is an ordinary, cacheable call;
- the inputs are one tuple, not `*inputs`: numba passes a star-argument tuple through every
  call it is not allowed to inline (star arguments cannot be inlined), which made the plant's
  step with its eight inputs twice as slow as the hand-written one;
- the step, the derivative and its tuple adapter are inlined into their caller
  (inline="always") and the state size is a constant of the step: the filter's predict was
  20 % slower with the derivative called, as fast as the hand-written one with it inlined.
The steps are not cached on their own: they are compiled into the cached kernels that call
them.

Arithmetic, in this order, with the inputs held over the step:
    k1 = f(x), k2 = f(x + 0.5 h k1), k3 = f(x + 0.5 h k2), k4 = f(x + h k3),
    x <- x + h / 6 (k1 + 2 k2 + 2 k3 + k4)
Pure: no I/O, nothing allocated (the stages go into the caller's buffers).
"""

from __future__ import annotations

from numba import njit

__all__ = ["rk4_stepper"]


def rk4_stepper(derivative_into, n_state: int):
    """The compiled in-place step `step(state, dt_s, stage, slopes, inputs)` for
    `derivative_into(state, inputs, out)`: `state` (n_state,) is advanced by `dt_s` seconds with
    the tuple `inputs` held; `stage` (n_state,) and `slopes` (4, n_state) are scratch buffers
    the caller owns. Best with a derivative compiled with inline="always" (module doc)."""

    def step(state, dt_s, stage, slopes, inputs):
        k1, k2, k3, k4 = slopes[0], slopes[1], slopes[2], slopes[3]
        derivative_into(state, inputs, k1)
        for i in range(n_state):
            stage[i] = state[i] + 0.5 * dt_s * k1[i]
        derivative_into(stage, inputs, k2)
        for i in range(n_state):
            stage[i] = state[i] + 0.5 * dt_s * k2[i]
        derivative_into(stage, inputs, k3)
        for i in range(n_state):
            stage[i] = state[i] + dt_s * k3[i]
        derivative_into(stage, inputs, k4)
        for i in range(n_state):
            state[i] = state[i] + dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])

    step.__doc__ = f"One RK4 step of {derivative_into.__name__}, in place (see rk4_stepper)."
    return njit(inline="always")(step)
