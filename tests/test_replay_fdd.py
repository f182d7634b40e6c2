"""`qball-gcs replay --config`: fault diagnosis over a tlog of a closed-loop flight with a known
rotor loss, written with pymavlink, and what it does on the shared logs of other tools."""

import csv
import json

import pytest
from conftest import SHARED_LOGS, shared_log

from qball_gcs.cli.main import main
from qball_gcs.core.fdd.pipeline import FaultPipeline
from qball_gcs.core.fdd.settings import FddSettings
from tests.core.closed_loop import Scenario, flyable_vehicle, simulate
from tests.fdd_telemetry import telemetry_samples, write_tlog

BOOT_S = 50.0
T_FAULT_S = 5.0
KNOWN_EVENTS = {
    "fault_detected",
    "fault_identified",
    "stream_missing",
    "fdd_started",
    "fdd_stopped",
    "fdd_not_applicable",
    "model_mismatch",
    "fdd_paused",
    "fdd_resumed",
}


def _toml(vehicle) -> str:
    data = vehicle.model_dump()
    esc = data.pop("esc")
    lines = ["[vehicle]", *(f"{k} = {float(v)!r}" for k, v in data.items()), "[vehicle.esc]"]
    lines += [f"{k} = {float(v)!r}" for k, v in esc.items()]
    # the flight starts in the air: no climb above the lowest height seen to wait for
    return "\n".join(lines + ["[fdd]", "airborne_min_height_m = 0.0"]) + "\n"


@pytest.fixture(scope="module")
def flight(qball, tmp_path_factory):
    """A tlog of 10.5 s of hover, rotor 2 losing 40 % at 5 s, and the matching vehicle config."""
    vehicle = flyable_vehicle(qball)
    folder = tmp_path_factory.mktemp("fdd_replay")
    run = simulate(vehicle, Scenario(duration_s=10.5, fault_rotor=2, fault_w=0.4, seed=2))
    samples = telemetry_samples(run, vehicle, boot_s=BOOT_S)
    tlog = folder / "rotor2.tlog"
    write_tlog(tlog, samples, boot_s=BOOT_S)
    config = folder / "test_vehicle.toml"
    config.write_text(_toml(vehicle))
    return tlog, config, vehicle, samples


