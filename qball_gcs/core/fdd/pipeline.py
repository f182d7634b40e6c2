"""The fault-diagnosis pipeline: telemetry samples in, fault events out; live and replay alike.

`FaultPipeline.feed(sample)` takes the samples of `core/telemetry.py` (world NED, body FRD, ESC
microseconds, vehicle time) as the codec or the ULog reader make them, and returns the events they
raised, as JSON-able dicts like the live service's:

    fault_detected    {rotor, motor_output, t_vehicle_s}
    fault_identified  {rotor, motor_output, w, sigma, t_vehicle_s}
    stream_missing    {stream, t_vehicle_s[, late_s]}  a required stream never came, stopped,
                                                   or is stamped `late_s` behind the others;
                                                   once per stream until FDD runs again
    fdd_started       {t_vehicle_s}               estimator (re)initialised from measurements
    fdd_not_applicable {vehicle_type, t_vehicle_s} the heartbeat says it is no quadrotor, or
                      {reason: "model_misfit", misfit, hover_ratio, max_mean_loss,
                       nis_per_dim, advice, t_vehicle_s}  the model does not explain this
                                                   vehicle (below); once, and diagnosis stays
                                                   off for the session
    model_mismatch    {rotors, t_vehicle_s}       a second rotor alarmed while one was: a single
                                                   rotor fault does not do that, wrong vehicle
                                                   parameters do; fault events are suspect
    fdd_stopped       {reason, t_vehicle_s}       landed, disarmed, back on the ground (a fall),
                                                   or a stream went missing

`rotor` is the model's rotor number (1..4, paper numbering, what the re-planner uses);
`motor_output` is the autopilot output that drives it (see `fdd_settings` for the motor order).

What the estimator expects and how the pipeline gives it that:
- Paper frame and Qball PWM: `fdd_frames.ModelFrameConverter` (through `core/frames.py`, the
  X-frame turn, and `VehicleParams.us_to_pwm` per configured output).
- Time order: streams stamp their samples at slightly different moments, and the estimator drops
  anything older than its own time. Samples wait `reorder_window_s` in a heap and leave it in
  vehicle-time order (an input before a measurement at the same time); `flush()` empties it.
- Gaps: a required stream silent for longer than its timeout stops the estimator (predicting
  on a stale input diverges); it restarts from the measurements once every stream is back.
  A stream whose own time jumps back by more than a second is a reboot: everything starts
  afresh. A sample more than `max_lag_s` behind the newest of any stream is on a clock that
  disagrees with the others (seen in old ArduCopter logs) and is dropped: its stream then
  counts as missing, with the lag in the event.
- Cost: measurements of one vehicle time go in as one stacked filter update, each stream at most
  every `min_update_interval_s` (inputs: every sample).
- On the ground the model (no ground contact) is wrong: the estimator runs only while the vehicle
  is airborne: climbed `airborne_min_height_m` above the lowest height seen with the motors
  running, or (a log that starts in the air) near the model's hover PWM for `airborne_settle_s`;
  and armed, if the arming state is sent. Lift-off is judged from the height, not from the
  model's hover PWM, which on a vehicle the model does not fit may never be reached.
- Model fit (`core/fdd/model_fit.py`): over the first `model_fit.window_s` of estimation no
  fault may be raised; the hover output and the loss estimates must show the model explains
  this vehicle. If they do not, `fdd_not_applicable` says by how much and diagnosis stays off:
  a misfit never lands a healthy vehicle.
- Tracking (`core/fdd/tracking.py`): after that window the estimator must go on explaining the
  data (median NIS per value over `tracking.window_s`, body rates a vehicle can have). When it
  has lost track, `fdd_paused` {cause: "model_misfit", reason, median_nis_per_dim,
  max_body_rate_rad_s, telemetry} and no alarm; it is tried again `tracking.retry_after_s` later
  and `fdd_resumed` once a restarted estimator has tracked for a full window (a retry that
  misses stays in the same pause; a landing ends it). Off once a fault is found: the fault's
  transient is no misfit.
- Single fault: once a rotor alarms, the estimator holds the other losses at 0
  (`RotorLossEstimator.isolate`), the paper's one-fault hypothesis; two rotors crossing at once
  are still reported as `model_mismatch`.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from qball_gcs.core import model
from qball_gcs.core.decimate import DecimatedSeries
from qball_gcs.core.fault import FaultDetected, FaultMonitor, MonitorTuning
from qball_gcs.core.fdd.frames import ModelFrameConverter
from qball_gcs.core.fdd.model_fit import ModelFitCheck
from qball_gcs.core.fdd.quality import TelemetryQuality
from qball_gcs.core.fdd.settings import FddSettings
from qball_gcs.core.fdd.tracking import TrackingCheck
from qball_gcs.core.params import VehicleParams
from qball_gcs.core.ukf import RotorLossEstimator, UkfTuning

_REBOOT_BACK_S = 1.0
# Order of streams at one vehicle time: the input first, so it applies from that instant.
_PRIORITY = {"status": 0, "pwm": 1, "position": 2, "attitude": 3, "imu": 4}
_MEASUREMENTS = ("position", "attitude", "imu")
# MAV_TYPE names the quadrotor model fits ("unknown": a log that does not say, e.g. a ULog)
_QUADROTOR_TYPES = ("quadrotor", "unknown", "generic")
_QUALITY_EVERY_S = 0.1  # how often the telemetry's quality is judged, vehicle time


@dataclass(frozen=True)
class EstimateTrace:
    """Recorded estimates: vehicle time (n,) [s], w (n, 4) and its standard deviation (n, 4)."""

    t_vehicle_s: np.ndarray
    w: np.ndarray
    sigma: np.ndarray


class _Stream:
    """A required stream: last heard, since when without a gap, missing now, already reported,
    and by how much its stamps lagged the other streams' when it was last dropped as late."""

    __slots__ = ("last_s", "run_since_s", "missing", "reported", "late_s")

    def __init__(self):
        self.last_s: float | None = None
        self.run_since_s: float | None = None
        self.missing = False
        self.reported = False
        self.late_s: float | None = None


