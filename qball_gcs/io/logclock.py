"""Make a usable log clock out of tlog record timestamps, which no checksum protects.

A corrupted timestamp still sits in front of a CRC-valid frame, so it has to be judged against its
neighbours: a record's time is trusted when it is a plausible Unix time and close to the running
median of the records around it (a single wild value cannot move a median). Untrusted times are
replaced by the previous trusted one, and the clock never runs backwards: steps back (a clock reset
of the recording machine) are taken as zero-length steps, so the log keeps its real durations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter

# Plausible recording times: 2000-01-01 .. 2100-01-01 [Unix us].
MIN_PLAUSIBLE_US = 946_684_800_000_000
MAX_PLAUSIBLE_US = 4_102_444_800_000_000
_WINDOW = 17  # records in the running median (8 either side)
_MIN_TOLERANCE_S = 2.0  # always accept this much scatter around the median
_MAD_FACTOR = 6.0  # and this many running median absolute deviations
_BACKWARDS_S = 1e-3  # steps back smaller than this are resolution noise (QGC writes ms)


@dataclass(frozen=True)
class LogClock:
    """t_s: the cleaned log time of each record [Unix s], non-decreasing, shape (n,).

    trusted: which records' own timestamps were used, shape (n,). absurd: outside 2000..2100 or
    before the epoch; rejected: plausible values that disagree with their neighbours; backwards:
    trusted steps that went back by more than a millisecond.
    """

    t_s: np.ndarray
    trusted: np.ndarray
    absurd: int
    rejected: int
    backwards: int

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) else 0.0


def clean_times(t_us: np.ndarray) -> LogClock:
    """Judge every raw record timestamp [Unix us, int64, shape (n,)] and build the log clock."""
    n = len(t_us)
    if n == 0:
        empty = np.zeros(0)
        return LogClock(empty, np.zeros(0, dtype=bool), 0, 0, 0)
    plausible = (t_us >= MIN_PLAUSIBLE_US) & (t_us <= MAX_PLAUSIBLE_US)
    t = t_us.astype(np.float64) * 1e-6
    trusted = plausible.copy()
    if plausible.any():
        # Absurd values would drag nothing in a median, but replace them by a plausible neighbour
        # so that a long absurd run cannot become the median.
        filled = _forward_fill(t, plausible)
        median = median_filter(filled, size=_WINDOW, mode="nearest")
        deviation = np.abs(filled - median)
        mad = median_filter(deviation, size=_WINDOW, mode="nearest")
        trusted &= deviation <= np.maximum(_MIN_TOLERANCE_S, _MAD_FACTOR * mad)
    if not trusted.any():
        # No usable time at all: keep record order, zero duration.
        return LogClock(np.zeros(n), trusted, int(n - plausible.sum()), int(plausible.sum()), 0)
    good = _forward_fill(t, trusted)
    steps = np.diff(good)
    backwards = int(np.count_nonzero(steps[trusted[1:]] < -_BACKWARDS_S))
    t_s = good[0] + np.concatenate(([0.0], np.cumsum(np.clip(steps, 0.0, None))))
    return LogClock(
        t_s=t_s,
        trusted=trusted,
        absurd=int(n - plausible.sum()),
        rejected=int(plausible.sum() - trusted.sum()),
        backwards=backwards,
    )


def _forward_fill(values: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Replace values where keep is False by the last kept one (the first kept one at the start)."""
    index = np.where(keep, np.arange(len(values)), -1)
    np.maximum.accumulate(index, out=index)
    first = int(np.argmax(keep))
    index[index < 0] = first
    return values[index]
