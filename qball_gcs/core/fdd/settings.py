"""Settings of the fault-diagnosis pipeline (core/fdd/pipeline.py): a config's `[fdd]` table.

Kept apart from the pipeline so configuration code can validate them without importing filterpy.

Motor order. The model numbers its rotors as the paper's plus-configured Qball-X4 (eq 2): rotor 1
behind and rotor 2 ahead of the centre on body x, rotor 3 left and rotor 4 right on body y, rotors
1 and 2 turning the other way from 3 and 4. `motor_outputs[i]` is the autopilot output (1-based,
SERVO_OUTPUT_RAW servoN_raw / actuator_outputs output[N-1]) that drives model rotor i + 1; the
default (1, 2, 3, 4) assumes the outputs are wired in the model's order, as on the Qball-X4.

X frames. An X quadrotor is the same plus model seen in a body frame turned by 45 deg about body
z, with the model's x axis pointing at a motor. `frame_yaw_offset_deg` is that turn (positive
towards the vehicle's left): attitude, body rates and specific force are rotated into the model's
frame before they reach the estimator. For ArduPilot's and PX4's standard quad X (1 front right,
2 rear left, 3 front left, 4 rear right; 3 and 4 turning clockwise) the model's x axis points
front left, and motor_outputs = (4, 3, 2, 1), frame_yaw_offset_deg = 45.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, field_validator

from qball_gcs.core.fault import MonitorTuning
from qball_gcs.core.fdd.model_fit import ModelFitTuning
from qball_gcs.core.fdd.quality import QualityTuning
from qball_gcs.core.fdd.tracking import TrackingTuning
from qball_gcs.core.ukf_values import UkfTuning


class FddSettings(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    motor_outputs: tuple[int, int, int, int] = Field(
        (1, 2, 3, 4), description="autopilot output number (1-based) driving model rotor 1..4"
    )
    frame_yaw_offset_deg: float = Field(
        0.0, ge=-180, le=180, description="model body frame turned from the vehicle's, about z"
    )
    reorder_window_s: float = Field(
        0.05, ge=0, description="samples are held this long to put streams in vehicle-time order"
    )
    # a radio delivers samples out of order by its latency's jitter: the hold grows to the
    # measured reorder depth (telemetry quality), up to this
    max_reorder_window_s: float = Field(
        0.3, ge=0, description="... or up to this long, when they arrive that far out of order"
    )
    # a lost input sample leaves the estimator predicting on a stale command while the vehicle
    # manoeuvres (a 25 % loss on a leg's start raised false alarms): a measurement this long
    # after the last input, when the next one was due, waits for it, and the input in between
    # is interpolated
    input_wait_intervals: float = Field(
        0.75, gt=0, description="... in nominal input intervals after the last input"
    )
    max_lag_s: float = Field(
        0.5, gt=0, description="a sample this far behind the newest is on a disagreeing clock"
    )
    # 50 Hz of measurement updates (every PWM sample still goes in as input): on 100 Hz
    # telemetry of a 40 % loss on each rotor, detection and identification times and w came
    # out the same as with every sample (to 0.03 s and 0.003), at 1.8 times the speed.
    # Over a radio, setpoints arrive reordered and the onboard controller (100 Hz) swings its
    # commands between two 50 Hz SERVO_OUTPUT_RAW samples (0 to full scale, seen at leg
    # starts): the sampled input does not say what the rotors did, NIS per dim reaches 8-21
    # and w jumps by 0.15-0.3 for 0.2 s. The monitor does not judge estimates that soon after
    # a step this large in the input (a fault shows as a loss the controller then answers).
    # Only while the telemetry is degraded (quality: input samples lost or reordered); a
    # direct link keeps detection at its fastest.
    input_step_fraction: float = Field(
        0.5, gt=0, description="an input step over this times hover PWM on one rotor ..."
    )
    input_step_settle_s: float = Field(
        0.3, ge=0, description="... keeps the monitor from judging for this long [s]"
    )
    quiet_nis_per_dim: float = Field(
        4.0, gt=0, description="... as does a measurement the model explains this badly"
    )
    min_update_interval_s: float = Field(
        0.02, ge=0, description="per measurement stream: closer samples are skipped"
    )
    airborne_start_fraction: float = Field(
        0.8, gt=0, description="FDD starts when mean rotor PWM reaches this times hover PWM"
    )
    airborne_stop_fraction: float = Field(
        0.3, ge=0, description="... and stops when it stays below this times hover PWM"
    )
    airborne_stop_hold_s: float = Field(1.0, ge=0, description="for this long (landed)")
    airborne_min_height_m: float = Field(
        0.1, ge=0, description="FDD starts only this far above the lowest height seen [m]"
    )
    airborne_settle_s: float = Field(
        2.0, ge=0, description="... or once rotor PWM has been near hover this long [s]"
    )
    restored_after_s: float = Field(
        1.0, ge=0, description="a missing stream counts as back after this long without a gap"
    )
    record_interval_s: float = Field(0.1, gt=0, description="estimates kept for plots, every ...")
    ukf: UkfTuning = UkfTuning()
    monitor: MonitorTuning = MonitorTuning()
    model_fit: ModelFitTuning = ModelFitTuning()
    quality: QualityTuning = QualityTuning()
    tracking: TrackingTuning = TrackingTuning()

    @field_validator("motor_outputs")
    @classmethod
    def _distinct_outputs(cls, value: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
        if len(set(value)) != 4 or min(value) < 1 or max(value) > 16:
            raise ValueError("must be four different output numbers in 1..16")
        return value
