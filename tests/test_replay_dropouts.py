"""Steady events over radio dropouts, on a shared log that has them: dronekit_flight.tlog (a
real ArduCopter over a 3DR radio, five flights in 1377 s; its position, attitude and IMU streams
fall silent for 0.5-0.6 s now and then). Each gap is one fdd_paused and one fdd_resumed, not a
stop and a start; fdd_started / fdd_stopped come once per flight; model_mismatch once per
episode with its count, start and end. (Before: 20 start / stop pairs and 53 stream_missing.)"""

from __future__ import annotations

import json

import pytest
from conftest import SHARED_LOGS

from qball_gcs.cli.main import main

LOG = SHARED_LOGS / "dronekit_flight.tlog"
pytestmark = pytest.mark.skipif(not LOG.exists(), reason=f"shared log {LOG.name} not found")


@pytest.fixture(scope="module")
def events():
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["replay", str(LOG), "--config", "qball_x4", "--json"]) == 0
    return json.loads(out.getvalue())["events"]


def _runs(events):
    """The events between each fdd_started and its fdd_stopped."""
    runs, current = [], None
    for event in events:
        if event["event"] == "fdd_started":
            assert current is None, "started twice without a stop"
            current = []
        elif event["event"] == "fdd_stopped":
            assert current is not None, "stopped without a start"
            runs.append(current)
            current = None
        elif current is not None:
            current.append(event)
    return runs


def test_each_gap_is_one_pause_and_one_resume(events):
    runs = _runs(events)
    assert len(runs) == 5  # the log's five flights, one run each
    pauses = 0
    for run in runs:
        kinds = [e["event"] for e in run if e["event"] in ("fdd_paused", "fdd_resumed")]
        assert kinds == ["fdd_paused", "fdd_resumed"] * (len(kinds) // 2), kinds
        pauses += len(kinds) // 2
        for paused in (e for e in run if e["event"] == "fdd_paused"):
            assert paused["reason"] and paused["cause"] in ("stream_gap", "telemetry_poor")
            assert "telemetry" in paused  # the measured figures
        for resumed in (e for e in run if e["event"] == "fdd_resumed"):
            assert resumed["paused_s"] > 0.0
    assert pauses >= 10
    assert len([e for e in events if e["event"] == "stream_missing"]) <= 12


def test_model_mismatch_once_per_episode_with_its_count(events):
    mismatches = [e for e in events if e["event"] == "model_mismatch"]
    assert mismatches
    for e in mismatches:
        assert e["count"] >= 1 and e["t_start_s"] <= e["t_end_s"] and len(e["rotors"]) >= 2
    starts = [e["t_start_s"] for e in mismatches]
    assert len(set(starts)) == len(starts)
