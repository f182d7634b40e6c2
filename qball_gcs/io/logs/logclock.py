"""Make a usable log clock out of record timestamps that no checksum protects.

A corrupted timestamp still sits in front of a CRC-valid frame (or a valid ULog row), so it has to
be judged by its neighbours. Records are written in time order, so a record's time is trusted when
it is plausible and in order with the records around it: not earlier than the median of the few
before it and not later than the median of the few after it. Medians make that hold even next to
another bad value, and the test needs no assumption about rates, so it suits a dense tlog and a
sparse ULog topic alike; a genuine gap in the recording is in order and passes. Untrusted times are
replaced by the previous trusted one, and the clock never runs backwards: a step back of the
recording machine's clock becomes a zero-length step, so the log keeps its real durations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Plausible recording times: 2000-01-01 .. 2100-01-01 [Unix us].
MIN_PLAUSIBLE_US = 946_684_800_000_000
MAX_PLAUSIBLE_US = 4_102_444_800_000_000
_NEIGHBOURS = 5  # records on each side whose median a record must be in order with
_EDGE_GAP_S = 60.0
_ORDER_SLACK_S = 5e-3  # out of order by less than this is writer jitter, not damage
_BACKWARDS_S = 1e-3  # steps back smaller than this are resolution noise (QGC writes ms)


@dataclass(frozen=True)
class LogClock:
    """t_s: the cleaned time of each record [s, Unix for a tlog], non-decreasing, shape (n,).

    trusted: which records' own timestamps were used, shape (n,). absurd: outside the plausible
    range; rejected: plausible values that disagree with their neighbours; backwards: trusted
    steps that went back by more than a millisecond.
    """

    t_s: np.ndarray
    trusted: np.ndarray
    absurd: int
    rejected: int
    backwards: int

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) else 0.0


def window_mask(t_s: np.ndarray, t0_s: float, from_s: float | None, to_s: float | None):
    """Which times t_s fall in [from_s, to_s] seconds after t0_s (None: open on that side)."""
    rel = t_s - t0_s
    mask = np.ones(len(rel), dtype=bool)
    if from_s is not None:
        mask &= rel >= from_s
    if to_s is not None:
        mask &= rel <= to_s
    return mask


def clean_times(
    t_us: np.ndarray, min_us: int = MIN_PLAUSIBLE_US, max_us: int = MAX_PLAUSIBLE_US
) -> LogClock:
    """Judge every raw record timestamp [us, int64, shape (n,)] and build the log clock.

    min_us, max_us: the plausible range (default: Unix time 2000..2100, for tlogs).
    """
    n = len(t_us)
    if n == 0:
        empty = np.zeros(0)
        return LogClock(empty, np.zeros(0, dtype=bool), 0, 0, 0)
    plausible = (t_us >= min_us) & (t_us <= max_us)
    t = t_us.astype(np.float64) * 1e-6
    trusted = plausible.copy()
    if plausible.any():
        filled = _forward_fill(t, plausible)
        before, after = _neighbour_medians(filled)
        trusted &= ~(filled < before - _ORDER_SLACK_S) & ~(filled > after + _ORDER_SLACK_S)
        trusted &= ~_edge_outliers(filled)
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


def _neighbour_medians(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median of the 5 values before and of the 5 after each element.

    Missing neighbours at the ends count as -inf before and +inf after, so the ends are judged
    more leniently (see _edge_outliers). Vectorised median-of-5 network: no sorting.
    """
    n = len(t)
    padded = np.concatenate((np.full(5, -np.inf), t, np.full(5, np.inf)))
    before = _median5(*(padded[j : j + n] for j in range(5)))
    after = _median5(*(padded[j : j + n] for j in range(6, 11)))
    return before, after


def _median5(a, b, c, d, e):
    low = np.maximum(np.minimum(a, b), np.minimum(c, d))  # not the smallest of a..d
    high = np.minimum(np.maximum(a, b), np.maximum(c, d))  # not the largest of a..d
    return np.maximum(np.minimum(e, low), np.minimum(np.maximum(e, low), high))


def _edge_outliers(t: np.ndarray) -> np.ndarray:
    """The first and last few records, far (over a minute and 100 typical steps) from the
    median of their end of the log: the order test alone lets a low first or high last pass."""
    n = len(t)
    bad = np.zeros(n, dtype=bool)
    k = min(n, 2 * _NEIGHBOURS + 1)
    if n < 3:
        return bad
    typical_step = float(np.median(np.abs(np.diff(t)))) if n > 1 else 0.0
    limit = max(_EDGE_GAP_S, 100.0 * typical_step)
    for ends in (slice(0, k), slice(n - k, n)):
        chunk = t[ends]
        bad[ends] |= np.abs(chunk - np.median(chunk)) > limit
    return bad


