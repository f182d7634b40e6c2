"""The continuous tracking check (core/fdd/tracking.py) on its own; in the pipeline (a pause on
cause model_misfit, the resume, no pause on a fault's transient): tests/test_fdd.py."""

import math
import statistics

import numpy as np
import pytest

from qball_gcs.core.fdd.tracking import TrackingCheck, TrackingTuning

# ---- the pure check ------------------------------------------------------------------------


def _feed(check, times, nis, rate=0.1):
    return [check.observe(t, n, (rate, -rate, rate)) for t, n in zip(times, nis, strict=True)]


def test_a_median_over_the_window_not_a_spike():
    check = TrackingCheck(TrackingTuning(window_s=2.0, max_median_nis_per_dim=5.0))
    times = np.arange(0.0, 4.0, 0.02)
    nis = np.full(times.shape, 0.5)
    nis[(times > 2.5) & (times < 2.8)] = 1e4  # a 0.3 s spike: a fault's transient
    verdicts = _feed(check, times, nis)
    assert all(v.tracking for v in verdicts)
    assert math.isnan(verdicts[50].median_nis_per_dim)  # 1 s in: not judged yet
    assert verdicts[-1].median_nis_per_dim == pytest.approx(0.5)


def test_lost_track_once_most_of_the_window_misses():
    check = TrackingCheck(TrackingTuning(window_s=2.0, max_median_nis_per_dim=5.0))
    times = np.arange(0.0, 6.0, 0.02)
    nis = np.where(times >= 3.0, 50.0, 0.5)
    verdicts = _feed(check, times, nis)
    first = next(t for t, v in zip(times, verdicts, strict=True) if not v.tracking)
    assert 3.9 < first < 4.1  # the median turns when over half of the 2 s window misses
    assert "median NIS" in verdicts[-1].reason and verdicts[-1].median_nis_per_dim == 50.0


@pytest.mark.parametrize("seed", range(5))
def test_the_running_median_is_the_median_of_the_window(seed):
    """The window's sorted values are kept as estimates come and go: its median equals
    statistics.median of the values in the window, for odd and even counts and repeats."""
    rng = np.random.default_rng(seed)
    check = TrackingCheck(TrackingTuning(window_s=0.5, max_median_nis_per_dim=1e9))
    times = np.cumsum(rng.choice([0.01, 0.02, 0.05], size=300))
    values = rng.choice([0.3, 1.0, 2.0], size=300) * rng.choice([1.0, rng.random()], size=300)
    for k, (t_s, nis) in enumerate(zip(times, values, strict=True)):
        verdict = check.observe(t_s, nis, (0.1, 0.1, 0.1))
        window = [v for t, v in zip(times[: k + 1], values[: k + 1], strict=True)
                  if t >= t_s - 0.5]  # fmt: skip
        if check.judged:
            assert verdict.median_nis_per_dim == statistics.median(window)


def test_a_non_physical_rate_is_lost_track_at_once():
    check = TrackingCheck(TrackingTuning(max_body_rate_rad_s=35.0))
    assert check.observe(0.0, 0.5, (0.0, 0.0, 10.0)).tracking
    verdict = check.observe(0.02, 0.5, (0.0, 0.0, -80.0))
    assert not verdict.tracking and verdict.max_body_rate_rad_s == 80.0
    assert not check.observe(0.04, 0.5, (0.0, float("nan"), 0.0)).tracking
