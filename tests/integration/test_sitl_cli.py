"""`qball-sitl` as users run it: errors in one line, JSON events, faults on simulated time,
listening mode, signing key files, clean shutdown on SIGINT and SIGTERM."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from integration.mavclient import MavClient
from integration.ports import free_udp_port
from integration.sitl_runner import SitlProcess, sitl_process


@pytest.mark.parametrize(
    "args, message",
    [
        (["--fault", "5:0.4@1"], "rotor"),
        (["--fault", "2:0.4"], "ROTOR:W@SECONDS"),
        (["--out", "tcp:127.0.0.1:5760"], "udpout:HOST:PORT"),
        (["--speedup", "0"], "--speedup"),
        (["--config", "no_such_preset"], "no_such_preset"),
        (["--signing-key", "not-a-key"], "signing key"),
        (["--param", "FS_GCS_ENABLE"], "NAME=VALUE"),
        (["--param", "FS_GCS_ENABLE=1"], "unknown parameter FS_GCS_ENABLE"),  # PX4 style
        (["--style", "ardupilot", "--param", "FS_GCS_ENABLE=9"], "outside [0, 7]"),
    ],
)
def test_user_errors_are_one_line(args, message):
    result = subprocess.run(
        [sys.executable, "-m", "sitl.cli", *args], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("qball-sitl: ") and message in lines[0]
    assert "Traceback" not in result.stderr


def test_json_events_fault_schedule_and_sigint(client):
    args = ["--speedup", "10", "--fault", "2:0.4@1.5", "--out", f"udpout:127.0.0.1:{client.port}"]
    process = SitlProcess(args)
    try:
        started = process.wait_event("started")
        assert started["links"][0]["url"] == f"udpout:127.0.0.1:{client.port}"
        client.connect()
        assert client.command(400, 1.0).result == 0
        assert client.command(176, 1, 4, 3).result == 0
        fault = process.wait_event("fault_injected")
        armed = process.wait_event("armed")
        mode = process.wait_event("mode")
    finally:
        code = process.stop(signal.SIGINT)
    assert code == 0
    assert (fault["rotor"], fault["w"], fault["t_s"], fault["source"]) == (2, 0.4, 1.5, "schedule")
    assert armed["armed"] is True and mode["mode"] == "LOITER"
    stopped = process.events[-1]
    assert stopped["event"] == "stopped" and stopped["received"] >= 3
    assert "stopped at t=" in process.proc.stderr.read()


def test_listening_mode_and_signing_key_file(tmp_path):
    key = bytes(range(32))
    key_file = tmp_path / "key.hex"
    key_file.write_text(key.hex() + "\n")
    port = free_udp_port()
    args = ["--speedup", "5", "--out", f"udpin:127.0.0.1:{port}", "--signing-key", str(key_file)]
    with sitl_process(args) as process:
        client = MavClient(signing_key=key)
        try:
            client.peer = ("127.0.0.1", port)  # it listens: we talk first
            client.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
            heartbeat = client.wait_for("HEARTBEAT", timeout_s=10.0)
            assert heartbeat._signed
            assert client.command(400, 1.0).result == 0
        finally:
            client.close()
        assert process.wait_event("armed")["armed"] is True
    assert process.proc.returncode == 0