def _forward_fill(values: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Replace values where keep is False by the last kept one (the first kept one at the start)."""
    index = np.where(keep, np.arange(len(values)), -1)
    np.maximum.accumulate(index, out=index)
    first = int(np.argmax(keep))
    index[index < 0] = first
    return values[index]


_HEAD_RECORDS = 65536  # the first batch, whose median step stands for the log's at the edges
_HOLD = 2 * _NEIGHBOURS + 1  # records held back: their next neighbours, or the log's last few
_EMPTY = np.zeros(0)


class StreamClock:
    """`clean_times` for a log read piece by piece, in memory bounded by the largest piece.

    push(raw t_us of the next records) returns the cleaned times [s] of the records that are now
    settled, in order: a record waits for its next five neighbours, and the last eleven wait
    for the end of the log (finish() returns the rest), as do the first `head_records`: the
    median step that judges the log's first and last records is that of this first batch (the
    whole log when it is shorter: then the result is clean_times' to the bit). Records before
    the first trusted time wait for it (their time is that one): a log with no trustworthy time
    at all is held whole. Counters as in LogClock.
    """

    def __init__(
        self, min_us: int = MIN_PLAUSIBLE_US, max_us: int = MAX_PLAUSIBLE_US,
        head_records: int = _HEAD_RECORDS,
    ):  # fmt: skip
        self._min_us, self._max_us = min_us, max_us
        self._head = max(head_records, 2 * _HOLD + 1)
        self._raw: list[np.ndarray] = []
        self._n_raw = 0
        self._ctx = np.full(_NEIGHBOURS, -np.inf)  # filled times of the 5 records before
        self._last_plausible: float | None = None
        self._last_good: float | None = None
        self._good0 = 0.0
        self._cum = 0.0  # the clock's advance so far, summed as clean_times sums it
        self._limit: float | None = None
        self.done = 0  # records settled
        self.absurd = self.rejected = self.backwards = 0

    def push(self, t_us: np.ndarray) -> np.ndarray:
        if len(t_us):
            self._raw.append(np.asarray(t_us, dtype=np.int64))
            self._n_raw += len(t_us)
        if self.done == 0 and self._n_raw < self._head:
            return _EMPTY
        return self._settle(final=False)

    def finish(self) -> np.ndarray:
        return self._settle(final=True)

    def _settle(self, final: bool) -> np.ndarray:  # noqa: C901 - clean_times, step by step
        if not self._raw:
            return _EMPTY
        raw = np.concatenate(self._raw) if len(self._raw) != 1 else self._raw[0]
        self._raw = [raw] if len(raw) else []
        n = len(raw)
        m = n if final else n - _HOLD  # records settled now
        if m <= 0:
            return _EMPTY
        plausible = (raw >= self._min_us) & (raw <= self._max_us)
        t = raw.astype(np.float64) * 1e-6
        carry = self._last_plausible
        if carry is None:
            if not plausible.any():
                return self._untrusted(n, plausible) if final else _EMPTY
            carry = float(t[np.argmax(plausible)])
        filled = _fill_from(t, plausible, carry)
        tail = np.full(_NEIGHBOURS, np.inf) if final else _EMPTY
        padded = np.concatenate((self._ctx, filled, tail))
        before = _median5(*(padded[j : j + m] for j in range(_NEIGHBOURS)))
        after = _median5(*(padded[j : j + m] for j in range(_NEIGHBOURS + 1, 2 * _NEIGHBOURS + 1)))
        f = filled[:m]
        trusted = plausible[:m] & ~(f < before - _ORDER_SLACK_S) & ~(f > after + _ORDER_SLACK_S)
        limit = self._limit
        if limit is None:
            step = float(np.median(np.abs(np.diff(filled)))) if n > 1 else 0.0
            limit = max(_EDGE_GAP_S, 100.0 * step)
        total = self.done + n  # records known so far (the log's length when final)
        k = min(total, 2 * _NEIGHBOURS + 1)
        if total >= 3:
            if self.done == 0:
                trusted[:k] &= ~(np.abs(f[:k] - np.median(f[:k])) > limit)
            if final:
                trusted[m - k :] &= ~(np.abs(f[m - k :] - np.median(f[m - k :])) > limit)
        good_carry = self._last_good
        if good_carry is None:
            if not trusted.any():
                return self._untrusted(n, plausible) if final else _EMPTY
            good_carry = self._good0 = float(t[np.argmax(trusted)])
        good = _fill_from(t[:m], trusted, good_carry)
        previous = good[0] if self._last_good is None else self._last_good
        steps = np.diff(np.concatenate(([previous], good)))
        self.backwards += int(np.count_nonzero(steps[trusted] < -_BACKWARDS_S))
        cum = np.cumsum(np.concatenate(([self._cum], np.clip(steps, 0.0, None))))[1:]
        # commit: the held records are judged again with the next ones
        self._limit, self._cum, self._last_good = limit, float(cum[-1]), float(good[-1])
        self._last_plausible = float(filled[m - 1])
        self._ctx = padded[m : m + _NEIGHBOURS]
        n_plausible = int(np.count_nonzero(plausible[:m]))
        self.absurd += m - n_plausible
        self.rejected += n_plausible - int(np.count_nonzero(trusted))
        self.done += m
        self._raw = [raw[m:]] if m < n else []
        return self._good0 + cum

    def _untrusted(self, n: int, plausible: np.ndarray) -> np.ndarray:
        """The end of a log none of whose times can be trusted: record order, zero duration."""
        n_plausible = int(np.count_nonzero(plausible))
        self.absurd += n - n_plausible
        self.rejected += n_plausible
        self.done += n
        self._raw = []
        return np.zeros(n)


def _fill_from(values: np.ndarray, keep: np.ndarray, carry: float) -> np.ndarray:
    """Forward fill as _forward_fill, the values before the first kept one being `carry`."""
    index = np.where(keep, np.arange(len(values)), -1)
    np.maximum.accumulate(index, out=index)
    return np.where(index >= 0, values[np.maximum(index, 0)], carry)
