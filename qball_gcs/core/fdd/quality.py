"""How good the telemetry is for diagnosis: per stream, over a sliding window of vehicle time.

A telemetry radio loses samples, delays them by a latency that varies from packet to packet (so
they arrive out of order) and now and then delivers one twice. Diagnosis needs to know by how
much, from the samples alone (vehicle time stamps in arrival order; no clock shared with the
vehicle is needed):

- nominal interval: the median of the intervals near the shortest between consecutive stamps
  in the window (a lost sample doubles an interval, none shortens it; stamps jitter a little),
  so the expected rate is known without being told;
- loss fraction: 1 - received / expected over the window;
- longest gap: the longest interval between consecutive stamps in the window;
- reorder depth: how far behind the newest stamp of any stream a sample arrived, the largest
  over the window. Samples must be held at least this long to be put back in order.
- duplicates and late samples (behind what was already used) are counted.

`TelemetryQuality.verdict(t_s)` says whether the streams are good enough to diagnose on, with
the figures. Pure: no I/O, no clock of its own.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right, insort
from collections import deque
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field

INPUT_STREAM = "pwm"  # the rotor commands the estimator predicts with


class QualityTuning(BaseModel):
    """When telemetry counts as too poor to diagnose on (a config's `[fdd.quality]`)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    window_s: float = Field(2.0, gt=0, description="sliding window of vehicle time [s]")
    # a lost input leaves the model predicting on a stale command; a lost measurement only
    # costs one update (and a supervisor that falls behind thins the IMU by half on purpose)
    max_loss: float = Field(
        0.4, gt=0, le=1, description="the input stream losing more than this share: pause"
    )
    max_measurement_loss: float = Field(
        0.75, gt=0, le=1, description="a measurement stream losing more than this: pause"
    )
    max_gap_s: float = Field(
        0.3, gt=0, description="a gap longer than this in any stream pauses diagnosis [s]"
    )
    max_gap_intervals: float = Field(
        2.5, gt=1, description="... or than this many of its nominal intervals, if longer"
    )
    max_reorder_s: float = Field(
        0.4, gt=0, description="samples arriving later than this behind the newest: pause [s]"
    )
    degraded_loss: float = Field(
        0.05, ge=0, description="input loss above this: degraded (a radio), still usable"
    )
    degraded_reorder_s: float = Field(
        0.03, ge=0, description="... or samples arriving this far out of order [s]"
    )
    min_samples: int = Field(5, ge=2, description="samples in the window before judging a stream")


@dataclass
class StreamQuality:
    """The figures of one stream over the window."""

    nominal_interval_s: float | None
    loss: float
    longest_gap_s: float
    silence_s: float  # since its last sample
    samples: int


class Verdict:
    """Good enough to diagnose on, or why not; `figures` (rounded, for the events) are made when
    first read: the pipeline judges ten times a second and reads them only to report a pause."""

    __slots__ = ("ok", "reason", "streams", "reorder_depth_s", "_figures")

    def __init__(self, ok: bool, reason: str, streams: dict, reorder_depth_s: float):
        self.ok, self.reason = ok, reason
        self.streams: dict[str, StreamQuality] = streams
        self.reorder_depth_s = reorder_depth_s
        self._figures: dict | None = None

    @property
    def figures(self) -> dict:
        if self._figures is None:
            self._figures = {name: _stream_figures(q) for name, q in self.streams.items()}
            self._figures["reorder_depth_s"] = round(self.reorder_depth_s, 3)
        return self._figures


def _stream_figures(quality: StreamQuality) -> dict:
    interval_s = quality.nominal_interval_s
    return {
        "loss": round(quality.loss, 3),
        "longest_gap_s": round(quality.longest_gap_s, 3),
        "rate_hz": None if interval_s is None else round(1.0 / interval_s, 1),
    }


class _StreamWindow:
    """One stream's stamps over the window, in vehicle-time order without duplicates, with the
    intervals between consecutive stamps kept as they change: in order (`gaps[i]` is
    `stamps[i + 1] - stamps[i]`) and sorted (`sorted_gaps`). The figures are judged ten times a
    second on about a hundred stamps per stream; kept up to date on each arrival (a bisection),
    they need no pass over the window."""

    __slots__ = ("stamps", "gaps", "sorted_gaps", "duplicates", "late")

    def __init__(self):
        self.stamps: deque[float] = deque()
        self.gaps: deque[float] = deque()
        self.sorted_gaps: list[float] = []
        self.duplicates = 0
        self.late = 0

    def add(self, t_s: float) -> bool:
        """A stamp arrived; False if it is already there (a duplicate)."""
        stamps = self.stamps
        if not stamps or t_s > stamps[-1]:
            if stamps:
                gap_s = t_s - stamps[-1]
                self.gaps.append(gap_s)
                insort(self.sorted_gaps, gap_s)
            stamps.append(t_s)
        elif t_s in stamps:
            return False
        else:  # out of order: insert in place (windows are short, this is rare and cheap)
            index = len(stamps)
            while index > 0 and stamps[index - 1] > t_s:
                index -= 1
            if index > 0:  # it splits the interval before the stamp it precedes
                self._drop_gap(index - 1)
                self._add_gap(index - 1, t_s - stamps[index - 1])
            self._add_gap(index, stamps[index] - t_s)
            stamps.insert(index, t_s)
        return True

    def trim(self, since_s: float) -> None:
        """Forget the stamps before `since_s`."""
        stamps = self.stamps
        while stamps and stamps[0] < since_s:
            stamps.popleft()
            if self.gaps:
                gap_s = self.gaps.popleft()
                del self.sorted_gaps[bisect_left(self.sorted_gaps, gap_s)]

    def _add_gap(self, index: int, gap_s: float) -> None:
        self.gaps.insert(index, gap_s)
        insort(self.sorted_gaps, gap_s)

    def _drop_gap(self, index: int) -> None:
        gap_s = self.gaps[index]
        del self.gaps[index]
        del self.sorted_gaps[bisect_left(self.sorted_gaps, gap_s)]


class TelemetryQuality:
    """Feed every arriving sample's stream and stamp; ask for a verdict."""

    def __init__(self, streams, tuning: QualityTuning | None = None):
        self.tuning = tuning or QualityTuning()
        self._streams = {name: _StreamWindow() for name in streams}
        self._newest_s: float | None = None
        # (newest stamp, lateness [s]), lateness decreasing: the window's largest is the first
        self._lateness: deque[tuple[float, float]] = deque()

    def reset(self) -> None:
        self.__init__(tuple(self._streams), self.tuning)

    def arrived(self, stream: str, t_s: float) -> bool:
        """A sample of `stream` stamped `t_s` arrived; False if it is a duplicate (drop it)."""
        if self._newest_s is None or t_s > self._newest_s:
            self._newest_s = t_s
        elif self._newest_s - t_s > 0.0:
            late_s = self._newest_s - t_s
            lateness = self._lateness
            while lateness and lateness[-1][1] <= late_s:
                lateness.pop()  # outlived by a later, larger lateness: never the maximum again
            lateness.append((self._newest_s, late_s))
        window = self._streams.get(stream)
        if window is None:
            return True
        if not window.add(t_s):
            window.duplicates += 1
            return False
        window.trim(self._newest_s - self.tuning.window_s)
        return True

    def late(self, stream: str) -> None:
        """A sample arrived behind what was already used, and was dropped."""
        window = self._streams.get(stream)
        if window is not None:
            window.late += 1

    def reorder_depth_s(self) -> float:
        """The largest lateness behind the newest stamp over the window [s]."""
        if self._newest_s is None:
            return 0.0
        lateness = self._lateness
        while lateness and lateness[0][0] < self._newest_s - self.tuning.window_s:
            lateness.popleft()
        return lateness[0][1] if lateness else 0.0

    def nominal_interval_s(self, stream: str) -> float | None:
        # a lost sample lengthens an interval and none shortens it; the stamps jitter a
        # little, so: the median of the intervals near the shortest (above a microsecond)
        intervals = self._streams[stream].sorted_gaps
        first = bisect_right(intervals, 1e-6)
        if first == len(intervals):
            return None
        near = bisect_right(intervals, 1.5 * intervals[first]) - first
        return intervals[first + near // 2]

    def stream(self, stream: str, t_s: float) -> StreamQuality:
        """Figures of `stream` over the window ending at vehicle time `t_s`. The loss counts
        from the end of the last long gap on: a gap is judged as a gap (`silence_s`), and one
        that has ended does not hold the loss figure up for a whole window."""
        window = self._streams[stream]
        window.trim(t_s - self.tuning.window_s)
        stamps, gaps = window.stamps, window.gaps
        nominal = self.nominal_interval_s(stream)
        silence_s = max(0.0, t_s - stamps[-1]) if stamps else 0.0
        longest = max(window.sorted_gaps[-1], silence_s) if gaps else silence_s
        if nominal is None or len(stamps) < 2:
            return StreamQuality(nominal, 0.0, longest, silence_s, len(stamps))
        limit_s = max(self.tuning.max_gap_s, self.tuning.max_gap_intervals * nominal)
        first = 0  # the first stamp after the last gap longer than the limit
        if window.sorted_gaps[-1] > limit_s:
            first = next(i + 1 for i in range(len(gaps) - 1, -1, -1) if gaps[i] > limit_s)
        span_s = max(t_s, stamps[-1]) - stamps[first]  # stamps may run ahead of what was processed
        expected = span_s / nominal + 1.0
        loss = max(0.0, 1.0 - (len(stamps) - first) / expected)
        return StreamQuality(nominal, loss, longest, silence_s, len(stamps) - first)

    def verdict(self, t_s: float) -> Verdict:
        """Good enough to diagnose on at vehicle time `t_s`, or why not with the figures."""
        tuning = self.tuning
        streams: dict[str, StreamQuality] = {}
        worst = ""
        for name in self._streams:
            quality = streams[name] = self.stream(name, t_s)
            if not worst and quality.nominal_interval_s is not None:
                if quality.silence_s > self.max_gap_s(quality):
                    worst = f"{name} stream has a gap of {quality.silence_s:.2f} s"
                elif quality.samples >= tuning.min_samples and quality.loss > (
                    tuning.max_loss if name == INPUT_STREAM else tuning.max_measurement_loss
                ):
                    worst = f"{name} stream loses {quality.loss:.0%} of its samples"
        depth = self.reorder_depth_s()
        if not worst and depth > tuning.max_reorder_s:
            worst = f"samples arrive up to {depth:.2f} s out of order"
        return Verdict(not worst, worst, streams, depth)

    def degraded(self, verdict: Verdict) -> bool:
        """Usable but degraded, as over a radio: the input stream loses samples or any
        arrive out of order (a direct link or a log of one does neither). Judged on the
        figures as reported (rounded), so that what the events say decides it."""
        pwm = verdict.streams.get(INPUT_STREAM)
        loss = 0.0 if pwm is None else round(pwm.loss, 3)
        return (
            loss > self.tuning.degraded_loss
            or round(verdict.reorder_depth_s, 3) > self.tuning.degraded_reorder_s
        )

    def max_gap_s(self, quality: StreamQuality) -> float:
        """The longest gap allowed in a stream: a slow stream (a 4 Hz position) has longer."""
        nominal = quality.nominal_interval_s or 0.0
        return max(self.tuning.max_gap_s, self.tuning.max_gap_intervals * nominal)

    def counts(self) -> dict:
        return {
            name: {"duplicates": w.duplicates, "late": w.late} for name, w in self._streams.items()
        }
