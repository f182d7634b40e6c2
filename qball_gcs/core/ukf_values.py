"""Tuning and output values of the rotor-loss UKF (`qball_gcs.core.ukf`).

Kept apart from the filter so configuration code can validate tuning without importing filterpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from qball_gcs.core import model

N_LOSS = 4
N_FILTER = model.N_STATE + N_LOSS
ILOSS = model.N_STATE  # index of w1 in the filter state
STREAMS = ("pwm", "position", "attitude", "imu")


class UkfTuning(BaseModel):
    """Filter tuning. Process noise is a continuous-time density: Q = q * dt per state.

    Measurement noise is given as a standard deviation per axis.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    alpha: float = Field(0.5, gt=0, le=1, description="Merwe sigma-point spread")
    beta: float = Field(2.0, ge=0, description="Merwe prior-distribution term (2: Gaussian)")
    kappa: float = Field(0.0, description="Merwe secondary scaling")
    q_position_m2_s: float = Field(1e-6, gt=0)
    q_velocity_m2_s3: float = Field(1e-3, gt=0)
    q_angle_rad2_s: float = Field(1e-6, gt=0)
    q_rate_rad2_s3: float = Field(1e-2, gt=0)
    q_motor_1_s: float = Field(1e-8, gt=0, description="motor PWM state [PWM^2 / s]")
    q_loss_1_s: float = Field(2e-2, gt=0, description="random-walk rate of w [1 / s]")
    r_position_m: float = Field(2e-3, gt=0, description="motion capture / LOCAL_POSITION_NED")
    r_attitude_rad: float = Field(5e-3, gt=0, description="ATTITUDE roll, pitch, yaw")
    r_gyro_rad_s: float = Field(1e-2, gt=0, description="IMU body rates")
    r_accel_m_s2: float = Field(5e-2, gt=0, description="IMU specific force")
    p0_position_m: float = Field(0.05, gt=0, description="initial standard deviations")
    p0_velocity_m_s: float = Field(0.05, gt=0)
    p0_angle_rad: float = Field(0.02, gt=0)
    p0_rate_rad_s: float = Field(0.02, gt=0)
    p0_motor: float = Field(1e-3, gt=0)
    p0_loss: float = Field(0.05, gt=0)
    max_rk4_step_s: float = Field(0.01, gt=0, description="integration step inside f(x)")
    max_predict_step_s: float = Field(0.05, gt=0, description="longer gaps: several predicts")
    pwm_timeout_s: float = Field(0.5, gt=0, description="older input means stream is stale")
    position_timeout_s: float = Field(0.5, gt=0)
    attitude_timeout_s: float = Field(0.5, gt=0)
    imu_timeout_s: float = Field(0.5, gt=0)
    required_streams: tuple[str, ...] = Field(STREAMS, description=f"subset of {STREAMS}")

    @field_validator("required_streams")
    @classmethod
    def _known_streams(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        unknown = sorted(set(value) - set(STREAMS))
        if unknown:
            raise ValueError(f"unknown required streams {unknown}; known: {list(STREAMS)}")
        return value

    def process_density(self) -> np.ndarray:
        """Diagonal of the process-noise density, shape (20,)."""
        groups = (
            (self.q_position_m2_s, 3),
            (self.q_velocity_m2_s3, 3),
            (self.q_angle_rad2_s, 3),
            (self.q_rate_rad2_s3, 3),
            (self.q_motor_1_s, 4),
            (self.q_loss_1_s, 4),
        )
        return np.concatenate([np.full(n, q) for q, n in groups])

    def initial_std(self) -> np.ndarray:
        """Diagonal of the initial standard deviation, shape (20,)."""
        groups = (
            (self.p0_position_m, 3),
            (self.p0_velocity_m_s, 3),
            (self.p0_angle_rad, 3),
            (self.p0_rate_rad_s, 3),
            (self.p0_motor, 4),
            (self.p0_loss, 4),
        )
        return np.concatenate([np.full(n, s) for s, n in groups])


class Estimate(NamedTuple):
    """Filter output at vehicle time `t_s`: model state (16,), losses w1..w4 and their sigmas.
    Immutable (its arrays are the filter's copies, to be read); a NamedTuple as the fault
    pipeline makes one per filter update, several times cheaper than a frozen dataclass."""

    t_s: float
    state: np.ndarray
    loss: np.ndarray
    loss_sigma: np.ndarray


@dataclass(frozen=True)
class StreamStatus:
    """Which required streams are missing (never seen) or stale (older than their timeout)."""

    t_s: float
    missing: tuple[str, ...]
    stale: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.missing and not self.stale


@dataclass(frozen=True)
class SampleCounts:
    """What happened to the samples fed in, per outcome."""

    accepted: int
    out_of_order: int
    duplicate: int
    long_gaps: int
    invalid: int = 0  # non-finite values, dropped
    resets: int = 0  # covariance re-initialised after a numerical failure
