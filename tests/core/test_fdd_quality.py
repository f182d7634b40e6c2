"""Telemetry quality (core/fdd/quality.py) against streams whose loss, gaps, reordering and
duplicates are known by construction."""

from __future__ import annotations

import math
import random

import pytest

from qball_gcs.core.fdd.quality import QualityTuning, TelemetryQuality

STREAMS = ("pwm", "position", "attitude", "imu")


def _feed_all(quality, stamps_by_stream):
    for t_s, stream in sorted((t, s) for s, ts in stamps_by_stream.items() for t in ts):
        quality.arrived(stream, t_s)


def test_a_clean_50_hz_link_is_good_and_not_degraded():
    quality = TelemetryQuality(STREAMS)
    _feed_all(quality, {s: [k * 0.02 for k in range(200)] for s in STREAMS})
    verdict = quality.verdict(199 * 0.02)
    assert verdict.ok and not quality.degraded(verdict)
    assert verdict.figures["pwm"]["rate_hz"] == pytest.approx(50.0)
    assert verdict.figures["pwm"]["loss"] == pytest.approx(0.0, abs=0.01)


def test_every_fourth_input_lost_reads_as_25_percent_and_degraded():
    quality = TelemetryQuality(STREAMS)
    stamps = {s: [k * 0.02 for k in range(200)] for s in STREAMS}
    stamps["pwm"] = [k * 0.02 for k in range(200) if k % 4 != 1]
    _feed_all(quality, stamps)
    verdict = quality.verdict(199 * 0.02)
    assert verdict.figures["pwm"]["loss"] == pytest.approx(0.25, abs=0.02)
    assert verdict.figures["pwm"]["rate_hz"] == pytest.approx(50.0)  # nominal, not received
    assert verdict.ok and quality.degraded(verdict)


def test_half_the_inputs_lost_is_too_poor():
    quality = TelemetryQuality(STREAMS)
    stamps = {s: [k * 0.02 for k in range(200)] for s in STREAMS}
    rng = random.Random(3)
    stamps["pwm"] = [k * 0.02 for k in range(200) if rng.random() >= 0.6]  # 60 % lost
    _feed_all(quality, stamps)
    verdict = quality.verdict(199 * 0.02)
    assert not verdict.ok and "pwm stream loses" in verdict.reason
    assert verdict.figures["pwm"]["rate_hz"] == pytest.approx(50.0)
    assert verdict.figures["pwm"]["loss"] == pytest.approx(0.6, abs=0.1)


def test_a_silent_stream_is_a_gap_and_the_loss_restarts_after_it():
    quality = TelemetryQuality(STREAMS, QualityTuning(max_gap_s=0.3))
    stamps = {s: [k * 0.02 for k in range(100)] for s in STREAMS}
    stamps["position"] = [k * 0.02 for k in range(100) if not 50 <= k < 75]  # 1.0-1.5 s silent
    _feed_all(quality, {s: [t for t in ts if t <= 1.4] for s, ts in stamps.items()})
    during = quality.verdict(1.4)
    assert not during.ok and "position stream has a gap of 0.42 s" in during.reason
    quality.reset()
    _feed_all(quality, stamps)
    after = quality.verdict(99 * 0.02)
    assert after.ok, after.reason  # the gap has ended; what came after it is complete
    assert after.figures["position"]["longest_gap_s"] == pytest.approx(0.52)


def test_reorder_depth_and_duplicates():
    quality = TelemetryQuality(STREAMS)
    for k in range(100):
        quality.arrived("imu", k * 0.02)
        if k >= 5:
            quality.arrived("pwm", (k - 5) * 0.02)  # 0.1 s behind the newest stamp
    assert quality.reorder_depth_s() == pytest.approx(0.1)
    assert quality.arrived("pwm", 0.02) is False  # seen already: a duplicate
    assert quality.counts()["pwm"]["duplicates"] == 1


class _Recomputed:
    """The figures from their definition, recomputed from the whole window at every question:
    the oracle for the intervals TelemetryQuality keeps up to date as samples arrive. The
    window ends at the newest stamp of any stream."""

    def __init__(self, window_s):
        self.window_s, self.stamps, self.newest_s = window_s, [], None

    def arrived(self, t_s, newest_s):
        if t_s in self.stamps:
            return False
        self.stamps = [t for t in sorted([*self.stamps, t_s]) if t >= newest_s - self.window_s]
        return True

    def figures(self, t_s, tuning):
        self.stamps = [t for t in self.stamps if t >= t_s - self.window_s]
        gaps = [b - a for a, b in zip(self.stamps, self.stamps[1:], strict=False)]
        intervals = sorted(g for g in gaps if g > 1e-6)
        near = [g for g in intervals if g <= 1.5 * intervals[0]] if intervals else []
        nominal = near[len(near) // 2] if near else None
        silence_s = max(0.0, t_s - self.stamps[-1]) if self.stamps else 0.0
        longest = max([*gaps, silence_s])
        if nominal is None or len(self.stamps) < 2:
            return nominal, 0.0, longest, silence_s, len(self.stamps)
        limit_s = max(tuning.max_gap_s, tuning.max_gap_intervals * nominal)
        long_gaps = [i for i, g in enumerate(gaps) if g > limit_s]
        since = self.stamps[long_gaps[-1] + 1 if long_gaps else 0 :]
        expected = (max(t_s, self.stamps[-1]) - since[0]) / nominal + 1.0
        return nominal, max(0.0, 1.0 - len(since) / expected), longest, silence_s, len(since)


@pytest.mark.parametrize("seed", range(40))
def test_the_running_figures_equal_the_figures_recomputed_from_the_window(seed):
    """Lost, late, reordered, duplicated and long-silent samples: every figure of every
    stream, after every few arrivals, exactly as recomputed from the window's stamps."""
    rng = random.Random(seed)
    quality = TelemetryQuality(("pwm", "imu"))
    oracles = {s: _Recomputed(quality.tuning.window_s) for s in ("pwm", "imu")}
    t_s, newest_s = 0.0, -math.inf
    for k in range(600):
        t_s += rng.choice([0.0, 0.04, 0.5]) if rng.random() < 0.2 else 0.02
        stream = rng.choice(("pwm", "imu"))
        late_s = rng.random() * 0.3 if rng.random() < 0.2 else 0.0
        stamp_s = round(t_s - (3.0 if rng.random() < 0.03 else late_s), 3)
        newest_s = max(newest_s, stamp_s)
        assert quality.arrived(stream, stamp_s) == oracles[stream].arrived(stamp_s, newest_s)
        if k % 5 == 0:
            for name, oracle in oracles.items():
                figures = quality.stream(name, t_s)
                assert (figures.nominal_interval_s, figures.loss, figures.longest_gap_s,
                        figures.silence_s, figures.samples) == oracle.figures(t_s, quality.tuning)
