"""Rotor fault detection, isolation and identification from the UKF's loss estimates.

Paper section III.C: healthy rotors have estimates w_i near 0 and a deviation from 0 indicates a
fault. Detection is a one-sided CUSUM per rotor over vehicle time,

    S_i <- max(0, S_i + (w_i - drift) * dt),   alarm when S_i > threshold_s,

so an estimate must stay above `drift` long enough to gather `threshold_s` (units of w times
seconds). `drift` sets the smallest loss worth reacting to (about half of it is the usual choice);
`threshold_s` is the false-alarm trade-off: larger means rarer false alarms and a later detection
(delay ~ threshold_s / (w - drift) after the estimate has risen). Isolation is the rotor whose
statistic crossed. Identification follows detection: the loss is declared identified when, over
the last `ident_window_s` of vehicle time, its estimate varies by at most `ident_spread` and the
filter's standard deviation is at most `ident_sigma_max`; the reported w is the window mean. An
alarm whose estimate settles back below `drift` is never identified (a transient, e.g. a model
mismatch while taking off: start feeding the monitor once the vehicle is airborne).

Pure: no I/O, no clocks; every event carries the vehicle time of the estimate that caused it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

N_ROTORS = 4


class MonitorTuning(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    drift: float = Field(0.1, gt=0, lt=1, description="w below this never accumulates")
    threshold_s: float = Field(0.01, gt=0, description="CUSUM alarm level [w * s]")
    max_dt_s: float = Field(0.1, gt=0, description="a longer gap between estimates counts as this")
    ident_window_s: float = Field(0.5, gt=0, description="stability window [s]")
    # 0.05, not 0.03: once the fault is isolated (single-fault hypothesis) the upset the loss
    # causes goes to that rotor's estimate alone, which then wanders by more than 0.03 for
    # seconds (Fig 2 in lockstep, 4 seeds: identified 2.0-9.2 s after detection at 0.03, 0.6-1.3 s
    # at 0.05, w within 0.01 of 0.4 either way).
    ident_spread: float = Field(0.05, gt=0, description="largest max - min of w in the window")
    ident_sigma_max: float = Field(0.05, gt=0, description="largest filter sigma of w")

    @model_validator(mode="after")
    def _window_needs_samples(self) -> MonitorTuning:
        if self.max_dt_s > self.ident_window_s:
            raise ValueError("max_dt_s must not exceed ident_window_s")
        return self


@dataclass(frozen=True)
class FaultDetected:
    """A loss of effectiveness on `rotor` (1..4) was detected at vehicle time `t_vehicle_s`."""

    rotor: int
    t_vehicle_s: float


@dataclass(frozen=True)
class FaultIdentified:
    """The loss on `rotor` is `w` (0..1) with standard deviation `sigma`, stable since then."""

    rotor: int
    w: float
    sigma: float
    t_vehicle_s: float


FaultEvent = FaultDetected | FaultIdentified


def fault_event(record: dict) -> FaultEvent | None:
    """The typed event of a pipeline record (`fault_detected`, `fault_identified`), else None."""
    if record["event"] == "fault_detected":
        return FaultDetected(record["rotor"], record["t_vehicle_s"])
    if record["event"] == "fault_identified":
        return FaultIdentified(record["rotor"], record["w"], record["sigma"], record["t_vehicle_s"])
    return None


class FaultMonitor:
    """Feed it the estimator's output in time order; it returns the events each step raised."""

    def __init__(self, tuning: MonitorTuning | None = None):
        self.tuning = tuning or MonitorTuning()
        self._cusum = [0.0] * N_ROTORS
        self._t_s: float | None = None
        self._detected: dict[int, FaultDetected] = {}
        self._identified: dict[int, FaultIdentified] = {}
        self._windows: dict[int, deque[tuple[float, float]]] = {}

    @property
    def statistic(self) -> np.ndarray:
        """Current CUSUM statistic per rotor [w * s], shape (4,)."""
        return np.array(self._cusum)

    @property
    def detected(self) -> dict[int, FaultDetected]:
        return dict(self._detected)

    @property
    def identified(self) -> dict[int, FaultIdentified]:
        return dict(self._identified)

    def observe(self, estimate) -> tuple[FaultEvent, ...]:
        """Step on an `ukf.Estimate` (anything with t_s, loss, loss_sigma)."""
        return self.step(estimate.t_s, estimate.loss, estimate.loss_sigma)

    def step(self, t_s: float, loss, loss_sigma) -> tuple[FaultEvent, ...]:
        """One estimate at vehicle time `t_s`: losses w1..w4 and their sigmas, shape (4,) each.

        An estimate not later than the previous one is ignored (no events).
        """
        t_s = float(t_s)
        if self._t_s is not None and t_s <= self._t_s:
            return ()
        dt = 0.0 if self._t_s is None else min(t_s - self._t_s, self.tuning.max_dt_s)
        self._t_s = t_s
        # plain floats: on four values, numpy's per-call cost is most of the monitor's
        loss = loss.tolist() if isinstance(loss, np.ndarray) else [float(v) for v in loss]
        drift, threshold = self.tuning.drift, self.tuning.threshold_s
        self._cusum = [_not_below_zero(s + (e - drift) * dt)
                       for s, e in zip(self._cusum, _excess(loss), strict=True)]  # fmt: skip
        events: list[FaultEvent] = []
        c = self._cusum
        if c[0] > threshold or c[1] > threshold or c[2] > threshold or c[3] > threshold:
            self._detect(t_s, threshold, events)
        for rotor, window in self._windows.items():  # empty until a rotor alarms
            if rotor in self._identified:
                continue
            sigma = float(loss_sigma[rotor - 1])
            identified = self._identify(rotor, window, t_s, loss[rotor - 1], sigma)
            if identified is not None:
                self._identified[rotor] = identified
                events.append(identified)
        return tuple(events)

    def _detect(self, t_s: float, threshold: float, events: list) -> None:
        # strongest first (a stable sort), so a simultaneous crossing lists the likely rotor first
        for i in sorted(range(N_ROTORS), key=lambda i: -self._cusum[i]):
            rotor = i + 1
            if self._cusum[i] > threshold and rotor not in self._detected:
                self._detected[rotor] = FaultDetected(rotor, t_s)
                self._windows[rotor] = deque()
                events.append(self._detected[rotor])

    @property
    def any_detected(self) -> bool:
        """True once any rotor has alarmed (cheaper than `detected`, which copies)."""
        return bool(self._detected)

    def _identify(self, rotor, window, t_s, w, sigma) -> FaultIdentified | None:
        window.append((t_s, float(w)))
        while window and window[0][0] < t_s - self.tuning.ident_window_s:
            window.popleft()
        t_first = self._detected[rotor].t_vehicle_s
        if t_s - t_first < self.tuning.ident_window_s:
            return None  # the window does not yet span the required time after detection
        values = np.array([v for _, v in window])
        if np.ptp(values) > self.tuning.ident_spread or sigma > self.tuning.ident_sigma_max:
            return None
        if np.mean(values) < self.tuning.drift:
            return None  # settled back to healthy: a transient, not a loss to plan around
        return FaultIdentified(rotor, float(np.mean(values)), float(sigma), t_s)


def _excess(loss: list[float]) -> list[float]:
    """Each rotor's loss above the mean of the other three: one rotor losing thrust stands out,
    a loss that reads the same on every rotor (a collective thrust the model does not explain,
    e.g. an input change between two 10 Hz samples) is no single-rotor fault. Summed from 0.0
    in order, as numpy sums four values."""
    total = 0.0 + loss[0] + loss[1] + loss[2] + loss[3]
    return [w - max((total - w) / (N_ROTORS - 1), 0.0) for w in loss]


def _not_below_zero(value: float) -> float:
    """max(0, value) as numpy's maximum takes it: a NaN stays NaN (it is no alarm either)."""
    return value if value > 0.0 or value != value else 0.0
