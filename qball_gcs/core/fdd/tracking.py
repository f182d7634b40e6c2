"""Does the model still explain the data? The check that runs for as long as the estimator does.

The model-fit check (model_fit.py) judges the first seconds of estimation; a filter can still lose
track later (a manoeuvre the model does not cover, a vehicle it only fitted in hover). Then its
innovations are far outside their expected scatter and its state drifts off to values no vehicle
has, and what the fault monitor reads in it means nothing. Two signs, judged on each estimate:
- innovation consistency: the median over the last `window_s` of vehicle time of the normalised
  innovation squared per measured value (about 1 for a consistent filter) above
  `max_median_nis_per_dim`. A median over seconds, not a single value: a rotor fault makes NIS
  spike for about 0.1 s before the monitor alarms, and a radio's reordered input for 0.2 s;
- a non-physical state: an estimated body rate above `max_body_rate_rad_s`, more than an IMU's
  gyro even measures (2000 deg/s).
Pure: fed once per estimate, in vehicle-time order; `reset()` when the estimator restarts.
"""

from __future__ import annotations

import math
from bisect import bisect_left, insort
from collections import deque
from typing import NamedTuple

from pydantic import BaseModel, ConfigDict, Field


class TrackingTuning(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    window_s: float = Field(
        2.0, ge=0, description="vehicle time NIS is judged over (0: no tracking check) [s]"
    )
    # healthy RflyMAD hover with its identified config: 2 s medians 0.1-0.6; dronekit_flight
    # with qball_x4 (a model that does not fit): 5-1000 once it loses track
    max_median_nis_per_dim: float = Field(
        5.0, gt=0, description="largest median NIS per value over the window"
    )
    max_body_rate_rad_s: float = Field(
        35.0, gt=0, description="an estimated body rate above this is non-physical [rad/s]"
    )
    retry_after_s: float = Field(
        10.0, ge=0, description="after a misfit, the estimator is tried again this late [s]"
    )


class TrackingVerdict(NamedTuple):  # made on every estimate: a tuple is the cheapest to make
    tracking: bool
    median_nis_per_dim: float  # over the window (nan before it is full)
    max_body_rate_rad_s: float  # of this estimate
    reason: str


class TrackingCheck:
    def __init__(self, tuning: TrackingTuning):
        self.tuning = tuning
        self._nis: deque[tuple[float, float]] = deque()  # (t_s, nis per value)
        self._sorted: list[float] = []  # the window's values, sorted: its median at once
        self._first_s: float | None = None

    def reset(self) -> None:
        """A new estimator: a new window."""
        self._nis.clear()
        self._sorted.clear()
        self._first_s = None

    @property
    def judged(self) -> bool:
        """True once a full window has been seen since the last reset."""
        return bool(self._nis) and self._nis[-1][0] - self._first_s >= self.tuning.window_s

    def observe(self, t_s: float, nis_per_dim: float | None, body_rates_rad_s) -> TrackingVerdict:
        """One estimate; the verdict on the window up to it (tracking until it is full)."""
        if self._first_s is None:
            self._first_s = t_s
        if nis_per_dim is not None:
            value = float(nis_per_dim)
            value = value if value == value else math.inf  # a NaN innovation: nothing tracks
            self._nis.append((t_s, value))
            insort(self._sorted, value)
        while self._nis and self._nis[0][0] < t_s - self.tuning.window_s:
            del self._sorted[bisect_left(self._sorted, self._nis.popleft()[1])]
        # plain Python: this runs on every estimate, and numpy's per-call cost is most of it
        p, q, r = (float(v) for v in body_rates_rad_s)
        finite = math.isfinite(p) and math.isfinite(q) and math.isfinite(r)
        rate = max(abs(p), abs(q), abs(r)) if finite else math.inf  # max would skip a nan
        full = self.judged
        median = _median(self._sorted) if full else math.nan
        turning = rate > self.tuning.max_body_rate_rad_s
        missing = full and median > self.tuning.max_median_nis_per_dim
        if not (turning or missing):
            return TrackingVerdict(True, median, rate, "tracking")
        reasons = []
        if turning:
            reasons.append(f"the estimate turns at {rate:.0f} rad/s, which no vehicle does")
        if missing:
            reasons.append(
                f"its predictions have missed the measurements by {median:.1f} times the "
                f"expected scatter (median NIS per value) for {self.tuning.window_s:g} s"
            )
        return TrackingVerdict(False, median, rate, "; ".join(reasons))


def _median(ordered: list[float]) -> float:
    """The median of sorted values, as statistics.median takes it (the mean of the middle two
    of an even count)."""
    middle = len(ordered) // 2
    if len(ordered) % 2:
        return ordered[middle]
    return (ordered[middle - 1] + ordered[middle]) / 2
