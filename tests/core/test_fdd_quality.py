"""Telemetry quality (core/fdd/quality.py) against streams whose loss, gaps, reordering and
duplicates are known by construction."""

from __future__ import annotations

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
