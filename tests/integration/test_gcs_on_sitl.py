"""End to end: `qball-gcs connect` flies the Fig 1(a) mission on `qball-sitl`, both as users
run them (two processes, loopback UDP, the vehicle at speed-up 4), in both styles."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.integration.ports import free_udp_port
from tests.integration.sitl_runner import sitl_process


@pytest.mark.parametrize("style, offboard_mode", [("px4", "OFFBOARD"), ("ardupilot", "GUIDED")])
def test_qball_gcs_flies_fig1a_on_qball_sitl(style, offboard_mode):
    port = free_udp_port()
    args = ["--style", style, "--speedup", "4", "--out", f"udpout:127.0.0.1:{port}"]
    with sitl_process(args) as sitl:
        gcs = subprocess.run(
            [
                sys.executable, "-m", "qball_gcs.cli", "connect", f"udp:127.0.0.1:{port}",
                "--mission", "fig1a", "--no-log", "--json-events",
            ],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        events = [json.loads(line) for line in gcs.stdout.splitlines() if line.startswith("{")]
        sitl_events = list(sitl.events)
    assert gcs.returncode == 0, gcs.stderr
    done = [e for e in events if e["event"] == "mission_complete"]
    assert done and all(leg["error_m"] < 0.05 for leg in done[0]["legs"])
    assert done[0]["bad_packets"] == 0
    modes = [e["mode"] for e in sitl_events if e["event"] == "mode"]
    assert offboard_mode in modes and modes[-1] == "LAND"
    assert [e["armed"] for e in sitl_events if e["event"] == "armed"] == [True, False]
