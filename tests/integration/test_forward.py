"""`qball-gcs connect --forward`: an operator's ground station beside qball-gcs on qball-sitl.

MAVProxy (a GCS we did not write) on a forward sees the vehicle, qball-gcs's onboard-controller
heartbeat (component 191) and its status texts, and takes the vehicle over with `mode LOITER`:
the vehicle obeys, qball-gcs stops streaming and exits 6 (pilot_override). A plain pymavlink
socket as the forward checks the routing both ways (its parameter read answered by the vehicle,
its garbage counted and dropped) and the rotor-loss estimate arriving as NAMED_VALUE_FLOAT.
"""

from __future__ import annotations

import threading
import time

import pytest
from pymavlink import mavutil

from integration.conftest import sitl_process
from integration.mavproxy_driver import MavproxyProcess
from integration.ports import free_udp_port
from integration.test_connect_sitl import gcs_process, read_tlog
from qball_gcs.shared.urls import parse_url

ONBOARD_CONTROLLER = 18  # MAV_TYPE
ARDUCOPTER_LOITER = 5  # custom_mode
SETPOINT = "SET_POSITION_TARGET_LOCAL_NED"
# A short hop (0.5 m under the 10 deg pitch limit: 3.15 s) with 1 s of settling, to keep these
# flights short at the modest speed-ups fault diagnosis and a loaded machine allow.
SHORT_MISSION = """
name = "hop"
vehicle = "qball_x4"
altitude_m = 0.3
settle_s = 1.0
[limits]
theta_max_deg = 10.0
u_max = 0.05
[[legs]]
north_m = -0.5
east_m = 0.0
"""
HOP_SETTLING_S = 3.15


def _connect_args(vehicle_port: int, forward_port: int, log_dir) -> list[str]:
    mission = log_dir / "hop.toml"
    mission.write_text(SHORT_MISSION)
    return [
        "connect", f"udp:127.0.0.1:{vehicle_port}", "--forward", f"udpout:127.0.0.1:{forward_port}",
        "--json-events", "--timeout", "30", "--log-dir", str(log_dir), "--mission", str(mission),
    ]  # fmt: skip


def _ours(message) -> bool:
    return (message.get_srcSystem(), message.get_srcComponent()) == (1, 191)  # a companion


def test_mavproxy_on_a_forward_sees_both_and_takes_over(tmp_path):
    vehicle_port, forward_port = free_udp_port(), free_udp_port()
    (tmp_path / "mavproxy").mkdir()
    mavproxy = MavproxyProcess(f"udpin:127.0.0.1:{forward_port}", log_dir=tmp_path / "mavproxy")
    sitl_args = ["--out", f"udpout:127.0.0.1:{vehicle_port}", "--speedup", "2",
                 "--style", "ardupilot"]  # fmt: skip
    try:
        with (
            sitl_process(sitl_args) as sitl,
            gcs_process(_connect_args(vehicle_port, forward_port, tmp_path)) as gcs,
        ):
            mavproxy.send("set flushlogs 1")  # else its tlog loses what it buffered at exit
            mavproxy.expect(r"Detected vehicle 1:1 on link", timeout_s=30)
            mavproxy.expect(r"Detected vehicle 1:191 on link", timeout_s=10)
            leg, _ = gcs.wait_event("leg_started", timeout_s=90)  # the take-off, in GUIDED
            mavproxy.send("mode LOITER")  # the pilot takes it
            sitl.wait_event("mode", timeout_s=15, condition=lambda e: e["mode"] == "LOITER")
            code, stderr = gcs.finish(timeout_s=30)
        time.sleep(1.0)  # MAVProxy's log writer runs on a thread: let it write the last texts
    finally:
        mavproxy.stop()
    assert code == 6, stderr
    assert "Traceback" not in stderr
    (override,) = gcs.named("pilot_override")
    assert gcs.named("error")[-1]["outcome"] == "pilot_override"

    session = read_tlog(next(tmp_path.glob("session-*.tlog")))
    loiter_at = next(
        m._timestamp for m in session
        if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1
        and m.custom_mode == ARDUCOPTER_LOITER
    )  # fmt: skip
    setpoints = [m._timestamp for m in session if _ours(m) and m.get_type() == SETPOINT]
    assert setpoints and max(setpoints) < loiter_at + 1.0  # no streaming after the override
    # MAVProxy's mode command reached the vehicle through qball-gcs and went into its log
    assert any(m.get_srcComponent() == 230 and m.get_type() in ("COMMAND_LONG", "SET_MODE")
               for m in session if m.get_srcSystem() == 255)  # fmt: skip

    seen = read_tlog(tmp_path / "mavproxy" / "mav.tlog")  # what MAVProxy received
    beats = [m for m in seen if m.get_type() == "HEARTBEAT" and _ours(m)]
    assert beats and all(m.type == ONBOARD_CONTROLLER for m in beats)
    texts = {m.text: m.severity for m in seen if m.get_type() == "STATUSTEXT" and _ours(m)}
    assert texts.get(f"QB {leg['leg']}: t_s {leg['settling_time_s']:.2f} s, "
                     f"{leg['binding'].replace('rotor', 'rotor ')} binds") == 6  # fmt: skip
    assert texts.get("QB pilot override: setpoints stopped") == 4  # MAV_SEVERITY_WARNING