def replay_json(capsys, *args):
    assert main(["replay", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def of(events, name):
    return [e for e in events if e["event"] == name]


def test_replay_reports_the_rotor_fault(flight, capsys):
    tlog, config, vehicle, samples = flight
    summary = replay_json(capsys, tlog, "--config", config)
    assert summary["missing"] == [] and summary["fdd"]["ran"] is True
    events = summary["events"]
    detected, identified = of(events, "fault_detected"), of(events, "fault_identified")
    assert [e["rotor"] for e in detected] == [2] and [e["rotor"] for e in identified] == [2]
    t_fault = BOOT_S + T_FAULT_S
    assert t_fault <= detected[0]["t_vehicle_s"] <= t_fault + 0.5
    assert identified[0]["t_vehicle_s"] <= t_fault + 5.0
    assert identified[0]["w"] == pytest.approx(0.40, abs=0.05)
    # the same as the pipeline fed directly with the samples that went into the log (MAVLink
    # rounds them to float32, whole milliseconds and microseconds)
    direct = FaultPipeline(vehicle, settings=FddSettings(airborne_min_height_m=0.0))
    direct = direct.feed_all(samples)
    faults = [e for e in events if e["event"].startswith("fault")]
    direct_faults = [e for e in direct if e["event"].startswith("fault")]
    assert [(e["event"], e["rotor"]) for e in faults] == [
        (e["event"], e["rotor"]) for e in direct_faults
    ]
    for got, want in zip(faults, direct_faults, strict=True):
        assert got["t_vehicle_s"] == pytest.approx(want["t_vehicle_s"], abs=0.1)
        assert got.get("w", 0) == pytest.approx(want.get("w", 0), abs=0.02)


def test_without_vehicle_parameters_fdd_says_what_it_needs(flight, capsys):
    tlog, *_ = flight
    summary = replay_json(capsys, tlog)
    assert summary["missing"] == ["vehicle_parameters"]
    assert summary["events"] == [] and summary["fdd"]["ran"] is False
    assert "vehicle parameters" in summary["fdd"]["note"]
    assert main(["replay", str(tlog)]) == 0
    printed = capsys.readouterr().out
    assert "fdd         not run: fault diagnosis needs vehicle parameters" in printed


def test_plot_and_csv_carry_the_estimates(flight, tmp_path, capsys):
    tlog, config, *_ = flight
    out_csv, out_png = tmp_path / "t.csv", tmp_path / "t.png"
    assert main(["replay", str(tlog), "--config", str(config), "--csv", str(out_csv),
                 "--plot", str(out_png)]) == 0  # fmt: skip
    capsys.readouterr()
    with out_csv.open() as handle:
        rows = [r for r in csv.DictReader(handle) if r["kind"] == "estimate"]
    assert len(rows) == pytest.approx(105, abs=3)
    # log time of the estimates: seconds since the log's first record, like the samples'
    assert float(rows[0]["t_log_s"]) == pytest.approx(0.0, abs=0.05)
    late = [r for r in rows if float(r["t_log_s"]) > T_FAULT_S + 2.0]
    assert all(abs(float(r["w2"]) - 0.4) < 0.05 for r in late)
    assert all(float(r["w1"]) < 0.1 and float(r["w2_sigma"]) > 0 for r in late)
    assert out_png.stat().st_size > 10_000


# ---- the shared logs: what FDD does on flights of other vehicles ------------------------------

LOGS = sorted(p for p in SHARED_LOGS.glob("*") if p.suffix in (".tlog", ".ulg"))


@pytest.mark.shared
@pytest.mark.skipif(not LOGS, reason=f"needs the shared logs, not found at {SHARED_LOGS}")
@pytest.mark.parametrize("preset", ["generic_quad", "qball_x4"])
@pytest.mark.parametrize("path", LOGS, ids=lambda p: p.name)
def test_shared_logs_go_through_fdd_without_a_crash(path, preset, capsys):
    summary = replay_json(capsys, path, "--config", preset)
    assert {e["event"] for e in summary["events"]} <= KNOWN_EVENTS
    assert all(isinstance(e["t_vehicle_s"], float) for e in summary["events"])
    assert summary["fdd"]["ran"] == (summary["fdd"]["time_running_s"] > 0)


def _replay_generic(capsys, name):
    return replay_json(capsys, shared_log(name), "--config", "generic_quad")


@pytest.mark.shared
def test_logs_without_local_position_cannot_run_fdd(capsys):
    """magfit_test and gridlines_kresge_01 (ArduCopter) have no LOCAL_POSITION_NED."""
    for name in ("magfit_test.tlog", "gridlines_kresge_01.tlog"):
        summary = _replay_generic(capsys, name)
        assert summary["missing"] == ["LOCAL_POSITION_NED"]
        assert summary["fdd"] == {
            "ran": False,
            "time_running_s": 0.0,
            "note": "not run: the log has no LOCAL_POSITION_NED",
        }
        assert "position" in {e["stream"] for e in of(summary["events"], "stream_missing")}
        assert not of(summary["events"], "fault_detected")


@pytest.mark.shared
def test_a_submarine_is_not_diagnosed_as_a_quadrotor(capsys):
    summary = _replay_generic(capsys, "ardusub_small.tlog")
    assert [e["vehicle_type"] for e in of(summary["events"], "fdd_not_applicable")] == ["submarine"]
    assert not of(summary["events"], "fault_detected")
    assert summary["fdd"]["time_running_s"] < 1.0  # until its first heartbeat with a time


def _misfit(events):
    (said,) = of(events, "fdd_not_applicable")
    assert said["reason"] == "model_misfit" and "qball-gcs identify" in said["advice"]
    assert not of(events, "fault_detected") and not of(events, "model_mismatch")
    assert of(events, "fdd_stopped")[-1]["reason"] == "the model does not fit this vehicle"
    return said


@pytest.mark.shared
def test_fault_free_arducopter_flight_with_guessed_parameters_is_not_diagnosed(capsys):
    """dronekit_flight: a real ArduCopter quad over a 3DR radio, no fault. With parameters that
    are not this vehicle's (it hovers on 1.23 times the preset's hover output, and the
    estimate reads that as a 0.19 loss within 2 s) the model-fit check says so once and
    diagnosis stays off: no alarm, where every rotor used to alarm within 0.5 s."""
    summary = _replay_generic(capsys, "dronekit_flight.tlog")
    said = _misfit(summary["events"])
    assert said["hover_ratio"] == pytest.approx(1.24, abs=0.03)
    assert said["max_mean_loss"] > 0.1
    assert summary["fdd"]["time_running_s"] == pytest.approx(2.0, abs=0.3)


@pytest.mark.shared
def test_rflymad_with_the_generic_preset_is_not_diagnosed(capsys):
    """RflyMAD TestCase_1 (PX4 SITL quad X; PX4 logs actuator_outputs in microseconds, 900
    disarmed, 1000..2000 armed, at 10 Hz). This vehicle hovers at about 1269 us (throttle
    0.27), far below the generic preset's 0.43. FDD used to wait for 0.8 of that hover output
    and so started only after the fault (the controller drives the motors up), to alarm on all
    four rotors. Lift-off is now judged from the height: FDD starts at 15.3 s, in the climb,
    and 2 s later the model-fit check finds the vehicle hovering on 0.65 times the model's
    hover output and says diagnosis does not apply (0.63 with the IMU's load factor)."""
    summary = _replay_generic(capsys, "rflymad_TestCase_1_1000000000.ulg")
    events = summary["events"]
    (started,) = of(events, "fdd_started")
    assert 14.5 < started["t_vehicle_s"] < 16.0
    said = _misfit(events)
    assert said["hover_ratio"] == pytest.approx(0.65, abs=0.03)
    assert said["t_vehicle_s"] - started["t_vehicle_s"] == pytest.approx(2.0, abs=0.1)
