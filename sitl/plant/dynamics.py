"""The simulated plant's equations of motion, each stepped by the shared RK4, chosen by switches.

As RotorPy's `Multirotor` is one vehicle with its aerodynamics switched on or off, `plant_step`
is one RK4 step of whichever plant qball-sitl flies:
- PLANT_QBALL in still air: the Qball-X4 model of qball_gcs/core/model.py, stepped by the very
  `rk4_step_into` the estimator integrates it with;
- PLANT_QBALL with `in_air` (the plant flies in moving air): that model plus the Qball's linear
  drag on its air-relative velocity (`qball_in_air_into`; the lab model has none);
- PLANT_GENERIC_X: the generic X quadrotor (sitl/plant/generic_x.py), its drag always on.
The switch is taken once per step, not in the derivative four times per step: a derivative
that switched between the plants made the still-air Qball's loop 12 % slower (measured against
the loop before, in one process, interleaved). Paper frame (x forward, y left, z up), the
16-state layout of the model.
"""

from __future__ import annotations

import numpy as np

from qball_gcs.core import model as qmodel
from qball_gcs.core.model import (
    C_GRAVITY,
    C_MASS,
    C_THRUST_GAIN,
    IMOTOR,
    IPHI,
    IPSI,
    ITHETA,
    IVX,
    N_STATE,
)
from qball_gcs.shared.compiled import compiled
from qball_gcs.shared.rk4 import rk4_stepper
from sitl.plant import generic_x

PLANT_QBALL, PLANT_GENERIC_X = 0, 1


@compiled
def qball_drag_body(state, wind_now, drag, force):
    """Linear drag of the Qball in wind, paper body frame [N], into `force` (3,); returns the
    body-to-world rotation (3, 3).

    drag: (xy, z) coefficients [N s/m] on the body-frame air-relative velocity.
    """
    rot = np.empty((3, 3))
    generic_x._rotation(state[IPHI], state[ITHETA], state[IPSI], rot)
    for j in range(3):
        air = 0.0
        for i in range(3):
            air += rot[i, j] * (state[IVX + i] - wind_now[i])
        force[j] = -(drag[1] if j == 2 else drag[0]) * air
    return rot


@compiled(inline="always")
def qball_in_air_into(state, inputs, out):
    """The Qball model plus its drag: inputs (cmd, loss, wind_now, qconsts, drag)."""
    cmd, loss, wind_now, qconsts, drag = inputs
    qmodel.state_derivative_into(state, cmd, loss, qconsts, out)
    force = np.empty(3)
    rot = qball_drag_body(state, wind_now, drag, force)
    for i in range(3):
        out[IVX + i] += (
            rot[i, 0] * force[0] + rot[i, 1] * force[1] + rot[i, 2] * force[2]
        ) / qconsts[C_MASS]


@compiled(inline="always")
def generic_x_into(state, inputs, out):
    """The generic X plant: inputs (cmd, loss, wind_now, gconsts)."""
    cmd, loss, wind_now, gconsts = inputs
    generic_x.state_derivative_into(state, cmd, loss, wind_now, gconsts, out)


_qball_in_air_step = rk4_stepper(qball_in_air_into, N_STATE)
_generic_x_step = rk4_stepper(generic_x_into, N_STATE)


@compiled(inline="always")
def plant_step(state, dt_s, stage, slopes, plant, in_air, cmd, loss, wind_now, qconsts, gconsts,
               drag):  # fmt: skip
    """One RK4 step of the plant in place (the shared RK4 of its derivative): motor commands
    `cmd` (4,), losses `loss` (4,), the wind now (3,) [m/s, paper world frame], the Qball
    model's constants (qball_gcs.core.model.model_constants), generic_x.pack_constants, the
    Qball's (xy, z) drag coefficients [N s/m]; stage (16,) and slopes (4, 16) scratch."""
    if plant == PLANT_GENERIC_X:
        _generic_x_step(state, dt_s, stage, slopes, (cmd, loss, wind_now, gconsts))
    elif in_air:
        _qball_in_air_step(state, dt_s, stage, slopes, (cmd, loss, wind_now, qconsts, drag))
    else:  # the model as the filter integrates it
        qmodel.rk4_step_into(state, dt_s, stage, slopes, (cmd, loss, qconsts))


@compiled
def rotor_thrust_sum(plant, state, loss, qconsts, gconsts):
    """Total rotor thrust of the plant [N], along body z."""
    thrust = 0.0
    for i in range(4):
        if plant == PLANT_GENERIC_X:
            thrust += (1.0 - loss[i]) * generic_x.rotor_thrust(state[IMOTOR + i], gconsts)
        else:
            thrust += qconsts[C_THRUST_GAIN] * (1.0 - loss[i]) * state[IMOTOR + i]
    return thrust


@compiled
def weight_n(plant, qconsts, gconsts):
    """The plant's weight m g [N]."""
    if plant == PLANT_GENERIC_X:
        return gconsts[generic_x.G_M] * gconsts[generic_x.G_G]
    return qconsts[C_MASS] * qconsts[C_GRAVITY]
