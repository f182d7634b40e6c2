"""A companion's death mid-leg: `qball-gcs connect` killed with SIGKILL (no chance to land), and
the vehicle's own failsafe brings it down, as each autopilot would. ArduCopter style: the GCS
failsafe (FS_GCS_ENABLE=1) after FS_GCS_TIMEOUT without heartbeats from system 255, RTL home and
land. PX4 style: the offboard-loss failsafe, hold then land. Observed as a ground station would:
qball-sitl's events, and its STATUSTEXT and positions on a second link."""

from __future__ import annotations

import math
import os
import signal
import time

import pytest

from integration.conftest import sitl_process
from integration.mavclient import MavClient
from integration.ports import free_udp_port
from integration.test_connect_sitl import gcs_process

# qball-gcs sends its heartbeat at 1 Hz of wall time: at 2.5x that is every 2.5 s of the
# vehicle's time, well inside FS_GCS_TIMEOUT (5 s) even on a loaded machine. A modest speed-up
# keeps the setpoint stream in time too.
SPEEDUP = 2.5


def _fly_and_kill(tmp_path, style: str, params: list[str]):
    watch = MavClient()
    port = free_udp_port()
    sitl_args = ["--out", f"udpout:127.0.0.1:{port}", "--out", f"udpout:127.0.0.1:{watch.port}",
                 "--speedup", f"{SPEEDUP:g}", "--style", style, *params]  # fmt: skip
    gcs_args = ["connect", f"udp:127.0.0.1:{port}", "--json-events", "--timeout", "30",
                "--log-dir", str(tmp_path), "--mission", "fig1a"]  # fmt: skip
    try:
        with sitl_process(sitl_args) as sitl, gcs_process(gcs_args) as gcs:
            deadline = time.monotonic() + 120
            while not any(e.get("leg") == "leg 1" for e in gcs.named("leg_started")):
                assert time.monotonic() < deadline, [e["event"] for e in gcs.events]
                assert gcs.proc.poll() is None, gcs.proc.stderr.read()
                watch.poll(0.05)
            watch.poll(0.5)  # a little into the leg
            os.kill(gcs.proc.pid, signal.SIGKILL)
            gcs.proc.wait(timeout=10)
            deadline = time.monotonic() + 90
            while not any(e["event"] == "armed" and not e["armed"] for e in sitl.events):
                assert time.monotonic() < deadline, sitl.events[-5:]
                watch.poll(0.1)
            watch.poll(0.5)
            events = list(sitl.events)
        return events, watch.received
    finally:
        watch.close()


def _texts(messages) -> list[str]:
    return [m.text for m in messages if m.get_type() == "STATUSTEXT"]


def _last_position(messages):
    return [m for m in messages if m.get_type() == "LOCAL_POSITION_NED"][-1]


def test_ardupilot_gcs_failsafe_returns_home_and_lands(tmp_path):
    events, messages = _fly_and_kill(tmp_path, "ardupilot", ["--param", "FS_GCS_ENABLE=1"])
    failsafes = [e for e in events if e["event"] == "failsafe"]
    assert [(e["reason"], e["action"]) for e in failsafes] == [("gcs", "RTL")]
    assert "GCS Failsafe" in _texts(messages)
    modes = [e["mode"] for e in events if e["event"] == "mode"]
    assert modes[-1] == "RTL" and "GUIDED" in modes
    disarmed = [e for e in events if e["event"] == "armed" and not e["armed"]]
    assert disarmed[-1]["reason"] == "landed"
    heights = [-m.z for m in messages if m.get_type() == "LOCAL_POSITION_NED"]
    assert max(heights) > 0.5  # RTL's climb (the mission flies at 0.3 m): not a LAND in place
    final = _last_position(messages)
    assert math.hypot(final.x, final.y) < 0.2  # home, not where the leg was cut
    assert final.z == pytest.approx(0.0, abs=0.05)  # on the ground


def test_px4_offboard_loss_holds_then_lands(tmp_path):
    events, messages = _fly_and_kill(tmp_path, "px4", [])
    failsafes = [e for e in events if e["event"] == "failsafe"]
    assert [(e["reason"], e["action"]) for e in failsafes] == [
        ("offboard_loss", "LOITER"),
        ("offboard_loss", "LAND"),
    ]
    texts = _texts(messages)
    assert "Failsafe: offboard lost, hold" in texts and "Failsafe: offboard lost, landing" in texts
    disarmed = [e for e in events if e["event"] == "armed" and not e["armed"]]
    assert disarmed[-1]["reason"] == "landed"
    final = _last_position(messages)
    assert final.z == pytest.approx(0.0, abs=0.05)
    assert -1.5 < final.x < -0.05  # landed where it held, part way along the 1.5 m leg south