class Station:
    """A ground station on a forward: a pymavlink socket that answers what qball-gcs sends it,
    keeps what it receives, and asks the vehicle for a parameter once it has heard it."""

    def __init__(self, port: int):
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.received: list = []
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        asked = False
        while self._running:
            message = self.conn.recv_match(blocking=True, timeout=0.1)
            if message is None or message.get_type() == "BAD_DATA":
                continue
            self.received.append(message)
            if not asked and message.get_srcSystem() == 1:
                self.conn.mav.heartbeat_send(6, 8, 0, 0, 4)
                self.conn.mav.param_request_read_send(1, 1, b"COM_OF_LOSS_T", -1)
                self.conn.write(b"\xfd\x09garbage-that-is-no-frame" * 4)
                asked = True

    def named(self, kind: str, ours: bool | None = None) -> list:
        return [m for m in list(self.received) if m.get_type() == kind
                and (ours is None or _ours(m) == ours)]  # fmt: skip

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=2)
        self.conn.close()


def test_routing_both_ways_and_the_estimate_as_named_values(tmp_path):
    vehicle_port, forward_port = free_udp_port(), free_udp_port()
    station = Station(forward_port)
    # 2.5x: fault diagnosis runs (it stands aside above 3x), so the estimate flows
    sitl_args = ["--out", f"udpout:127.0.0.1:{vehicle_port}", "--speedup", "2.5"]
    try:
        with (
            sitl_process(sitl_args),
            gcs_process(_connect_args(vehicle_port, forward_port, tmp_path)) as gcs,
        ):
            code, stderr = gcs.finish(timeout_s=120)
    finally:
        station.close()
    assert code == 0, stderr
    done = gcs.named("mission_complete")[0]
    leg = next(e for e in gcs.named("leg_started") if e["leg"] == "leg 1")
    assert leg["settling_time_s"] == pytest.approx(HOP_SETTLING_S, abs=0.01)

    # the vehicle to the station, and the station's request to the vehicle and its answer back
    assert station.named("ATTITUDE") and station.named("HEARTBEAT", ours=False)
    (value,) = {m.param_value for m in station.named("PARAM_VALUE")}
    assert value == pytest.approx(1.0)  # COM_OF_LOSS_T
    assert done["forward_received"] >= 2 and done["relayed"] == done["forward_received"]
    assert done["forward_bad_packets"] >= 1  # the garbage, counted and not relayed

    # qball-gcs's own messages reach the station too: heartbeat, setpoints, texts, estimates
    assert {m.type for m in station.named("HEARTBEAT", ours=True)} == {ONBOARD_CONTROLLER}
    assert station.named(SETPOINT, ours=True)
    texts = [m.text for m in station.named("STATUSTEXT", ours=True)]
    assert "QB mission complete: 1 leg" in texts and "QB diagnosis running" in texts
    values = station.named("NAMED_VALUE_FLOAT", ours=True)
    names = {m.name for m in values}
    assert names == {f"w{i}{sd}" for i in range(1, 5) for sd in ("", "_sd")}
    w = [m.value for m in values if m.name == "w2"]
    sd = [m.value for m in values if m.name == "w2_sd"]
    assert len(w) >= 10  # a second or more of flight at 10 Hz (wall clock; the SITL runs 2.5x)
    assert max(abs(v) for v in w) < 0.1 and min(sd) > 0.0  # healthy, and uncertain
    stamps = [m.time_boot_ms for m in values if m.name == "w1"]
    assert stamps == sorted(stamps)  # on the vehicle's clock, in order
    attitude_ms = [m.time_boot_ms for m in station.named("ATTITUDE")]
    assert attitude_ms[0] < stamps[0] < stamps[-1] < attitude_ms[-1]


def test_a_forward_that_cannot_be_opened_ends_before_anything_is_sent(tmp_path):
    """One line, exit 2, no session log (tests/io/test_router.py has the other reasons)."""
    vehicle, closed = free_udp_port(), free_udp_port()
    url = f"tcp:127.0.0.1:{closed}"  # nobody accepts there
    with gcs_process(["connect", f"udp:127.0.0.1:{vehicle}", "--forward", url,
                      "--log-dir", str(tmp_path)]) as gcs:  # fmt: skip
        code, stderr = gcs.finish(timeout_s=30)
    assert code == 2 and "Traceback" not in stderr
    (line,) = stderr.strip().splitlines()
    assert f"--forward {parse_url(url)}: cannot open" in line
    assert not list(tmp_path.iterdir())
