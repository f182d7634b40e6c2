"""Steady events over radio dropouts, on a shared log that has them: dronekit_flight.tlog (a
real ArduCopter over a 3DR radio, five flights in 1377 s; its position, attitude and IMU streams
fall silent for 0.5-0.6 s now and then). Each gap is one fdd_paused and one fdd_resumed, not a
stop and a start (measured with the tracking check off: qball_x4 loses track on this vehicle);
fdd_started / fdd_stopped come once per flight; with the check on, one model_misfit pause per
flight and no alarm; model_mismatch at most once per episode.
(Before: 20 start / stop pairs and 53 stream_missing.)"""

from __future__ import annotations

import json

import pytest
from conftest import SHARED_LOGS

from qball_gcs.cli.main import main

LOG = SHARED_LOGS / "dronekit_flight.tlog"
pytestmark = [
    pytest.mark.shared,
    pytest.mark.skipif(not LOG.exists(), reason=f"shared log {LOG.name} not found"),
]


def _replay(config: str) -> list[dict]:
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["replay", str(LOG), "--config", config, "--json"]) == 0
    return json.loads(out.getvalue())["events"]


@pytest.fixture(scope="module")
def events():
    return _replay("qball_x4")


@pytest.fixture(scope="module")
def untracked_events(tmp_path_factory):
    """With the tracking check off: the estimator then runs across every gap of the log (with
    it, each flight pauses on a misfit 2-4 s after lift-off, and the gaps after are silent)."""
    from importlib.resources import files

    preset = files("qball_gcs").joinpath("config/presets/qball_x4.toml").read_text()
    path = tmp_path_factory.mktemp("config") / "qball_x4_untracked.toml"
    path.write_text(preset + "\n[fdd.tracking]\nwindow_s = 0.0\n")
    return _replay(str(path))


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


def test_each_gap_is_one_pause_and_one_resume(untracked_events):
    runs = _runs(untracked_events)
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
    assert len([e for e in untracked_events if e["event"] == "stream_missing"]) <= 12


def test_model_mismatch_at_most_once_per_episode(events):
    """On this log the model loses track and diagnosis pauses (model_misfit) before any alarm,
    so no mismatch is expected; whether one came used to depend on rounding (an estimator that
    had lost track). Any there is must be well formed, one per episode. The episode's
    aggregation itself: tests/test_fdd.py::test_model_mismatch_is_one_event_per_episode..."""
    mismatches = [e for e in events if e["event"] == "model_mismatch"]
    for e in mismatches:
        assert e["count"] >= 1 and e["t_start_s"] <= e["t_end_s"] and len(e["rotors"]) >= 2
    starts = [e["t_start_s"] for e in mismatches]
    assert len(set(starts)) == len(starts)


def test_no_alarm_once_the_estimator_has_lost_track(events):
    """qball_x4 passes the fit check at each lift-off, then loses track (median NIS per value
    6-330 over 2 s, estimated yaw rates to 80 rad/s). Each flight pauses once with cause
    model_misfit, and nothing is raised: before the tracking check, rotor 2 was "detected" at
    237.4 s, 0.7 s after the filter had lost track, and rotors 1, 3, 4 at 413 s."""
    misfits = [e for e in events if e["event"] == "fdd_paused" and e["cause"] == "model_misfit"]
    assert len(misfits) == 5  # one per flight: the retries that still miss stay in that pause
    for e in misfits:
        assert e["median_nis_per_dim"] > 5.0 or e["max_body_rate_rad_s"] > 35.0
        assert e["reason"] and "telemetry" in e
    first = misfits[0]["t_vehicle_s"]
    assert 232.4 < first < 237.4  # before the old rotor 2 alarm
    assert not [e for e in events if e["event"] in ("fault_detected", "fault_identified")]
    assert not [e for e in events if e["event"] == "model_mismatch"]
