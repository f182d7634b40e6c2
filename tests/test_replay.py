"""`qball-gcs replay`: summaries of every shared log, exports, windows, and user errors that end
in one line and exit 2 (run as a real process with a timeout: never a hang, never a traceback)."""

import csv
import io
import json
import os
import random
import subprocess
import sys

import pytest
from conftest import SHARED_LOGS

from qball_gcs.cli.main import main
from qball_gcs.cli.replay import _Progress
from qball_gcs.replay.pipeline import summarise

LOGS = sorted(p for p in SHARED_LOGS.glob("*") if p.suffix in (".tlog", ".ulg"))
SCHEMA = {
    "file",
    "format",
    "messages",
    "bad_packets",
    "duration_s",
    "autopilot",
    "vehicle_type",
    "system_id",
    "streams",
    "skipped",
    "timestamps",
    "window",
    "missing",
    "fdd",
    "events",
}
# What the shared README says about each log (vehicle, and what FDD will miss).
EXPECTED = {
    "dronekit_flight.tlog": ("quadrotor", "ardupilotmega", ["vehicle_parameters"]),
    "gridlines_kresge_01.tlog": (
        "quadrotor",
        "ardupilotmega",
        ["LOCAL_POSITION_NED", "vehicle_parameters"],
    ),
    "magfit_test.tlog": (
        "quadrotor",
        "ardupilotmega",
        ["LOCAL_POSITION_NED", "vehicle_parameters"],
    ),
    "ardusub_small.tlog": ("submarine", "ardupilotmega", ["vehicle_parameters"]),
    **{
        f"rflymad_TestCase_{n}_{999_999_999 + n}.ulg": ("quadrotor", "px4", ["vehicle_parameters"])
        for n in range(1, 8)
    },
    **{
        f"rflymad_hil_TestCase_{n}_{1_999_999_999 + n}.ulg": (
            "quadrotor",
            "px4",
            ["vehicle_parameters"],
        )
        for n in range(1, 5)
    },
}
DURATIONS_S = {
    "dronekit_flight.tlog": 1377,
    "gridlines_kresge_01.tlog": 126,
    "magfit_test.tlog": 52,
    "ardusub_small.tlog": 263,
    "rflymad_TestCase_1_1000000000.ulg": 36,
    **{f"rflymad_TestCase_{n}_{999_999_999 + n}.ulg": 37 for n in range(2, 8)},
    **{f"rflymad_hil_TestCase_{n}_{1_999_999_999 + n}.ulg": 22.5 for n in range(1, 5)},
}


