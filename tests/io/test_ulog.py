"""PX4 ULog through pyulog into the same samples as the tlog path (RflyMAD case), and damaged
copies of it: a reading with counts, or one LogError, nothing else."""

import random

import numpy as np
import pytest
from conftest import SHARED_LOGS
from scipy.spatial.transform import Rotation

from qball_gcs.core.telemetry import (
    AttitudeSample,
    ImuSample,
    MotorOutputSample,
    PositionSample,
    VehicleStatusSample,
)
from qball_gcs.io.logs.logfile import LogError
from qball_gcs.io.logs.ulog import read_ulog
from qball_gcs.replay.pipeline import summarise

RFLYMAD = SHARED_LOGS / "rflymad_TestCase_1_1000000000.ulg"
pytestmark = [
    pytest.mark.shared,
    pytest.mark.skipif(not RFLYMAD.exists(), reason=f"{RFLYMAD.name} not in shared logs"),
]


@pytest.fixture(scope="module")
def rflymad():
    return read_ulog(RFLYMAD)


def rows(log, topic):
    return len(log.ulog.get_dataset(topic).data["timestamp"])


def test_summary_of_the_rflymad_case(rflymad):
    summary = summarise(RFLYMAD)
    assert summary["format"] == "ulog" and summary["autopilot"] == "px4"
    assert summary["vehicle_type"] == "quadrotor"  # MAV_TYPE 2
    stamps = rflymad.ulog.get_dataset("vehicle_local_position").data["timestamp"]
    assert summary["duration_s"] == pytest.approx((stamps[-1] - stamps[0]) * 1e-6, abs=0.1)
    assert summary["messages"] == sum(len(d.data["timestamp"]) for d in rflymad.ulog.data_list)
    assert summary["streams"]["actuator_outputs"] == rows(rflymad, "actuator_outputs")
    assert summary["bad_packets"] == 0 and summary["missing"] == ["vehicle_parameters"]
    assert summary["events"] == []


def test_samples_per_topic_and_in_time_order(rflymad):
    samples = list(rflymad.iter_samples())
    times = [t for t, _ in samples]
    assert times == sorted(times)
    counts = {
        kind: sum(isinstance(s, kind) for _, s in samples)
        for kind in (
            PositionSample,
            AttitudeSample,
            MotorOutputSample,
            ImuSample,
            VehicleStatusSample,
        )
    }
    assert counts[PositionSample] == rows(rflymad, "vehicle_local_position")
    assert counts[AttitudeSample] == rows(rflymad, "vehicle_attitude")
    assert counts[MotorOutputSample] == rows(rflymad, "actuator_outputs")
    assert counts[ImuSample] == rows(rflymad, "sensor_combined")
    assert counts[VehicleStatusSample] == rows(rflymad, "vehicle_status")
    motors = [s for _, s in samples if isinstance(s, MotorOutputSample)]
    assert len(motors[0].pwm_us) == 6 and all(900 <= v <= 2000 for m in motors for v in m.pwm_us)
    assert any(s.armed for _, s in samples if isinstance(s, VehicleStatusSample))


def test_euler_angles_against_scipy(rflymad):
    data = rflymad.ulog.get_dataset("vehicle_attitude").data
    q = np.stack([data[f"q[{i}]"] for i in range(4)], axis=1).astype(np.float64)
    # scipy wants (x, y, z, w); intrinsic ZYX = yaw, pitch, roll.
    yaw, pitch, roll = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_euler("ZYX").T
    attitude = [s for _, s in rflymad.iter_samples() if isinstance(s, AttitudeSample)]
    got = np.array([(s.roll_rad, s.pitch_rad, s.yaw_rad) for s in attitude])
    np.testing.assert_allclose(got[:, 0], roll, atol=1e-5)
    np.testing.assert_allclose(got[:, 1], pitch, atol=1e-5)
    np.testing.assert_allclose(np.unwrap(got[:, 2] - yaw), 0.0, atol=1e-5)


def test_window_counts(rflymad):
    summary = summarise(RFLYMAD, from_s=10.0, to_s=20.0)
    stamps = rflymad.ulog.get_dataset("sensor_combined").data["timestamp"] * 1e-6 - rflymad.t0_s
    assert summary["streams"]["sensor_combined"] == int(np.sum((stamps >= 10) & (stamps <= 20)))
    assert summary["duration_s"] == pytest.approx(10.0)


