"""RflyMAD end to end: the X450 identified on the healthy part of ONE flight (TestCase 1, the
bundled preset `rflymad_x450`), then every shared flight replayed with it.

Labels (read here only, never by the pipeline): `rfly_ctrl_lxl`, 10 Hz; the fault is on from
its first sample with a non-zero index, with controls[0] the effectiveness motor 1 keeps. The
label is sampled at 10 Hz, so the motor fails somewhere between the label's previous sample
(still healthy) and the first faulty one; the IMU shows the rates leaving hover 32 to 60 ms
before that first faulty label sample in every flight. "Before onset" therefore means before
the last healthy label sample.

What the logs show against those labels: in all seven flights the specific force drops by a
quarter (one whole rotor) within 30 ms, before the controller has reacted, and motor 1 is then
held at 2000 us while the vehicle still tumbles and falls: with 40 to 70 % of its thrust left
(controls[0] 0.3 .. 0.6) full throttle would hold it. Motor 1 is lost entirely in every flight;
w = 1 - controls[0] is not what these flights flew, and w_hat is pinned to what they did.
"""

import numpy as np
import pytest
from conftest import SHARED_LOGS

from qball_gcs.config.vehicle import load_vehicle_config
from qball_gcs.replay.fdd import ReplayFdd
from qball_gcs.replay.pipeline import iter_telemetry, open_log

FLIGHTS = sorted(SHARED_LOGS.glob("rflymad_TestCase_*.ulg"))
# per flight: w_hat of output 1, mean over the 0.5 s after the first alarm (pinned to +-0.05).
# Later the vehicle is upside down, its gyro clips at 4.36 rad/s and the estimate swings.
W_HAT = {1: 0.858, 2: 0.905, 3: 0.872, 4: 0.872, 5: 0.838, 6: 0.857, 7: 0.805}

pytestmark = [
    pytest.mark.shared,
    pytest.mark.skipif(not FLIGHTS, reason=f"shared RflyMAD logs not in {SHARED_LOGS}"),
]


def _label(path):
    from pyulog import ULog

    data = ULog(str(path), ["rfly_ctrl_lxl"]).data_list[0].data
    faulty = np.nonzero(data["index"])[0]
    t_s = data["timestamp"] * 1e-6
    return float(t_s[faulty[0] - 1]), float(t_s[faulty[0]]), float(data["controls[0]"][faulty[0]])


@pytest.fixture(scope="module")
def config():
    return load_vehicle_config("rflymad_x450")


@pytest.mark.parametrize("path", FLIGHTS, ids=lambda p: p.name.split("_")[2])
def test_motor_1_is_detected_at_onset_and_stays_isolated(path, config):
    last_healthy_s, onset_s, kept = _label(path)
    replay = ReplayFdd(config)
    events = replay(iter_telemetry(open_log(path)))
    started = [e for e in events if e["event"] == "fdd_started"]
    assert len(started) == 1 and started[0]["t_vehicle_s"] < onset_s - 15.0  # from lift-off
    assert not [e for e in events if e["event"] == "fdd_not_applicable"]  # the model fits
    alarms = [e for e in events if e["event"] == "fault_detected"]
    first = alarms[0]
    # no alarm while the label was healthy; the first within 0.2 s of onset, on output 1
    assert last_healthy_s < first["t_vehicle_s"] <= onset_s + 0.2
    assert first["motor_output"] == 1
    # still isolated 2 s later: no other rotor, no model_mismatch (FDD stops at the crash,
    # disarmed or back on the ground 1.9-2.1 s after onset: this covers the rest of the flight)
    later = [e for e in events if e["t_vehicle_s"] <= onset_s + 2.0]
    assert [e["motor_output"] for e in later if e["event"] == "fault_detected"] == [1]
    assert not [e for e in later if e["event"] == "model_mismatch"]
    # w_hat of output 1 (model rotor 4) just after the alarm: a near-total loss
    trace = replay.trace
    t = trace.t_vehicle_s
    after = (t >= first["t_vehicle_s"]) & (t < first["t_vehicle_s"] + 0.45)
    w_hat = float(trace.w[after, first["rotor"] - 1].mean())
    k = int(np.searchsorted(t, first["t_vehicle_s"] + 0.1))
    case = int(path.name.split("_")[2])
    assert w_hat == pytest.approx(W_HAT[case], abs=0.05)
    if kept >= 0.3:  # where the label says the vehicle keeps flying: it did not
        assert abs(w_hat - 1.0) < abs(w_hat - (1.0 - kept))
    others = np.delete(trace.w[k], first["rotor"] - 1)
    assert np.all(np.abs(others) < 1e-3)  # held at 0 once the fault is isolated


@pytest.mark.parametrize("path", FLIGHTS, ids=lambda p: p.name.split("_")[2])
def test_every_flight_loses_a_whole_rotor(path):
    """The evidence for w = 1 that needs no model: 30 ms after the rates leave hover (before
    the controller has answered) the specific force has dropped by a quarter, one rotor of four,
    whatever controls[0] says."""
    from pyulog import ULog

    last_healthy_s, _, _ = _label(path)
    imu = ULog(str(path), ["sensor_combined"]).data_list[0].data
    t = imu["timestamp"] * 1e-6
    gyro = np.abs(imu["gyro_rad[0]"])
    az = imu["accelerometer_m_s2[2]"]
    leave = t[np.argmax((t > last_healthy_s - 0.1) & (gyro > 0.05))]
    before = az[(t > leave - 1.0) & (t < leave - 0.05)].mean()
    after = az[(t > leave + 0.025) & (t < leave + 0.035)].mean()
    assert 0.2 < 1.0 - after / before < 0.3