def run_cli(*args, timeout=120):
    """qball-gcs as a separate process; a hang fails the test instead of stalling the suite."""
    return subprocess.run(
        [sys.executable, "-m", "qball_gcs", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )


@pytest.mark.shared
@pytest.mark.skipif(not LOGS, reason=f"needs the shared logs, not found at {SHARED_LOGS}")
@pytest.mark.parametrize("path", LOGS, ids=lambda p: p.name)
def test_every_shared_log_summarises(path, capsys):
    assert main(["replay", str(path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary) == SCHEMA
    vehicle_type, autopilot, missing = EXPECTED[path.name]
    assert (summary["vehicle_type"], summary["autopilot"]) == (vehicle_type, autopilot)
    assert summary["missing"] == missing
    assert summary["duration_s"] == pytest.approx(DURATIONS_S[path.name], abs=1.0)
    assert sum(summary["streams"].values()) == summary["messages"]
    assert summary["events"] == []


def test_config_given_means_parameters_known(synthetic_flight, capsys):
    assert main(["replay", str(synthetic_flight.path), "--json", "--config", "qball_x4"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["missing"] == []  # the synthetic flight has every stream FDD needs
    assert summary["system_id"] == 1 and summary["autopilot"] == "px4"


def test_window_counts_against_pymavlink_times(synthetic_flight):
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    connection = mavutil.mavlink_connection(str(synthetic_flight.path), dialect="ardupilotmega")
    times = []
    while (message := connection.recv_match(blocking=False)) is not None:
        times.append(message._timestamp)
    connection.close()
    start = times[0]
    expected = sum(1 for t in times if 2.0 <= t - start <= 5.5)
    summary = summarise(synthetic_flight.path, from_s=2.0, to_s=5.5)
    assert summary["messages"] == expected
    assert summary["duration_s"] == pytest.approx(3.5, abs=0.03)
    assert summary["window"] == {"from_s": 2.0, "to_s": 5.5}


def test_csv_holds_every_sample(tmp_path, synthetic_flight, capsys):
    out = tmp_path / "telemetry.csv"
    assert main(["replay", str(synthetic_flight.path), "--csv", str(out), "--from", "1"]) == 0
    with out.open() as handle:
        rows = list(csv.DictReader(handle))
    attitude = [r for r in rows if r["kind"] == "attitude"]
    sent = [a for a in synthetic_flight.attitude if a[0] - 4290.0 >= 1.0 - 1e-9]
    assert len(attitude) == len(sent)
    assert float(attitude[0]["roll_rad"]) == pytest.approx(sent[0][1], abs=1e-6)
    assert float(attitude[0]["t_log_s"]) >= 1.0
    motors = [r for r in rows if r["kind"] == "motor_outputs"]
    assert motors and motors[0]["pwm8_us"] == "0.0" and motors[0]["roll_rad"] == ""
    assert {r["kind"] for r in rows} == {"attitude", "position", "motor_outputs", "imu", "status"}


def test_plot_is_a_png(tmp_path, synthetic_flight, capsys):
    out = tmp_path / "telemetry.png"
    assert main(["replay", str(synthetic_flight.path), "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000


def test_human_summary_and_no_progress_bar_off_a_terminal(synthetic_flight, capsys):
    assert main(["replay", str(synthetic_flight.path)]) == 0
    captured = capsys.readouterr()
    assert "autopilot px4" in captured.out and "missing     vehicle_parameters" in captured.out
    assert captured.err == ""


def test_progress_bar_draws_only_on_a_terminal():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Terminal(), io.StringIO()
    for stream in (tty, pipe):
        bar = _Progress("replay x", stream)
        bar(50, 100)
        bar(100, 100)
        bar.close()
    assert "100%" in tty.getvalue() and pipe.getvalue() == ""


def damaged_tlog(tmp_path, synthetic_flight):
    data = bytearray(synthetic_flight.path.read_bytes())
    rng = random.Random(9)
    for _ in range(40):
        data[rng.randrange(len(data))] ^= 0xFF
    at = len(data) // 2
    data[at:at] = rng.randbytes(300)
    path = tmp_path / "damaged.tlog"
    path.write_bytes(bytes(data[: len(data) - 7]))
    return path


def test_damaged_tlog_summarises_with_counts(tmp_path, synthetic_flight):
    result = run_cli("replay", damaged_tlog(tmp_path, synthetic_flight), "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["bad_packets"] >= 3 and summary["skipped"]["truncated"] == 1
    assert 0 < summary["messages"] < len(synthetic_flight.records)
    assert "Traceback" not in result.stderr


BAD_FILES = {
    "empty": ("empty.tlog", b"", "empty file"),
    "text": ("notes.txt", b"no log here\n" * 100, "not a MAVLink telemetry log"),
    "noise": ("noise.tlog", random.Random(1).randbytes(50_000), "not a MAVLink telemetry log"),
    "ulog-header-only": ("cut.ulg", b"ULog\x01\x12\x35\x01" + bytes(8), "ULog"),
    "dataflash": ("flash.bin", b"\xa3\x95\x80\x80" + bytes(100), "DataFlash"),
}


def make_bad_input(directory, case):
    if case == "missing":
        return directory / "missing.tlog", "no such file"
    if case == "directory":
        return directory, "is a directory"
    name, content, expected = BAD_FILES[case]
    (directory / name).write_bytes(content)
    return directory / name, expected


@pytest.mark.parametrize("case", ["missing", "directory", *BAD_FILES])
def test_bad_input_is_one_line_and_exit_2(tmp_path, case):
    path, expected = make_bad_input(tmp_path, case)
    result = run_cli("replay", path)
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and "Traceback" not in result.stderr


def test_bad_options_are_one_line_and_exit_2(tmp_path, synthetic_flight, capsys):
    log = str(synthetic_flight.path)
    cases = [
        ["replay", log, "--from", "5", "--to", "2"],
        ["replay", log, "--config", str(tmp_path / "nope.toml")],
        ["replay", log, "--csv", str(tmp_path / "no" / "such" / "dir.csv")],
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("qball-gcs replay: error:")
    with pytest.raises(SystemExit) as exit_info:
        main(["replay", log, "--from", "soon"])
    assert exit_info.value.code == 2


def test_pipeline_seam_receives_the_telemetry_and_its_events_are_reported(synthetic_flight):
    """The fault pipeline plugs in as a callable over (t_log_s, sample) pairs."""
    from qball_gcs.core.telemetry import MotorOutputSample

    seen = []

    def pipeline(samples):
        events = []
        for t_log_s, sample in samples:
            seen.append(sample)
            if isinstance(sample, MotorOutputSample) and not events:
                events.append({"event": "first_motor_output", "t_s": t_log_s})
        return events

    summary = summarise(synthetic_flight.path, pipeline=pipeline, from_s=1.0)
    assert len([s for s in seen if isinstance(s, MotorOutputSample)]) == sum(
        1 for boot_s, _ in synthetic_flight.servo if boot_s - 4290.0 >= 1.0 - 1e-6
    )
    (event,) = summary["events"]
    assert event["event"] == "first_motor_output"
    assert event["t_s"] - synthetic_flight.records[0][0] >= 1.0


def test_cli_pipeline_factory_gets_the_config(synthetic_flight, capsys):
    import argparse

    from qball_gcs.cli.replay import add_replay_command

    given = []

    def factory(config):
        given.append(config)
        return lambda samples: [{"event": "ran", "samples": sum(1 for _ in samples)}]

    parser = argparse.ArgumentParser()
    add_replay_command(parser.add_subparsers(), pipeline_factory=factory)
    args = parser.parse_args(
        ["replay", str(synthetic_flight.path), "--json", "--config", "qball_x4"]
    )
    assert args.run(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert given[0].vehicle.mass_kg > 0
    assert summary["events"][0]["samples"] > 1000