def test_damaged_copies_read_or_fail_cleanly(tmp_path):
    data = RFLYMAD.read_bytes()
    rng = random.Random(2)
    copies = [data[:cut] for cut in (17, 3001, len(data) // 3 + 1, len(data) - 5)]
    for _ in range(3):
        damaged = bytearray(data)
        for _ in range(100):
            damaged[rng.randrange(len(damaged))] ^= 0xFF
        copies.append(bytes(damaged))
    for i, copy in enumerate(copies):
        path = tmp_path / f"damaged{i}.ulg"
        path.write_bytes(copy)
        try:
            log = read_ulog(path)
        except LogError as exc:
            assert str(exc).startswith(str(path))
            continue
        assert 0 <= log.duration_s <= 40.0  # damaged timestamps rejected, not trusted
        list(log.iter_samples())


def test_normalised_actuator_motors_become_microseconds():
    """PX4's actuator_motors (0..1, NaN while disarmed, NaN on channels without a motor) when a
    log has no actuator_outputs: 1000 + 1000 c us, disarmed 900 us, unused channels left out."""
    import numpy as np

    from qball_gcs.io.logs import ulog

    nan = float("nan")
    rows = {
        "timestamp": np.array([1_000_000, 1_100_000], dtype=np.uint64),
        "control[0]": np.array([nan, 0.25]), "control[1]": np.array([nan, 0.5]),
        "control[2]": np.array([nan, 0.0]), "control[3]": np.array([nan, 1.0]),
        "control[4]": np.array([nan, nan]),
    }  # fmt: skip

    class Log:
        def topic(self, name):
            return rows if name == "actuator_motors" else None

    samples = list(ulog._motor_outputs(Log()))
    assert [t for t, _ in samples] == pytest.approx([1.0, 1.1])
    assert samples[0][1].pwm_us == (900.0,) * 4
    assert samples[1][1].pwm_us == (1250.0, 1500.0, 1000.0, 2000.0)


def _outputs_and_motors(pwm_of, *, motors_hz=250.0, outputs_hz=10.0, seconds=4.0):
    """A PX4-like pair: actuator_motors at the controller's rate (0 while disarmed, the first
    second), actuator_outputs logged sparsely, output[i] = pwm_of(control) (900 disarmed)."""
    t_motor_us = np.arange(0, seconds, 1.0 / motors_hz) * 1e6 + 1e6
    armed = t_motor_us >= 2e6
    controls = [np.where(armed, 0.45 + 0.3 * np.sin(3.0 * t_motor_us * 1e-6 + i), 0.0)
                for i in range(4)]  # fmt: skip
    motors = {"timestamp": t_motor_us.astype(np.uint64)}
    motors |= {f"control[{i}]": c.astype(np.float32) for i, c in enumerate(controls)}
    motors |= {f"control[{i}]": np.full(len(t_motor_us), np.nan) for i in range(4, 8)}
    pick = np.arange(0, len(t_motor_us), int(motors_hz / outputs_hz))
    outputs = {"timestamp": motors["timestamp"][pick], "noutputs": np.full(len(pick), 4)}
    for i, c in enumerate(controls):
        outputs[f"output[{i}]"] = np.where(armed[pick], pwm_of(c[pick]), 900.0)
    return outputs, motors


def _log_of(outputs, motors):
    class Log:
        def topic(self, name):
            return {"actuator_outputs": outputs, "actuator_motors": motors}.get(name)

    return Log()


def test_fast_actuator_motors_replace_sparse_outputs_in_their_microseconds():
    """Outputs at 10 Hz, motors at 250 Hz (PX4 SIH's log): the motor rows, mapped by the line
    fitted between the two (here 1100 + 850 c, not the default range), 900 us held while the
    outputs say disarmed; the oracle is the PWM function itself at every motor row."""
    from qball_gcs.io.logs import ulog

    def pwm_of(c):
        return 1100.0 + 850.0 * c

    outputs, motors = _outputs_and_motors(pwm_of)
    samples = list(ulog._motor_outputs(_log_of(outputs, motors)))
    assert len(samples) == len(motors["timestamp"])
    t_s = np.array([t for t, _ in samples])
    pwm = np.array([s.pwm_us for _, s in samples])
    assert pwm.shape[1] == 4  # channels without a motor left out
    armed = t_s >= 2.0 + 0.1  # from the first output row that says armed
    expected = pwm_of(np.column_stack([motors[f"control[{i}]"] for i in range(4)]))
    assert pwm[armed] == pytest.approx(expected[armed], abs=0.05)
    assert np.all(pwm[t_s < 2.0] == 900.0)


def test_outputs_kept_when_motors_are_not_faster_or_not_on_a_line():
    """Motors logged as sparsely as outputs, or outputs through a thrust curve (not a line):
    the logged outputs themselves."""
    from qball_gcs.io.logs import ulog

    for outputs, motors in (
        _outputs_and_motors(lambda c: 1000.0 + 1000.0 * c, motors_hz=10.0),
        _outputs_and_motors(lambda c: 1000.0 + 1000.0 * c**2),
    ):
        samples = list(ulog._motor_outputs(_log_of(outputs, motors)))
        assert len(samples) == len(outputs["timestamp"])
        logged = np.array([s.pwm_us for _, s in samples])
        assert logged[:, 0] == pytest.approx(outputs["output[0]"])