class FaultPipeline:
    """Rotor fault diagnosis over one vehicle's telemetry. Not thread-safe: feed from one place."""

    def __init__(
        self,
        vehicle_params: VehicleParams,
        ukf_tuning: UkfTuning | None = None,
        monitor_tuning: MonitorTuning | None = None,
        *,
        settings: FddSettings | None = None,
        estimator_cls=RotorLossEstimator,
        monitor_cls=FaultMonitor,
    ):
        self.settings = settings or FddSettings()
        self.params = vehicle_params
        self.ukf_tuning = ukf_tuning or self.settings.ukf
        self.monitor_tuning = monitor_tuning or self.settings.monitor
        self._estimator_cls = estimator_cls
        self._monitor_cls = monitor_cls  # called with the tuning; a campaign records through it
        self._converter = ModelFrameConverter(vehicle_params, self.settings)
        self._hover_pwm = vehicle_params.hover_pwm
        self._in_order_window_s = self._window_for_depth(0.0)
        self._timeouts = {
            "pwm": self.ukf_tuning.pwm_timeout_s,
            "position": self.ukf_tuning.position_timeout_s,
            "attitude": self.ukf_tuning.attitude_timeout_s,
            "imu": self.ukf_tuning.imu_timeout_s,
        }
        # Bounded for hours of flight: evenly decimated once it holds its budget of rows.
        self._trace: DecimatedSeries[tuple] = DecimatedSeries()
        self._run_total_s = 0.0
        self._reset_session()

    # ---- public -------------------------------------------------------------------------------

    def feed(self, sample) -> list[dict]:
        """One telemetry sample (any kind of core/telemetry.py); the events it released."""
        item = self._converter.convert(sample, self._newest_s)
        if item is None:
            return []
        events: list[dict] = []
        t_s = item[0]
        kind = item[1]
        if not self._quality.arrived(kind, t_s):
            return events  # a duplicate the radio delivered twice
        own_last = self._own_last.get(kind)
        if own_last is not None and t_s < own_last - _REBOOT_BACK_S:
            events += self.flush()  # a stream's own clock went back: the vehicle rebooted
            self._stop(self._clock_s, "vehicle time went back (reboot)", events)
            self._reset_session()
        elif self._newest_s is not None and t_s < self._newest_s - self.settings.max_lag_s:
            stream = self._streams.get(kind)  # stamped on a clock that lags the others: unusable
            if stream is not None:
                stream.late_s = self._newest_s - t_s
            return events
        elif t_s < self._released_s:
            self._quality.late(kind)  # behind what the estimator has used: stale, dropped
            return events
        self._own_last[kind] = t_s
        if self._newest_s is None or t_s > self._newest_s:
            self._newest_s = t_s
        self._seq += 1
        heapq.heappush(self._heap, (t_s, _PRIORITY[item[1]], self._seq, item[1], item[2]))
        release_s = self._newest_s - self._reorder_window_s()
        heap = self._heap
        while heap and heap[0][0] <= release_s:
            t, _, _, kind, values = heapq.heappop(heap)
            self._process(t, kind, values, events)
        self._update_group(events)
        return events

    def feed_all(self, samples: Iterable) -> list[dict]:
        """Every sample of an iterable, then `flush()`; all events."""
        events: list[dict] = []
        for sample in samples:
            events += self.feed(sample)
        return events + self.flush()

    def flush(self) -> list[dict]:
        """Process every sample still held for ordering (end of a log); close an open
        model_mismatch episode."""
        events: list[dict] = []
        while self._heap:
            t, _, _, kind, values = heapq.heappop(self._heap)
            self._process(t, kind, values, events)
        self._update_group(events)
        self._release_held(None, events)
        self._close_mismatch(events)
        return events

    def end(self, reason: str) -> list[dict]:
        """Diagnosis over for this flight (the vehicle is being landed): what is held, then
        fdd_stopped with `reason`, and no restart. A landing is judged from the height, which
        an autopilot's estimate can get wrong by more than its margin on the ground (PX4 SIH's
        drifted 0.6 m after touch-down), and the model reads the ground's support as lost
        thrust; the flight acts on no fault while landing anyway."""
        events = self.flush()
        self._ended = True
        self._stop(self._clock_s, reason, events)
        return events

    @property
    def running(self) -> bool:
        """True while the estimator is running (airborne, every required stream present)."""
        return self._estimator is not None

    @property
    def time_running_s(self) -> float:
        """Vehicle time the estimator has run for, over every run so far [s]."""
        current = 0.0 if self._run_start_s is None else self._clock_s - self._run_start_s
        return self._run_total_s + current

    @property
    def estimator(self) -> RotorLossEstimator | None:
        return self._estimator

    @property
    def quality(self) -> TelemetryQuality:
        """The telemetry's measured quality (loss, gaps, reorder depth, duplicates, late)."""
        return self._quality

    @property
    def paused(self) -> dict | None:
        """The open fdd_paused event while diagnosis waits for better telemetry, else None."""
        return self._paused

    def estimates(self) -> EstimateTrace:
        """w_i and sigma_i over vehicle time, one row every `record_interval_s` while running
        (every 2, 4 ... times that once a long flight has filled the trace's budget)."""
        if not self._trace:
            return EstimateTrace(np.zeros(0), np.zeros((0, 4)), np.zeros((0, 4)))
        rows = np.array(list(self._trace))
        return EstimateTrace(rows[:, 0], rows[:, 1:5], rows[:, 5:9])

    # ---- processing in vehicle-time order ------------------------------------------------------

    def _reset_session(self) -> None:
        self._heap: list = []
        self._seq = 0
        self._newest_s: float | None = None
        self._own_last: dict[str, float] = {}
        self._start_s: float | None = None
        self._streams = {name: _Stream() for name in self.ukf_tuning.required_streams}
        self._streams_due_s = -math.inf  # before this vehicle time no stream times out
        self._latest: dict[str, tuple[float, tuple]] = {}
        self._last_used: dict[str, float] = {}
        self._estimator: RotorLossEstimator | None = None
        self._run_start_s: float | None = None
        self._clock_s = 0.0
        self._group: dict[str, tuple] = {}  # measurements waiting for their same-time partners
        self._group_t_s = 0.0
        self._monitor = self._monitor_cls(self.monitor_tuning)
        self._armed: bool | None = None
        self._not_applicable: str | None = None  # the vehicle type, when it is no quadrotor
        self._fit = ModelFitCheck(self._hover_pwm, self.settings.model_fit)
        self._tracking = TrackingCheck(self.settings.tracking)
        self._probation = False  # restarted after a misfit: no alarm until it tracks again
        self._retry_at_s = -math.inf  # after a misfit, the estimator is not tried before
        self._low_since_s: float | None = None
        self._converter.reset()
        self._ground_z_m = math.inf  # lowest height seen while not estimating: the ground
        self._high_since_s: float | None = None  # since when rotor PWM has been near hover
        self._down = False  # stopped back on the ground: wait for a new lift-off
        self._took_off = False  # started by a lift-off seen from the ground
        self._ended = False  # end(): no restart in this session
        self._next_record_s = -math.inf
        self._quality = TelemetryQuality(self.ukf_tuning.required_streams, self.settings.quality)
        self._released_s = -math.inf  # vehicle time of the last sample processed
        self._pwm_interval_s: float | None = None  # the input stream's nominal interval
        self._next_quality_s = -math.inf
        self._quality_bad = False  # the last verdict said too poor to diagnose on
        self._good_since_s: float | None = None  # good telemetry since, while paused
        self._paused: dict | None = None  # the fdd_paused event of the pause under way
        self._mismatch: dict | None = None  # the model_mismatch episode under way
        self._pwm_in: tuple[float, tuple] | None = None  # last input given to the estimator
        self._quiet_until_s = -math.inf  # the monitor does not judge before (an input step)
        self._degraded = False  # a radio's link: samples lost or reordered (quality)
        self._held: list[tuple[float, str, tuple]] = []  # measurements waiting for an input

    def _process(self, t_s: float, kind: str, values: tuple, events: list) -> None:
        if self._start_s is None:
            self._start_s = t_s
        self._clock_s = t_s
        self._released_s = t_s
        if t_s >= self._next_quality_s:
            self._next_quality_s = t_s + _QUALITY_EVERY_S
            self._judge_quality(t_s, events)
        if kind == "status":
            self._armed = values[0]
            if values[1] not in _QUADROTOR_TYPES and self._not_applicable is None:
                self._not_applicable = values[1]
                events.append(
                    {"event": "fdd_not_applicable", "vehicle_type": values[1], "t_vehicle_s": t_s}
                )
                self._stop(t_s, f"the vehicle is a {values[1]}, the model a quadrotor", events)
        else:
            self._heard(kind, t_s, events)
            self._latest[kind] = (t_s, values)
        self._check_streams(t_s, events)
        if kind == "pwm" or kind == "status":
            self._airborne_gate(t_s, events)
        estimator = self._estimator
        group = self._group
        if group and (kind not in _MEASUREMENTS or kind in group or t_s > self._group_t_s + 1e-3):
            self._update_group(events)  # not part of the pending same-time group
        if estimator is None or kind == "status":
            return
        if kind == "pwm":
            self._note_input_step(t_s, values)
            self._release_held((t_s, values), events)
            estimator.input_pwm(t_s, values)
            self._pwm_in = (t_s, values)
            return
        last = self._last_used.get(kind)
        if last is not None and t_s - last < self.settings.min_update_interval_s - 1e-6:
            return
        self._last_used[kind] = t_s
        if self._held or self._input_stale(t_s):
            self._held.append((t_s, kind, values))  # wait for the input after the gap
            return
        if not self._group:
            self._group_t_s = t_s
        self._group[kind] = values

    def _note_input_step(self, t_s: float, pwm: tuple) -> None:
        """A step in the input too large for its samples to say what the rotors did between
        them: the monitor waits `input_step_settle_s` before judging estimates again."""
        if self._pwm_in is None or not self._degraded:  # a clean link: every step is seen
            return
        step = max(abs(a - b) for a, b in zip(pwm, self._pwm_in[1], strict=True))
        if step > self.settings.input_step_fraction * self._hover_pwm:
            self._quiet_until_s = t_s + self.settings.input_step_settle_s

    def _input_stale(self, t_s: float) -> bool:
        """The next input was due before `t_s` and has not come (lost, or still on its way):
        predicting on the last one while the vehicle manoeuvres reads the changed command as
        a lost rotor."""
        nominal = self._pwm_interval_s
        if self._pwm_in is None or nominal is None:
            return False
        return t_s - self._pwm_in[0] >= self.settings.input_wait_intervals * nominal

    def _release_held(self, pwm_next: tuple[float, tuple] | None, events: list) -> None:
        """Measurements that waited across an input gap: each with the input interpolated
        between the samples either side of the gap (the last one held if none came)."""
        held, self._held = self._held, []
        estimator = self._estimator
        if not held or estimator is None:
            return
        self._update_group(events)
        t0_s, pwm0 = self._pwm_in
        for t_s, kind, values in held:
            if pwm_next is not None and pwm_next[0] > t0_s:
                share = min(1.0, max(0.0, (t_s - t0_s) / (pwm_next[0] - t0_s)))
                pwm = tuple(a + share * (b - a) for a, b in zip(pwm0, pwm_next[1], strict=True))
                if estimator.input_pwm(t_s, pwm):
                    self._pwm_in = (t_s, pwm)
            if self._group and (kind in self._group or t_s > self._group_t_s + 1e-3):
                self._update_group(events)
            if not self._group:
                self._group_t_s = t_s
            self._group[kind] = values
        self._update_group(events)

    def _update_group(self, events: list) -> None:
        """The measurements pending at one vehicle time, as one stacked estimator update."""
        if not self._group:
            return
        group, self._group = self._group, {}
        estimator = self._estimator
        if estimator is None:
            return
        position, attitude, imu = group.get("position"), group.get("attitude"), group.get("imu")
        used = estimator.update_stacked(
            self._group_t_s,
            xyz_m=None if position is None else position[:3],
            euler_rad=None if attitude is None else attitude[:3],
            rates_rad_s=None if imu is None else imu[:3],
            specific_force_m_s2=None if imu is None else imu[3:],
        )
        if used:
            self._observe(estimator, events)

    def _observe(self, estimator: RotorLossEstimator, events: list) -> None:
        estimate = estimator.estimate()
        if estimate.t_s >= self._next_record_s:
            # a little early, so that stamps in whole milliseconds keep the interval exact
            self._next_record_s = estimate.t_s + self.settings.record_interval_s - 1e-6
            self._trace.append((estimate.t_s, *estimate.loss, *estimate.loss_sigma))
        nis = estimator.last_nis_per_dim.get("stacked", 0.0)
        if self._degraded and nis > self.settings.quiet_nis_per_dim:
            self._quiet_until_s = estimate.t_s + self.settings.input_step_settle_s
        if self._lost_track(estimate, nis, events):
            return
        if not self._model_fits(estimate, events) or estimate.t_s < self._quiet_until_s:
            return
        for event in self._monitor.observe(estimate):
            events.append(self._fault_event(event))
            self._check_mismatch(event.t_vehicle_s, events)
            if isinstance(event, FaultDetected) and len(self._monitor.detected) == 1:
                estimator.isolate(event.rotor)

    def _lost_track(self, estimate, nis: float, events: list) -> bool:
        """Feed the tracking check (core/fdd/tracking.py); True while no alarm may be raised:
        the estimator has lost track (diagnosis pauses, once, with cause model_misfit), or it
        was restarted after that and has not yet shown a full window that it tracks again
        (then fdd_resumed). After a fault is found the check is off: the fault's transient and
        the one-fault hypothesis's estimate are not a misfit."""
        tuning = self.settings.tracking
        if tuning.window_s <= 0.0 or self._monitor.any_detected:
            return False
        t_s = estimate.t_s
        rates = estimate.state[model.IP : model.IR + 1].tolist()
        verdict = self._tracking.observe(t_s, nis, rates)
        if self._fit.verdict is None and self.settings.model_fit.window_s > 0.0:
            return False  # the model-fit check judges the start, and says more when it misses
        if not verdict.tracking:
            self._retry_at_s = t_s + tuning.retry_after_s
            if self._probation:  # still lost: the pause under way goes on
                self._probation = False
                self._halt(t_s, events)
                return True
            figures = {"median_nis_per_dim": round(verdict.median_nis_per_dim, 2),
                       "max_body_rate_rad_s": round(verdict.max_body_rate_rad_s, 1)}  # fmt: skip
            self._pause(t_s, "model_misfit", verdict.reason, events, **figures)
            return True
        if not self._probation:
            return False
        if not self._tracking.judged:
            return True
        self._probation = False
        events.append(self._resumed(t_s))
        return False

    def _model_fits(self, estimate, events: list) -> bool:
        """Feed the model-fit check; True once the model has been found to fit this vehicle."""
        if self.settings.model_fit.window_s <= 0.0:
            return True
        if self._fit.verdict is not None and self._fit.verdict.fits:
            return True  # judged once per session: it fits (the check's verdict stays)
        pwm, imu = self._latest.get("pwm"), self._latest.get("imu")
        mean_pwm = 0.0 if pwm is None else sum(pwm[1]) / 4.0
        # the thrust the vehicle makes now, from the IMU (body z specific force over g)
        load = 1.0 if imu is None else max(0.5, min(2.0, imu[1][5] / self.params.gravity_m_s2))
        nis = self._estimator.last_nis_per_dim.get("stacked") if self._estimator else None
        verdict = self._fit.observe(estimate.t_s, mean_pwm, estimate.loss, load, nis)
        if verdict is None:
            return False
        if verdict.fits:
            return True
        if self._not_applicable is None:
            self._not_applicable = "model misfit"
            events.append(
                {
                    "event": "fdd_not_applicable",
                    "reason": "model_misfit",
                    "misfit": verdict.reason,
                    "hover_ratio": round(verdict.hover_ratio, 3),
                    "max_mean_loss": round(verdict.max_mean_loss, 3),
                    "nis_per_dim": round(verdict.nis_per_dim, 2),
                    "advice": "the vehicle parameters do not fit this vehicle: run "
                    "qball-gcs identify on a healthy flight and use its config",
                    "t_vehicle_s": estimate.t_s,
                }
            )
            self._stop(estimate.t_s, "the model does not fit this vehicle", events)
        return False

    def _check_mismatch(self, t_s: float, events: list) -> None:
        """Several rotors alarmed at once: not a single rotor fault, the model does not fit.
        One episode lasts until diagnosis pauses or stops; it is reported once, when it ends,
        with how many further alarms it saw and when it started and ended."""
        detected = self._monitor.detected
        if len(detected) < 2:
            return
        if self._mismatch is None:
            self._mismatch = {"event": "model_mismatch", "rotors": sorted(detected), "count": 0,
                              "t_start_s": t_s, "t_end_s": t_s, "t_vehicle_s": t_s}  # fmt: skip
        self._mismatch["rotors"] = sorted(detected)
        self._mismatch["count"] += 1
        self._mismatch["t_end_s"] = t_s

    def _close_mismatch(self, events: list) -> None:
        if self._mismatch is not None:
            events.append(self._mismatch)
            self._mismatch = None

    def _fault_event(self, event) -> dict:
        output = self.settings.motor_outputs[event.rotor - 1]
        if isinstance(event, FaultDetected):
            return {
                "event": "fault_detected",
                "rotor": event.rotor,
                "motor_output": output,
                "t_vehicle_s": event.t_vehicle_s,
            }
        return {
            "event": "fault_identified",
            "rotor": event.rotor,
            "motor_output": output,
            "w": event.w,
            "sigma": event.sigma,
            "t_vehicle_s": event.t_vehicle_s,
        }

    # ---- streams and the airborne gate ---------------------------------------------------------

    def _heard(self, kind: str, t_s: float, events: list) -> None:
        stream = self._streams.get(kind)
        if stream is None:
            return
        if stream.last_s is None or t_s - stream.last_s > self._timeouts[kind]:
            stream.run_since_s = t_s  # a gap broke the run
        stream.last_s = t_s
        if stream.missing and t_s - stream.run_since_s >= self.settings.restored_after_s:
            stream.missing = False
            self._streams_due_s = -math.inf  # its timeout is watched again

    def _check_streams(self, t_s: float, events: list) -> None:
        """Mark streams silent past their timeout; report each once until FDD runs again."""
        if t_s < self._streams_due_s:
            return  # no stream can have timed out yet (samples come in time order)
        due_s = math.inf
        for kind, stream in self._streams.items():
            if stream.missing:
                continue
            since = self._start_s if stream.last_s is None else stream.last_s
            due_s = min(due_s, since + self._timeouts[kind])
            if t_s - since > self._timeouts[kind]:
                stream.missing = True
                if self._estimator is not None:
                    gap_s = t_s - since
                    self._pause(t_s, "stream_gap", f"{kind} stream silent for {gap_s:.2f} s",
                                events, stream=kind)  # fmt: skip
                elif not stream.reported and self._paused is None:  # else the pause says it
                    stream.reported = True
                    event = {"event": "stream_missing", "stream": kind, "t_vehicle_s": t_s}
                    if stream.late_s is not None:
                        event["late_s"] = round(stream.late_s, 3)
                    events.append(event)
        # The earliest a watched stream can time out: its last sample only moves later. A
        # microsecond early, so that rounding (t - since > timeout) never slips past it.
        self._streams_due_s = due_s - 1e-6

    def _airborne_gate(self, t_s: float, events: list) -> None:
        pwm = self._latest.get("pwm")
        mean_pwm = 0.0 if pwm is None else sum(pwm[1]) / 4.0
        if self._estimator is not None:
            if self._armed is False:
                self._stop(t_s, "disarmed", events)
            elif self._on_ground():
                self._down = True  # no restart from hover PWM alone: only a new lift-off
                self._stop(t_s, "back on the ground", events)
            elif mean_pwm < self.settings.airborne_stop_fraction * self._hover_pwm:
                if self._low_since_s is None:
                    self._low_since_s = t_s
                elif t_s - self._low_since_s >= self.settings.airborne_stop_hold_s:
                    self._stop(t_s, "landed (rotor PWM far below hover)", events)
            else:
                self._low_since_s = None
            return
        if self._armed is False or self._not_applicable is not None or self._ended:
            return
        if any(s.missing for s in self._streams.values()):
            return
        if self._misfit_paused() and self._waits_after_misfit(t_s, mean_pwm, events):
            return
        if self._paused is not None and not self._good_enough(t_s):
            return
        lifted = self._lifted()  # called on every input: it keeps track of the ground
        if lifted and mean_pwm >= self.settings.airborne_stop_fraction * self._hover_pwm:
            self._down = False
            self._took_off = self.settings.airborne_min_height_m > 0.0  # the ground is known
            self._start(t_s, events)
            return
        if self._down or mean_pwm < self.settings.airborne_start_fraction * self._hover_pwm:
            self._high_since_s = None
            return
        if self._high_since_s is None:
            self._high_since_s = t_s
        if t_s - self._high_since_s >= self.settings.airborne_settle_s:
            self._took_off = False  # started in the air: where the ground is, is not known
            self._start(t_s, events)

    def _misfit_paused(self) -> bool:
        return self._paused is not None and self._paused["cause"] == "model_misfit"

    def _waits_after_misfit(self, t_s: float, mean_pwm: float, events: list) -> bool:
        """Paused on a misfit: not retried before `tracking.retry_after_s` (no pause and
        resume floods); a landing meanwhile ends the pause (fdd_stopped). True: no start."""
        low = mean_pwm < self.settings.airborne_stop_fraction * self._hover_pwm
        if not low:
            self._low_since_s = None
        elif self._low_since_s is None:
            self._low_since_s = t_s
        on_ground = self._on_ground()
        if on_ground or (low and t_s - self._low_since_s >= self.settings.airborne_stop_hold_s):
            self._down = on_ground
            self._stop(t_s, "landed while diagnosis was paused", events)
            return True
        return t_s < self._retry_at_s

    def _on_ground(self) -> bool:
        """Down at the height it lifted off from (a landing, or a fall): the model, which has
        no ground, would read the ground's support as lost thrust. Only after a lift-off seen
        from the ground (a log that starts in the air does not know where the ground is)."""
        position = self._latest.get("position")
        if position is None or not self._took_off:
            return False
        return position[1][2] - self._ground_z_m < 0.5 * self.settings.airborne_min_height_m

    def _lifted(self) -> bool:
        """Clear of the ground: the model has no ground contact, so started while the vehicle
        still sits on it the estimate reads the ground's support as lost thrust on every rotor.
        A log that starts in the air never climbs from its lowest point; for it, hover PWM held
        for airborne_settle_s is enough."""
        position = self._latest.get("position")
        if position is None:
            return False
        z_m = position[1][2]
        self._ground_z_m = min(self._ground_z_m, z_m)
        return z_m - self._ground_z_m >= self.settings.airborne_min_height_m

    def _start(self, t_s: float, events: list) -> None:
        """A new estimator from the latest measurements (they must all be recent)."""
        latest = self._latest
        for kind in ("pwm", "position", "attitude"):
            if kind not in latest or t_s - latest[kind][0] > self._timeouts[kind]:
                return
        state = np.zeros(model.N_STATE)
        state[0:6] = latest["position"][1]
        state[6:12] = latest["attitude"][1]
        if "imu" in latest and t_s - latest["imu"][0] <= self._timeouts["imu"]:
            state[9:12] = latest["imu"][1][:3]
        pwm = np.clip(latest["pwm"][1], 0.0, self.params.pwm_saturation)
        state[model.IMOTOR :] = pwm
        self._estimator = self._estimator_cls(self.params, self.ukf_tuning, state0=state, t0_s=t_s)
        self._last_used = {}
        self._low_since_s = None
        self._run_start_s = t_s
        self._pwm_in = (latest["pwm"][0], tuple(pwm))
        detected = self._monitor.detected
        if len(detected) == 1:  # a fault found before the pause: still the one hypothesis
            self._estimator.isolate(next(iter(detected)))
        if self._misfit_paused():  # fdd_resumed once it is seen to track again
            self._probation = True
            self._tracking.reset()
            return
        if self._paused is None:
            self._tracking.reset()
            events.append({"event": "fdd_started", "t_vehicle_s": t_s})
            return
        events.append(self._resumed(t_s))

    def _resumed(self, t_s: float) -> dict:
        """The pause under way ends: its fdd_resumed, with its cause and length."""
        paused, self._paused = self._paused, None
        return {"event": "fdd_resumed", "cause": paused["cause"],
                "paused_s": round(t_s - paused["t_vehicle_s"], 3), "t_vehicle_s": t_s}  # fmt: skip

    def _stop(self, t_s: float, reason: str, events: list) -> None:
        """Diagnosis over until a new lift-off (landed, disarmed, misfit ...); a pause under
        way ends in the stop."""
        if self._estimator is None:
            if self._paused is not None:
                self._paused = None
                events.append({"event": "fdd_stopped", "reason": reason, "t_vehicle_s": t_s})
            return
        self._halt(t_s, events)
        self._paused, self._probation = None, False  # a stop ends a misfit pause on probation
        events.append({"event": "fdd_stopped", "reason": reason, "t_vehicle_s": t_s})

    def _halt(self, t_s: float, events: list) -> None:
        self._release_held(None, events)
        self._estimator, self._group = None, {}
        self._fit.pause()
        self._run_total_s += t_s - self._run_start_s
        self._run_start_s = None
        self._close_mismatch(events)

    # ---- degraded telemetry: pause and resume ----------------------------------------------

    def _reorder_window_s(self) -> float:
        """Hold samples as long as they have been seen to arrive out of order (a radio's
        latency jitter), at least `reorder_window_s`, at most `max_reorder_window_s`."""
        depth_s = self._quality.reorder_depth_s()
        if depth_s == 0.0:  # in order (a direct link, a log of one): asked on every sample
            return self._in_order_window_s
        return self._window_for_depth(depth_s)

    def _window_for_depth(self, depth_s: float) -> float:
        settings, wanted_s = self.settings, 1.2 * depth_s + 0.01
        return min(settings.max_reorder_window_s, max(settings.reorder_window_s, wanted_s))

    def _judge_quality(self, t_s: float, events: list) -> None:
        if "pwm" in self._streams:
            self._pwm_interval_s = self._quality.nominal_interval_s("pwm")
        verdict = self._quality.verdict(t_s)
        self._quality_bad = not verdict.ok
        self._degraded = self._quality.degraded(verdict)
        if verdict.ok:
            if self._good_since_s is None:
                self._good_since_s = t_s
            return
        self._good_since_s = None
        if self._estimator is not None:
            self._pause(t_s, "telemetry_poor", verdict.reason, events,
                        telemetry=verdict.figures)  # fmt: skip

    def _good_enough(self, t_s: float) -> bool:
        """Telemetry good again, for long enough to trust it (`restored_after_s`)."""
        since = self._good_since_s
        return since is not None and t_s - since >= self.settings.restored_after_s

    def _pause(self, t_s: float, cause: str, reason: str, events: list, **figures) -> None:
        """Too poor to diagnose on: no estimate, no alarm, and say so once per gap; the
        estimator restarts from the measurements when telemetry is good again."""
        self._halt(t_s, events)
        if self._probation:  # on trial after a misfit: that pause goes on, no second one
            self._probation = False
            return
        self._good_since_s = None
        if "telemetry" not in figures:
            figures["telemetry"] = self._quality.verdict(t_s).figures
        self._paused = {"event": "fdd_paused", "cause": cause, "reason": reason, **figures,
                        "t_vehicle_s": t_s}  # fmt: skip
        events.append(self._paused)
