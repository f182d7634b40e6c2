"""A point-mass stand-in for sitl.simulation.Simulation, used only while the real plant is not
merged. Same interface: NED positions, a PD position loop, land = descend and disarm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorReadings:
    t_s: float
    position_ned_m: np.ndarray
    velocity_ned_m_s: np.ndarray
    attitude_rpy_rad: np.ndarray
    body_rates_frd_rad_s: np.ndarray
    specific_force_frd_m_s2: np.ndarray
    motor_pwm_cmd: np.ndarray
    motor_pwm: np.ndarray


class PointMassSimulation:
    def __init__(self, params, *, physics_hz=1000.0, seed=0, noise=None):
        self.params = params
        self.h = 1.0 / physics_hz
        self.t_s = 0.0
        self.armed = False
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)
        self.acc = np.zeros(3)
        self._target = None
        self._landing = False
        self.rotor_loss = (0.0, 0.0, 0.0, 0.0)

    @property
    def landed(self):
        return self.pos[2] >= -1e-3 and np.linalg.norm(self.vel) < 0.05

    def arm(self):
        self.armed = True
        self._target = self.pos.copy()

    def disarm(self):
        self.armed = False
        self._target = None

    def command_position(
        self, position_ned_m, velocity_ned_m_s=None, accel_ned_m_s2=None, yaw_rad=None
    ):
        self._landing = False
        self._target = np.array(position_ned_m, dtype=float)

    def command_attitude(self, roll_rad, pitch_rad, yaw_rad, thrust_normalised):
        self._target = self.pos.copy()

    def command_hold(self):
        self._landing = False
        self._target = self.pos.copy()

    def command_land(self):
        self._landing = True

    def set_rotor_loss(self, rotor, w):
        loss = list(self.rotor_loss)
        loss[rotor - 1] = w
        self.rotor_loss = tuple(loss)

    def advance(self, dt_s):
        for _ in range(max(1, round(dt_s / self.h))):
            self._step()

    def _step(self):
        h = self.h
        if self.armed and self._landing:
            self._target = np.array([self.pos[0], self.pos[1], self.pos[2] + 0.5])
        if self.armed and self._target is not None:
            acc = 4.0 * (self._target - self.pos) - 3.0 * self.vel
            acc = np.clip(acc, -3.0, 3.0)
        else:
            acc = np.array([0.0, 0.0, 9.81]) if self.pos[2] < 0 else -self.vel / h
        self.vel = self.vel + acc * h
        self.pos = self.pos + self.vel * h
        if self.pos[2] > 0:
            self.pos[2] = 0.0
            self.vel[:] = 0.0
            if self.armed and self._landing:
                self.armed = False
                self._landing = False
        self.acc = acc
        self.t_s += h

    def sensors(self):
        pwm = self.params.hover_pwm if self.armed else 0.0
        motors = np.full(4, pwm)
        return SensorReadings(
            self.t_s,
            self.pos.copy(),
            self.vel.copy(),
            np.zeros(3),
            np.zeros(3),
            np.array([0.0, 0.0, -9.81]),
            motors,
            motors,
        )
