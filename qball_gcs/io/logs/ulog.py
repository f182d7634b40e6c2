"""PX4 ULog (.ulg) through pyulog, into the same time-ordered telemetry samples as the tlog path.

uORB topics used (PX4 names, values NED / FRD like MAVLink's): vehicle_local_position (x, y, z,
vx, vy, vz), vehicle_attitude (quaternion q = w, x, y, z, body FRD -> NED), body rates from
vehicle_angular_velocity (else sensor_combined's gyro), actuator_outputs (output[i], PWM us on
PWM outputs; actuator_motors in their place, mapped into those us, when it is logged much faster;
without them actuator_motors, PX4's normalised motor commands, as 1000 + 1000 c us),
sensor_combined (IMU) and vehicle_status (arming). Times are the log's
microseconds since boot, which is also the vehicle clock. Timestamps are checked per topic like
a tlog's (`logclock`): rows whose time is absurd or disagrees with its neighbours are counted and
left out of the samples. pyulog's complaints about damaged sections (it prints them) are captured
and counted as bad packets.
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qball_gcs.core.telemetry import (
    AttitudeSample,
    ImuSample,
    MotorOutputSample,
    PositionSample,
    TelemetrySample,
    VehicleStatusSample,
)
from qball_gcs.io.codec import enum_name
from qball_gcs.io.logs.logclock import LogClock, clean_times, window_mask
from qball_gcs.io.logs.logfile import LogError, check_log_path
from qball_gcs.shared.rotations import euler_from_quaternion

# What each sample kind is built from (for `missing` in a summary).
SOURCES: dict[str, tuple[str, ...]] = {
    "position": ("vehicle_local_position",),
    "attitude": ("vehicle_attitude",),
    "motor_outputs": ("actuator_outputs", "actuator_motors"),
    "imu": ("sensor_combined",),
    "status": ("vehicle_status",),
}
_ARMING_STATE_ARMED = 2  # vehicle_status.arming_state
_MAX_BOOT_US = 10**13  # about 115 days since boot: anything later is a damaged timestamp


@dataclass(frozen=True)
class UlogFile:
    """A parsed ULog. `ulog` is pyulog's object; times are in seconds since boot.

    clocks: per logged topic instance (name, multi_id), the judged timestamps of its rows.
    warnings: pyulog's messages about damaged parts of the file.
    """

    path: Path
    ulog: object
    clocks: dict[tuple[str, int], LogClock]
    warnings: tuple[str, ...] = ()

    def _trusted_times(self) -> np.ndarray:
        parts = [c.t_s[c.trusted] for c in self.clocks.values() if c.trusted.any()]
        return np.concatenate(parts) if parts else np.zeros(1)

    @property
    def t0_s(self) -> float:
        """When logging started (the header's timestamp) [s since boot]; topics may hold rows
        from just before (the last value published before the logger subscribed)."""
        return self.ulog.start_timestamp * 1e-6

    @property
    def duration_s(self) -> float:
        """From the start of logging to the last trusted row (pyulog's last_timestamp is not
        checked and a damaged row can make it absurd)."""
        return max(0.0, float(self._trusted_times().max()) - self.t0_s)

    @property
    def bad_packets(self) -> int:
        """Damaged sections pyulog reported (at least 1 if it flagged the file as corrupt)."""
        return max(len(self.warnings), int(bool(self.ulog.file_corruption)))

    @property
    def dropouts(self) -> int:
        return len(self.ulog.dropouts)

    def timestamp_counts(self) -> dict[str, int]:
        clocks = self.clocks.values()
        return {
            "absurd": sum(c.absurd for c in clocks),
            "rejected": sum(c.rejected for c in clocks),
            "backwards": sum(c.backwards for c in clocks),
        }

    @property
    def vehicle_type(self) -> str:
        mav_type = self.ulog.initial_parameters.get("MAV_TYPE")
        return "unknown" if mav_type is None else enum_name("MAV_TYPE", int(mav_type))

    def stream_counts(self, from_s: float | None = None, to_s: float | None = None) -> dict:
        """Topic name (with [instance] when not 0) -> rows within the window, most first."""
        counts = {}
        for data in self.ulog.data_list:
            name = data.name if data.multi_id == 0 else f"{data.name}[{data.multi_id}]"
            mask = self.window(self.clocks[(data.name, data.multi_id)].t_s, from_s, to_s)
            counts[name] = counts.get(name, 0) + int(np.count_nonzero(mask))
        return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))

    def window(self, t_s: np.ndarray, from_s, to_s) -> np.ndarray:
        """Which of these times [s since boot] fall in [from_s, to_s] after the log's start."""
        return window_mask(t_s, self.t0_s, from_s, to_s)

    def topic(self, name: str):
        """Instance 0 of a topic's rows with trusted timestamps (dict of arrays), or None."""
        for data in self.ulog.data_list:
            if data.name == name and data.multi_id == 0:
                keep = self.clocks[(name, 0)].trusted
                return {field: values[keep] for field, values in data.data.items()}
        return None

    def iter_samples(
        self, from_s: float | None = None, to_s: float | None = None
    ) -> Iterator[tuple[float, TelemetrySample]]:
        """(t [s since boot], sample) in time order, for every kind the log provides."""
        timed: list[tuple[float, int, TelemetrySample]] = []
        for builder in (_positions, _attitudes, _motor_outputs, _imu, _status):
            for t_s, sample in builder(self):
                timed.append((t_s, len(timed), sample))
        timed.sort(key=lambda item: (item[0], item[1]))
        keep = self.window(np.array([t for t, _, _ in timed]), from_s, to_s)
        for (t_s, _, sample), inside in zip(timed, keep.tolist(), strict=True):
            if inside:
                yield t_s, sample


def read_ulog(path: str | Path) -> UlogFile:
    """Parse a ULog. Raises LogError (one line) for a missing, empty or unreadable file."""
    path = check_log_path(path)
    from pyulog import ULog

    printed = io.StringIO()
    try:
        # pyulog reads from the open file: the raw bytes are not held beside what it parses
        # (it still holds every logged topic in memory: ULog memory grows with the file)
        with path.open("rb") as handle, contextlib.redirect_stdout(printed):
            ulog = ULog(handle)
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except Exception as exc:  # pyulog raises assorted errors on damaged input; all mean "bad log"
        raise LogError(f"{path}: not a readable ULog ({type(exc).__name__}: {exc})") from None
    if not ulog.data_list:
        raise LogError(f"{path}: ULog holds no logged data")
    clocks = {
        (d.name, d.multi_id): clean_times(d.data["timestamp"].astype(np.int64), 0, _MAX_BOOT_US)
        for d in ulog.data_list
    }
    if not any(c.trusted.any() for c in clocks.values()):
        raise LogError(f"{path}: ULog has no usable timestamps")
    warnings = tuple(line for line in printed.getvalue().splitlines() if line.strip())
    return UlogFile(path, ulog, clocks, warnings)


def _columns(data: dict, names: list[str]) -> list[list[float]]:
    return [data[name].astype(np.float64).tolist() for name in names]


def _times_s(data: dict) -> list[float]:
    return (data["timestamp"].astype(np.float64) * 1e-6).tolist()


def _positions(log: UlogFile):
    data = log.topic("vehicle_local_position")
    if data is None:
        return
    cols = _columns(data, ["x", "y", "z", "vx", "vy", "vz"])
    for t, *values in zip(_times_s(data), *cols, strict=True):
        yield t, PositionSample(t, *values)


def _rates_at(log: UlogFile, t_us: np.ndarray) -> list[np.ndarray]:
    """Body rates [rad/s] at the given times: the latest sample at or before each."""
    for topic, fields in (
        ("vehicle_angular_velocity", ["xyz[0]", "xyz[1]", "xyz[2]"]),
        ("sensor_combined", ["gyro_rad[0]", "gyro_rad[1]", "gyro_rad[2]"]),
    ):
        data = log.topic(topic)
        if data is not None and len(data["timestamp"]):
            index = np.clip(np.searchsorted(data["timestamp"], t_us, side="right") - 1, 0, None)
            return [data[f].astype(np.float64)[index] for f in fields]
    return [np.full(len(t_us), math.nan)] * 3


def _attitudes(log: UlogFile):
    data = log.topic("vehicle_attitude")
    if data is None:
        return
    q = [data[f"q[{i}]"].astype(np.float64) for i in range(4)]
    roll, pitch, yaw = euler_from_quaternion(*q)
    rates = _rates_at(log, data["timestamp"])
    cols = [a.tolist() for a in (roll, pitch, yaw, *rates)]
    for t, *values in zip(_times_s(data), *cols, strict=True):
        yield t, AttitudeSample(t, *values)


# actuator_motors replaces actuator_outputs logged at least this many times more sparsely
# (PX4's default logger profile: outputs at 10 Hz, motors at the controller's rate with the
# system-identification or high-rate profile), mapped into the outputs' microseconds.
_MOTORS_FASTER = 2.0
_MOTOR_MAP_RMS_US = 5.0  # a worse straight-line map means the channels do not correspond
_MOTOR_MAP_MIN_SAMPLES = 20
_MOTOR_RUNNING = 0.05  # a command above idle: the rows the map is fitted on
_STOPPED_BELOW_US = 20.0  # an output this far below the map's zero is a stopped motor (disarmed)


def _motor_outputs(log: UlogFile):
    """actuator_outputs (PWM us), or actuator_motors in those microseconds when it is logged
    much faster; without actuator_outputs, PX4's normalised actuator_motors (control[i] 0..1,
    NaN while disarmed), given as the microseconds of the default ESC range, 1000 + 1000 c."""
    data = log.topic("actuator_outputs")
    motors = log.topic("actuator_motors")
    faster = None if data is None or motors is None else _motors_in_output_us(data, motors)
    if faster is not None:
        for t, *values in zip(_times_s(motors), *faster, strict=True):
            yield t, MotorOutputSample(t, tuple(values))
        return
    if data is not None:
        count = int(data["noutputs"].max()) if len(data["noutputs"]) else 0
        cols = _columns(data, [f"output[{i}]" for i in range(count)])
        for t, *values in zip(_times_s(data), *cols, strict=True):
            yield t, MotorOutputSample(t, tuple(values))
        return
    yield from _normalised_motors(log)


def _rate_hz(data: dict) -> float:
    t_us = data["timestamp"].astype(np.float64)
    return (len(t_us) - 1) / max(1e-6, (t_us[-1] - t_us[0]) * 1e-6) if len(t_us) > 1 else 0.0


def _motors_in_output_us(outputs: dict, motors: dict) -> list[list[float]] | None:
    """actuator_motors' control[i] as output[i] microseconds, through the straight line the
    log itself shows between them (PX4 maps a running motor's command linearly onto its PWM
    range), fitted on the output rows with the motor running. While an output row says
    stopped (disarmed: below the line's zero), that row's value holds. None when motors is not
    much faster, or when a channel does not follow its line (another output function, a thrust
    curve)."""
    if _rate_hz(motors) < _MOTORS_FASTER * _rate_hz(outputs):
        return None
    names = sorted((k for k in motors if k.startswith("control[")), key=lambda k: int(k[8:-1]))
    # for each motor row the latest output row, and for each output row the latest motor row
    out_at_motor = np.searchsorted(outputs["timestamp"], motors["timestamp"], side="right") - 1
    motor_at_out = np.searchsorted(motors["timestamp"], outputs["timestamp"], side="right") - 1
    seen = motor_at_out >= 0
    columns = []
    for i, name in enumerate(names):
        control = motors[name].astype(np.float64)
        if not np.isfinite(control).any():
            continue  # no motor on this channel
        if f"output[{i}]" not in outputs:
            return None
        us = outputs[f"output[{i}]"].astype(np.float64)
        c, us_seen = control[motor_at_out[seen]], us[seen]
        running = np.isfinite(c) & (c > _MOTOR_RUNNING)
        if running.sum() < _MOTOR_MAP_MIN_SAMPLES or np.ptp(c[running]) <= 0.0:
            return None
        slope, offset = np.polyfit(c[running], us_seen[running], 1)
        misfit_us = us_seen[running] - (offset + slope * c[running])
        if float(np.sqrt(np.mean(misfit_us**2))) > _MOTOR_MAP_RMS_US or slope <= 0.0:
            return None
        mapped = offset + slope * np.nan_to_num(control, nan=-0.1)
        latest_us = np.where(out_at_motor >= 0, us[np.maximum(out_at_motor, 0)], offset)
        stopped = latest_us < offset - _STOPPED_BELOW_US
        columns.append(np.where(stopped, latest_us, mapped).tolist())
    return columns or None


def _normalised_motors(log: UlogFile):
    data = log.topic("actuator_motors")
    if data is None:
        return
    names = sorted((k for k in data if k.startswith("control[")), key=lambda k: int(k[8:-1]))
    raw = [data[n].astype(np.float64) for n in names]
    used = [c for c in raw if np.isfinite(c).any()]  # a channel with no motor is NaN throughout
    # NaN while disarmed: 900 us, below the range, as PX4's disarmed PWM
    cols = [(1000.0 + 1000.0 * np.nan_to_num(c, nan=-0.1)).tolist() for c in used]
    for t, *values in zip(_times_s(data), *cols, strict=True):
        yield t, MotorOutputSample(t, tuple(values))


def _imu(log: UlogFile):
    data = log.topic("sensor_combined")
    if data is None:
        return
    names = [f"accelerometer_m_s2[{i}]" for i in range(3)] + [f"gyro_rad[{i}]" for i in range(3)]
    cols = _columns(data, names)
    for t, *values in zip(_times_s(data), *cols, strict=True):
        yield t, ImuSample(t, *values)


def _status(log: UlogFile):
    data = log.topic("vehicle_status")
    if data is None:
        return
    vehicle_type = log.vehicle_type
    for t, arming, nav in zip(
        _times_s(data), data["arming_state"].tolist(), data["nav_state"].tolist(), strict=True
    ):
        yield t, VehicleStatusSample(t, arming == _ARMING_STATE_ARMED, "px4", vehicle_type, nav)
