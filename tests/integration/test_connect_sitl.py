"""`qball-gcs connect` against `qball-sitl`, both as users run them (subprocesses on loopback).

The Fig 1(a) leg (1.5 m at 0.3 m, theta_max 10 deg) flown by each backend and vehicle style:
the planned settling time, the measured pitch peak (from the session tlog's ATTITUDE, an oracle
independent of the GCS's own bookkeeping), the arrival error; link loss by pausing the vehicle
process; bad input; and `qball-gcs demo` end to end.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from integration.conftest import sitl_process
from integration.ports import free_udp_port

SPEEDUP = 8.0
FIG1A_SETTLING_S = 5.46
FLIGHT_TIMEOUT_S = 120.0


class GcsProcess:
    """`qball-gcs connect ... --json-events` with its events read as they come (wall-stamped)."""

    def __init__(self, args: list[str]):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "qball_gcs", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.events: list[dict] = []
        self.arrivals: list[float] = []
        self.stdout_other: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            try:
                event = json.loads(line)
            except json.JSONDecodeError:
                self.stdout_other.append(line)
                continue
            self.arrivals.append(time.monotonic())
            self.events.append(event)

    def wait_event(self, kind: str, timeout_s: float = 60.0) -> tuple[dict, float]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for event, arrival in zip(list(self.events), list(self.arrivals), strict=False):
                if event["event"] == kind:
                    return event, arrival
            if self.proc.poll() is not None and not self._reader.is_alive():
                break
            time.sleep(0.01)
        raise AssertionError(f"no {kind} event; events {[e['event'] for e in self.events]}")

    def finish(self, timeout_s: float = FLIGHT_TIMEOUT_S) -> tuple[int, str]:
        try:
            code = self.proc.wait(timeout=timeout_s)
        finally:
            self.kill()
        self._reader.join(timeout=5)
        return code, self.proc.stderr.read()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def named(self, kind: str) -> list[dict]:
        return [e for e in self.events if e["event"] == kind]


@contextmanager
def gcs_process(args: list[str]):
    process = GcsProcess(args)
    try:
        yield process
    finally:
        process.kill()


@contextmanager
def vehicle_and_gcs(tmp_path: Path, sitl_args=(), gcs_args=(), speedup=SPEEDUP):
    port = free_udp_port()
    out = ["--out", f"udpout:127.0.0.1:{port}", "--speedup", f"{speedup:g}", *sitl_args]
    with sitl_process(out) as sitl:  # waits for its "started" event: heartbeats are flowing
        gcs_cmd = ["connect", f"udp:127.0.0.1:{port}", "--json-events", "--timeout", "30"]
        with gcs_process([*gcs_cmd, "--log-dir", str(tmp_path), *gcs_args]) as gcs:
            yield sitl, gcs


def fly(tmp_path: Path, sitl_args=(), gcs_args=(), speedup=SPEEDUP) -> tuple[int, str, GcsProcess]:
    with vehicle_and_gcs(tmp_path, sitl_args, gcs_args, speedup) as (_, gcs):
        code, stderr = gcs.finish()
    return code, stderr, gcs


def assert_fig1a_flown(code: int, stderr: str, gcs: GcsProcess) -> dict:
    assert code == 0, stderr
    assert "Traceback" not in stderr
    kinds = [e["event"] for e in gcs.events]
    for kind in ("connected", "mode", "armed", "leg_started", "leg_done", "landed"):
        assert kind in kinds, kinds
    assert kinds[-1] == "mission_complete"
    leg = next(e for e in gcs.named("leg_started") if e["leg"] == "leg 1")
    assert leg["settling_time_s"] == pytest.approx(FIG1A_SETTLING_S, abs=0.01)
    assert leg["binding"] == "pitch"
    done = gcs.named("leg_done")[0]
    assert done["error_m"] <= 0.05
    assert gcs.stdout_other == []  # --json-events: nothing but JSON on stdout
    return leg


def read_tlog(path: Path) -> list:
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    messages = []
    while (message := log.recv_match()) is not None:
        messages.append(message)
    log.close()
    return messages


def peak_pitch_deg(messages, from_s: float, to_s: float) -> float:
    pitches = [
        abs(m.pitch)
        for m in messages
        if m.get_type() == "ATTITUDE"
        and m.get_srcSystem() == 1
        and from_s <= m.time_boot_ms / 1000 <= to_s
    ]
    assert len(pitches) > 50, "too few ATTITUDE samples in the leg's window"
    return math.degrees(max(pitches))


# --- Fig 1(a) flown by each backend and style ---------------------------------------------


@pytest.fixture(scope="module")
def px4_flight(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("px4")
    code, stderr, gcs = fly(log_dir)
    return code, stderr, gcs, log_dir


def test_fig1a_px4(px4_flight):
    code, stderr, gcs, log_dir = px4_flight
    leg = assert_fig1a_flown(code, stderr, gcs)
    (tlog,) = log_dir.glob("*.tlog")
    start = leg["t_vehicle_s"]
    peak = peak_pitch_deg(read_tlog(tlog), start, start + leg["settling_time_s"])
    assert peak == pytest.approx(10.0, rel=0.15)
    assert gcs.named("leg_done")[0]["peak_pitch_deg"] == pytest.approx(peak, abs=0.5)


def test_session_tlog_holds_both_directions(px4_flight):
    _, _, gcs, log_dir = px4_flight
    (tlog,) = log_dir.glob("*.tlog")
    messages = read_tlog(tlog)
    senders = {m.get_srcSystem() for m in messages}
    assert {1, 255} <= senders
    outgoing = {m.get_type() for m in messages if m.get_srcSystem() == 255}
    assert {"HEARTBEAT", "SET_POSITION_TARGET_LOCAL_NED", "COMMAND_LONG"} <= outgoing
    incoming = {m.get_type() for m in messages if m.get_srcSystem() == 1}
    assert {"HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "COMMAND_ACK"} <= incoming
    events_file = next(log_dir.glob("*.events.jsonl"))
    logged = [json.loads(line)["event"] for line in events_file.read_text().splitlines()]
    assert logged == [e["event"] for e in gcs.events]


def test_fig1a_ardupilot_style(tmp_path):
    code, stderr, gcs = fly(tmp_path, sitl_args=["--style", "ardupilot"])
    assert_fig1a_flown(code, stderr, gcs)
    assert "GUIDED" in [e.get("mode") for e in gcs.named("mode")]
    assert gcs.named("leg_done")[0]["peak_pitch_deg"] == pytest.approx(10.0, rel=0.15)


def test_fig1a_mavsdk_backend(tmp_path):
    # MAVSDK streams at 20 Hz of vehicle time and skips a setpoint while the last is pending: at
    # 8x a loaded machine can miss COM_OF_LOSS_T (125 ms of wall time), and the vehicle's
    # failsafe then takes it out of OFFBOARD (pilot_override). 4x leaves it 250 ms.
    code, stderr, gcs = fly(tmp_path, gcs_args=["--backend", "mavsdk"], speedup=4.0)
    assert_fig1a_flown(code, stderr, gcs)
    assert "OFFBOARD" in [e.get("mode") for e in gcs.named("mode")]
    assert gcs.named("leg_done")[0]["peak_pitch_deg"] == pytest.approx(10.0, rel=0.15)


def test_mavsdk_backend_refuses_ardupilot(tmp_path):
    code, stderr, _ = fly(tmp_path, sitl_args=["--style", "ardupilot"],
                          gcs_args=["--backend", "mavsdk"])  # fmt: skip
    assert code == 2, stderr
    assert "ArduPilot" in stderr and "Traceback" not in stderr


# --- link loss: the vehicle process paused for ~3 s of wall time -----------------------------


def write_mission(tmp_path: Path, **overrides) -> Path:
    fields = {"name": '"fig1a-link"', "vehicle": '"qball_x4"', "altitude_m": 0.3, "settle_s": 3.0,
              "link_wait_s": 20.0, **overrides}  # fmt: skip
    body = "\n".join(f"{key} = {value}" for key, value in fields.items())
    path = tmp_path / "mission.toml"
    path.write_text(
        body + "\n[limits]\ntheta_max_deg = 10.0\nu_max = 0.05\n[[legs]]\nnorth_m = -1.5\n"
    )
    return path


def pause_during_leg(sitl, gcs) -> float:
    """SIGSTOP the SITL once leg 1 starts; SIGCONT after 3 s. Returns the wall time it stopped."""
    gcs.wait_event("leg_started")  # take-off
    deadline = time.monotonic() + 60
    while not any(e.get("leg") == "leg 1" for e in gcs.named("leg_started")):
        assert time.monotonic() < deadline, "leg 1 never started"
        time.sleep(0.01)
    os.kill(sitl.proc.pid, signal.SIGSTOP)
    stopped_at = time.monotonic()
    try:
        time.sleep(3.0)
    finally:
        os.kill(sitl.proc.pid, signal.SIGCONT)
    return stopped_at


@pytest.mark.parametrize("on_return", ["resume", "land"])
def test_link_loss_then_resume_or_land(tmp_path, on_return):
    mission = write_mission(tmp_path, on_link_return=f'"{on_return}"')
    # At 4x the vehicle's 1 s offboard-loss timer is 250 ms of wall time to resume within.
    args = ["--mission", str(mission)]
    with vehicle_and_gcs(tmp_path, gcs_args=args, speedup=4.0) as (sitl, gcs):
        stopped_at = pause_during_leg(sitl, gcs)
        _, lost_at = gcs.wait_event("link_lost", timeout_s=5)
        gcs.wait_event("link_restored", timeout_s=30)
        code, stderr = gcs.finish()
    assert lost_at - stopped_at < 2.0
    assert "Traceback" not in stderr
    kinds = [e["event"] for e in gcs.events]
    if on_return == "resume":
        assert code == 0, stderr
        assert "replanned" in kinds and kinds[-1] == "mission_complete"
        assert gcs.named("leg_done")[0]["error_m"] <= 0.05, [
            (e["event"], e["t_vehicle_s"], e.get("mode"), e.get("settling_time_s"))
            for e in gcs.events[[x["event"] for x in gcs.events].index("link_lost") :]
        ]
    else:
        assert code == 4, stderr
        assert "landed" in kinds and "mission_complete" not in kinds
        assert "LAND" in [e.get("mode") for e in gcs.named("mode")]


# --- bad input: one line on stderr, exit 2 (3 for an infeasible mission) ---------------------


def run_gcs(args: list[str], timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "qball_gcs", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def assert_one_line(result, code: int, *fragments: str) -> None:
    assert result.returncode == code, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    for fragment in fragments:
        assert fragment in lines[0]


def test_malformed_url():
    assert_one_line(run_gcs(["connect", "udp:localhost", "--no-log"]), 2, "HOST:PORT")


def test_nothing_listening():
    port = free_udp_port()
    result = run_gcs(["connect", f"udpout:127.0.0.1:{port}", "--timeout", "1", "--no-log"])
    assert_one_line(result, 2, "no autopilot heartbeat")


def test_bad_mission_file(tmp_path):
    mission = write_mission(tmp_path, stream_rate_hz=500)
    result = run_gcs(["connect", "udp:127.0.0.1:14550", "--mission", str(mission), "--no-log"])
    assert_one_line(result, 2, "stream_rate_hz")


def test_infeasible_mission_refused_before_arming(tmp_path):
    # Fig 1(b)'s u_max = 0.028 is below the documented Qball-X4's hover PWM (0.0286).
    mission = tmp_path / "fig1b_qball_x4.toml"
    mission.write_text(
        'name = "fig1b-x4"\nvehicle = "qball_x4"\n'
        "[limits]\nu_max = 0.028\n[[legs]]\nnorth_m = -1.5\n"
    )
    with vehicle_and_gcs(tmp_path, gcs_args=["--mission", str(mission), "--no-log"]) as (_, gcs):
        code, stderr = gcs.finish()
    result = subprocess.CompletedProcess([], code, "", stderr)
    assert_one_line(result, 3, "refused")
    assert "armed" not in [e["event"] for e in gcs.events]


# --- the demo ------------------------------------------------------------------------------


def test_demo_end_to_end(tmp_path):
    plot = tmp_path / "demo.png"
    result = run_gcs(["demo", "--speedup", "4", "--plot", str(plot)], timeout_s=FLIGHT_TIMEOUT_S)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 20_000
    assert "settling time 5.46 s" in result.stdout and "binding pitch" in result.stdout
    peak = float(result.stdout.split("peak measured pitch ")[1].split(" deg")[0])
    error_cm = float(result.stdout.split("final error ")[1].split(" cm")[0])
    assert peak == pytest.approx(10.0, rel=0.15) and error_cm <= 5.0
    assert "leg_started" in result.stderr  # progress on stderr (plain lines: not a TTY)


def test_demo_ctrl_c_lands_and_stops_the_sitl():
    import re
    import socket

    process = subprocess.Popen(
        [sys.executable, "-m", "qball_gcs", "demo", "--speedup", "5", "--plot", os.devnull],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: list[str] = []
    try:
        for line in process.stderr:
            lines.append(line)
            if "leg_started: leg=leg 1" in line:
                break
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    rest = process.stderr.read()
    assert code == 130, "".join(lines) + rest
    assert "mode: mode=LAND, reason=interrupted" in rest and "Traceback" not in rest
    port = int(re.search(r"udpin:127\.0\.0\.1:(\d+)", "".join(lines)).group(1))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:  # the SITL sent here
        sock.bind(("127.0.0.1", port))
        sock.settimeout(1.0)
        with pytest.raises(TimeoutError):
            sock.recv(4096)


def test_demo_refuses_an_unwritable_plot_before_flying(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    result = run_gcs(["demo", "--plot", str(blocker / "sub" / "x.png")], timeout_s=30)
    assert_one_line(result, 2, "--plot")
    assert "connected" not in result.stderr


# --- a QGroundControl plan ------------------------------------------------------------------


def test_qgc_plan_flies_on_qball_sitl(tmp_path):
    """The shipped square.plan: resolved against qball-sitl's HOME_POSITION (latitude,
    longitude, AMSL altitude), flown leg by leg; where the vehicle says it is at each arrival
    (GLOBAL_POSITION_INT in the session tlog) is the plan's waypoint."""
    args = ["--mission", "square.plan"]
    code, stderr, gcs = fly(tmp_path, gcs_args=args, speedup=4.0)
    assert code == 0, stderr
    assert "Traceback" not in stderr
    (warning,) = gcs.named("warning")
    assert "item 2 (DO_CHANGE_SPEED) skipped" in warning["message"]
    (plan,) = gcs.named("plan")
    assert plan["plan_home_offset_m"] < 0.01
    items = [leg["item"] for leg in plan["legs"]]
    assert items == [f"item {n} (NAV_WAYPOINT)" for n in (3, 4, 5, 6)]
    done = gcs.named("leg_done")
    assert len(done) == 4 and all(leg["error_m"] <= 0.05 for leg in done), done
    assert gcs.events[-1]["event"] == "mission_complete"
    from qball_gcs.config.bundled import find_mission

    items = json.loads(find_mission("square.plan").read_text())["mission"]["items"]
    waypoints = [item["params"][4:6] for item in items if item["command"] == 16]
    (tlog,) = tmp_path.glob("*.tlog")
    fixes = [m for m in read_tlog(tlog) if m.get_type() == "GLOBAL_POSITION_INT"]
    for leg, (lat, lon) in zip(done, waypoints, strict=True):
        fix = min(fixes, key=lambda m: abs(m.time_boot_ms / 1000 - leg["t_vehicle_s"]))
        north_m = (fix.lat * 1e-7 - lat) * math.pi / 180 * 6.37e6
        east_m = (fix.lon * 1e-7 - lon) * math.pi / 180 * 6.37e6 * math.cos(math.radians(lat))
        assert math.hypot(north_m, east_m) < 0.05, (leg, fix)


def test_qgc_plan_for_another_field_is_refused_before_arming(tmp_path):
    # The vehicle's home is 200 m north of the plan's plannedHomePosition (qball-sitl's origin).
    sitl_args = ["--home-ned", "200,0,0"]
    gcs_args = ["--mission", "square.plan", "--no-log"]
    code, stderr, gcs = fly(tmp_path, sitl_args=sitl_args, gcs_args=gcs_args)
    assert_one_line(subprocess.CompletedProcess([], code, "", stderr), 3, "refused",
                    "200 m from the vehicle's home", "another field")  # fmt: skip
    assert "armed" not in [e["event"] for e in gcs.events]
