"""The simulated plant's equations of motion: one derivative with switches, one RK4 step of it.

As RotorPy's `Multirotor` computes one state derivative with its aerodynamic terms switched on
or off, `plant_derivative_into` is the derivative of every plant qball-sitl flies:
- PLANT_QBALL: the Qball-X4 model of qball_gcs/core/model.py, the very function the estimator
  integrates; with `in_air` (the plant flies in moving air) plus the linear drag of the Qball
  on its air-relative velocity (the lab model has none, so still air keeps the model as it is);
- PLANT_GENERIC_X: the generic X quadrotor (sitl/plant/generic_x.py), its drag always on.
`plant_step` is qball_gcs.shared.rk4's step of it: the plant, the model and the filter share one
RK4. Paper frame (x forward, y left, z up), the 16-state layout of the model.
"""

from __future__ import annotations

import numpy as np

from qball_gcs.core import model as qmodel
from qball_gcs.core.model import C_GRAVITY, C_MASS, C_THRUST_GAIN, IMOTOR, IPHI, IPSI, ITHETA, IVX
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


@compiled
def plant_derivative_into(state, plant, in_air, cmd, loss, wind_now, qconsts, gconsts, drag, out):
    """d state / dt of the plant into `out` (16,): motor commands `cmd` (4,), losses `loss`
    (4,), the wind now (3,) [m/s, paper world frame]; qconsts: the Qball model's constants
    (qball_gcs.core.model.model_constants), gconsts: generic_x.pack_constants, drag: the Qball's
    (xy, z) drag coefficients [N s/m]."""
    if plant == PLANT_GENERIC_X:
        generic_x.state_derivative_into(state, cmd, loss, wind_now, gconsts, out)
        return
    qmodel.state_derivative_into(state, cmd, loss, qconsts, out)
    if in_air:
        force = np.empty(3)
        rot = qball_drag_body(state, wind_now, drag, force)
        for i in range(3):
            out[IVX + i] += (
                rot[i, 0] * force[0] + rot[i, 1] * force[1] + rot[i, 2] * force[2]
            ) / qconsts[C_MASS]


# One RK4 step of the plant in place: plant_step(state, dt_s, stage, slopes, plant, in_air, cmd,
# loss, wind_now, qconsts, gconsts, drag), stage (16,) and slopes (4, 16) scratch.
plant_step = rk4_stepper(plant_derivative_into)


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
