"""`qball-gcs identify`: a tlog written from a simulated flight with known parameters, the
shared RflyMAD ULog, and the user's mistakes (one line, exit 2)."""

import json

import pytest
from conftest import SHARED_LOGS

from qball_gcs.cli import main
from qball_gcs.config.vehicle import load_vehicle_config
from tests.core.closed_loop import Scenario, flyable_vehicle, simulate
from tests.core.test_identify import X_ORDER, X_TURN_DEG, _waypoints
from tests.fdd_telemetry import telemetry_samples, write_tlog

RFLYMAD_1 = SHARED_LOGS / "rflymad_TestCase_1_1000000000.ulg"


@pytest.fixture(scope="module")
def sim_tlog(qball, tmp_path_factory):
    """30 s of a simulated X quadrotor (thrust ~ output^2) at 100 Hz, as MAVLink in a tlog."""
    base = flyable_vehicle(qball)
    vehicle = base.model_copy(
        update={"esc": base.esc.model_copy(update={"thrust_exponent": 2.0})}
    )
    run = simulate(vehicle, Scenario(duration_s=30.0, waypoints=_waypoints(30.0), seed=3))
    samples = telemetry_samples(run, vehicle, boot_s=10.0, motor_outputs=X_ORDER,
                                frame_yaw_offset_deg=X_TURN_DEG)  # fmt: skip
    path = tmp_path_factory.mktemp("identify") / "sim.tlog"
    write_tlog(path, samples, boot_s=10.0)
    return path, vehicle


def _identify(capsys, *args):
    code = main(["identify", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_a_tlog_gives_the_values_and_a_config_every_command_reads(sim_tlog, tmp_path, capsys):
    path, vehicle = sim_tlog
    out = tmp_path / "mine.toml"
    code, text, _ = _identify(capsys, path, "--window", "11:39", "--mass-kg", "1.4",
                              "--out", out, "--json")  # fmt: skip
    assert code == 0
    report = json.loads(text)
    assert report["window_s"] == [11.0, 39.0] and report["ratios_only"] is False
    # SERVO_OUTPUT_RAW carries whole microseconds (0.1 % of the range): a regressor rounded so
    # biases the slopes a little low, more than the sigmas (tests/core/test_identify.py holds
    # the fit to its sigmas on unrounded values)
    assert report["values"]["thrust_exponent"]["value"] == pytest.approx(2.0, rel=0.05)
    gain = report["values"]["thrust_gain"]  # K per unit normalised command = K * saturation
    assert gain["value"] == pytest.approx(vehicle.thrust_gain_n * vehicle.pwm_saturation, rel=0.05)
    assert report["layout"]["motor_outputs"] == list(X_ORDER)
    assert report["frame_check"]["agrees"] is None  # a tlog carries no frame parameters here
    config = load_vehicle_config(out)
    assert config.vehicle.mass_kg == 1.4
    fitted = report["values"]["thrust_exponent"]["value"]
    assert config.vehicle.esc.thrust_exponent == pytest.approx(fitted, rel=1e-5)
    assert "window 11.00 .. 39.00 s" in out.read_text() and "sim.tlog" in out.read_text()
    # replay takes it as --config
    assert main(["replay", str(path), "--config", str(out), "--json"]) == 0
    events = json.loads(capsys.readouterr().out)["events"]
    assert not [e for e in events if e["event"] in ("fault_detected", "fdd_not_applicable")]


def test_the_printed_report_says_ratios_only_without_a_mass(sim_tlog, capsys):
    code, text, _ = _identify(capsys, sim_tlog[0], "--window", "11:39")
    assert code == 0
    assert "only ratios are identified" in text and "+-" in text and "residual" in text


@pytest.mark.shared
def test_rflymad_finds_its_window_and_matches_the_bundled_preset(tmp_path, capsys):
    out = tmp_path / "x450.toml"
    code, text, _ = _identify(capsys, RFLYMAD_1, "--out", out, "--json")
    assert code == 0
    report = json.loads(text)
    w0, w1 = report["window_s"]
    assert 15.5 < w0 < 17.5 and 32.5 < w1 < 34.25  # airborne, ends before the onset
    assert report["frame_check"]["agrees"] is True
    assert report["caveats"] and "10 Hz" in report["caveats"][0]
    bundled = load_vehicle_config("rflymad_x450")
    assert load_vehicle_config(out) == bundled


def _refused(args, capsys) -> str:
    with pytest.raises(SystemExit) as exc:  # argparse errors exit
        raise SystemExit(main(["identify", *args]))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1
    return err


def test_a_missing_log_is_one_line_and_exit_2(capsys):
    assert "flight.ulg" in _refused(["/nonexistent/flight.ulg"], capsys)


@pytest.mark.shared
@pytest.mark.parametrize(
    "args, message",
    [
        ([str(SHARED_LOGS / "dronekit_flight.tlog")], "IMU at"),
        ([str(RFLYMAD_1), "--window", "20:22"], "output samples in the window"),
        ([str(RFLYMAD_1), "--window", "22:20"], "ends before it starts"),
        ([str(RFLYMAD_1), "--mass-kg", "-1"], "above 0"),
    ],
)
def test_mistakes_are_one_line_and_exit_2(args, message, capsys):
    assert message in _refused(args, capsys)
