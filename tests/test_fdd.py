"""The fault-diagnosis pipeline on NED telemetry from closed-loop flights with a known injected
rotor loss (the oracle), in the order, frames and units the codec delivers."""

import math
import random

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from qball_gcs.core.fdd.frames import ModelFrameConverter
from qball_gcs.core.fdd.pipeline import FaultPipeline
from qball_gcs.core.fdd.settings import FddSettings
from qball_gcs.core.fdd.tracking import TrackingTuning
from qball_gcs.core.telemetry import AttitudeSample, MotorOutputSample, PositionSample
from qball_gcs.core.ukf import RotorLossEstimator
from qball_gcs.flight.status_texts import status_text
from tests.core.closed_loop import Scenario, flyable_vehicle, simulate
from tests.fdd_telemetry import status, telemetry_samples, without

T_FAULT_S = 5.0
BOOT_S = 100.0  # vehicle clock at the start of the flight
# The test flights start in the air (the model has no ground to take off from): FDD must not wait
# for the vehicle to climb above the lowest height it has seen, as it does after a take-off.
IN_AIR = FddSettings(airborne_min_height_m=0.0)
X_QUAD = IN_AIR.model_copy(update={"motor_outputs": (4, 3, 2, 1), "frame_yaw_offset_deg": 45.0})


@pytest.fixture(scope="module")
def vehicle(qball):
    return flyable_vehicle(qball)


@pytest.fixture(scope="module")
def rotor2_run(vehicle):
    """10.5 s of hover at 100 Hz, rotor 2 losing 40 % at 5 s."""
    sc = Scenario(duration_s=10.5, fault_rotor=2, fault_w=0.4, fault_t_s=T_FAULT_S, seed=2)
    return simulate(vehicle, sc)


def of(events, name):
    return [e for e in events if e["event"] == name]


def assert_rotor2_diagnosed(events, motor_output=2):
    detected, identified = of(events, "fault_detected"), of(events, "fault_identified")
    assert [e["rotor"] for e in detected] == [2], "alarm on another rotor"
    assert [e["rotor"] for e in identified] == [2]
    t_fault = BOOT_S + T_FAULT_S
    assert t_fault <= detected[0]["t_vehicle_s"] <= t_fault + 0.5
    assert identified[0]["t_vehicle_s"] <= t_fault + 5.0
    assert identified[0]["w"] == pytest.approx(0.40, abs=0.05)
    assert detected[0]["motor_output"] == identified[0]["motor_output"] == motor_output


def test_rotor_loss_is_diagnosed_from_ned_telemetry(vehicle, rotor2_run):
    samples = telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S)
    pipeline = FaultPipeline(vehicle, settings=IN_AIR)
    events = pipeline.feed_all(samples)
    assert_rotor2_diagnosed(events)
    assert of(events, "fdd_started")[0]["t_vehicle_s"] == pytest.approx(BOOT_S, abs=0.02)
    assert not of(events, "stream_missing") and not of(events, "fdd_stopped")
    # the recorded estimates: 10 Hz, w2 at 0.4 once settled, the others healthy
    trace = pipeline.estimates()
    assert np.diff(trace.t_vehicle_s) == pytest.approx(0.1, abs=1e-6)
    assert len(trace.t_vehicle_s) == pytest.approx(105, abs=2)
    settled = trace.t_vehicle_s > BOOT_S + T_FAULT_S + 2.0
    assert np.abs(trace.w[settled, 1] - 0.4).max() < 0.05
    assert np.abs(trace.w[settled][:, [0, 2, 3]]).max() < 0.1
    assert np.all(trace.sigma > 0)


def test_x_frame_and_autopilot_motor_order(vehicle, rotor2_run):
    """The same flight reported by an X-frame vehicle (body turned 45 deg from the model's,
    outputs in ArduPilot / PX4 quad-X order): model rotor 2 is output 3."""
    samples = telemetry_samples(
        rotor2_run, vehicle, boot_s=BOOT_S, motor_outputs=(4, 3, 2, 1), frame_yaw_offset_deg=45.0
    )
    assert_rotor2_diagnosed(FaultPipeline(vehicle, settings=X_QUAD).feed_all(samples), 3)
    # read as a plus frame in output order, the same telemetry blames the wrong rotors
    wrong = FaultPipeline(vehicle, settings=IN_AIR).feed_all(samples)
    assert [e["rotor"] for e in of(wrong, "fault_detected")] != [2]


def test_frame_turn_matches_an_independent_rotation(vehicle):
    converter = ModelFrameConverter(vehicle, X_QUAD)
    rng = np.random.default_rng(1)
    for roll, pitch, yaw in rng.uniform(-0.6, 0.6, (20, 3)):
        t, _, (phi, theta, psi, *_) = converter.convert(
            AttitudeSample(1.0, roll, pitch, yaw, 0, 0, 0)
        )
        # vehicle body in NED, turned -45 deg about body down = +45 deg about body up (paper)
        body = Rotation.from_euler("ZYX", [yaw, pitch, roll]) * Rotation.from_euler("z", -45, True)
        want_yaw, want_pitch, want_roll = body.as_euler("ZYX")
        assert (phi, -theta) == pytest.approx((want_roll, want_pitch), abs=1e-9)
        assert math.remainder(-psi - want_yaw, 2 * math.pi) == pytest.approx(0, abs=1e-9)


def test_microseconds_map_through_the_esc_mapping(vehicle):
    converter = ModelFrameConverter(vehicle, X_QUAD)
    us = (1100.0, 1200.0, 1300.0, 1400.0, 1500.0, 1600.0)
    _, kind, pwm = converter.convert(MotorOutputSample(2.0, us))
    assert kind == "pwm"
    assert pwm == pytest.approx([vehicle.us_to_pwm(us[i - 1]) for i in (4, 3, 2, 1)])
    assert converter.convert(MotorOutputSample(2.0, us[:3])) is None  # too few outputs
    assert converter.convert(MotorOutputSample(2.0, us, port=1)) is None  # outputs 17..32


def test_streams_out_of_order_and_duplicated_give_the_same_diagnosis(vehicle, rotor2_run):
    """Swap neighbours up to 30 ms apart and repeat 5 % of the samples, as a lossy link and a
    log of two links would: the reorder window puts them back."""
    samples = telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S)
    rng = random.Random(3)
    for i in range(0, len(samples) - 12, 7):
        j = i + rng.randrange(1, 12)
        if abs(samples[j].t_vehicle_s - samples[i].t_vehicle_s) <= 0.03:
            samples[i], samples[j] = samples[j], samples[i]
    for i in sorted(rng.sample(range(len(samples)), len(samples) // 20), reverse=True):
        samples.insert(i + 1, samples[i])
    pipeline = FaultPipeline(vehicle, settings=IN_AIR)
    events = pipeline.feed_all(samples)
    assert_rotor2_diagnosed(events)
    assert pipeline.estimator.counts.out_of_order == 0


def test_a_radio_link_gives_the_same_diagnosis(vehicle, rotor2_run):
    """Through sitl's radio model (25 % lost, 150 +- 50 ms: reordered by up to 100 ms, 1 %
    twice): the reorder window grows to the measured depth, nothing reaches the estimator out
    of order, and the fault is found on rotor 2 alone."""
    from sitl.channel import ChannelSpec, LossyChannel

    channel = LossyChannel(ChannelSpec(0.25, 0.15, 0.05, 0.01), seed=4)
    for sample in telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S):
        channel.send(sample.t_vehicle_s, sample)
    pipeline = FaultPipeline(vehicle, settings=IN_AIR)
    events = pipeline.feed_all(channel.due(float("inf")))
    assert_rotor2_diagnosed(events)
    counts = pipeline.estimator.counts
    assert counts.out_of_order == 0
    assert 0.09 <= pipeline.quality.reorder_depth_s() <= 0.1
    assert not of(events, "fdd_paused")  # degraded, not too poor


def test_no_motor_outputs_says_so_and_never_starts(vehicle, rotor2_run):
    samples = without(telemetry_samples(rotor2_run, vehicle), MotorOutputSample)
    pipeline = FaultPipeline(vehicle, settings=IN_AIR)
    events = pipeline.feed_all(samples)
    assert [(e["event"], e["stream"]) for e in events] == [("stream_missing", "pwm")]
    assert events[0]["t_vehicle_s"] == pytest.approx(0.5, abs=0.02)
    assert not pipeline.running and pipeline.time_running_s == 0.0


def test_a_position_dropout_pauses_fdd_and_it_resumes(vehicle, rotor2_run):
    """A 1 s gap in the position stream: one fdd_paused (the gap is longer than telemetry
    quality allows, 0.3 s, before the stream's 0.5 s timeout) and one fdd_resumed, not a stop
    and a start; the fault at 5 s is still found."""
    samples = without(telemetry_samples(rotor2_run, vehicle), PositionSample, 2.0, 3.0)
    pipeline = FaultPipeline(vehicle, settings=IN_AIR)
    events = pipeline.feed_all(samples)
    names = [e["event"] for e in events]
    assert names[:3] == ["fdd_started", "fdd_paused", "fdd_resumed"]
    assert "fdd_stopped" not in names and "stream_missing" not in names
    paused = events[1]
    assert paused["cause"] == "telemetry_poor" and "position stream has a gap" in paused["reason"]
    assert paused["t_vehicle_s"] == pytest.approx(2.35, abs=0.06)  # judged every 0.1 s
    assert paused["telemetry"]["position"]["longest_gap_s"] > 0.3
    # back after a second without gaps
    assert events[2]["t_vehicle_s"] == pytest.approx(4.0, abs=0.05)
    assert events[2]["paused_s"] == pytest.approx(1.65, abs=0.1)
    assert [e["rotor"] for e in of(events, "fault_identified")] == [2]
    assert pipeline.time_running_s == pytest.approx(10.5 - 1.65, abs=0.1)


def test_on_the_ground_and_disarmed_fdd_waits(vehicle, rotor2_run):
    """Motors idle (ESC minimum) then a disarm mid-flight: no estimator on the ground."""
    samples = telemetry_samples(rotor2_run, vehicle)
    idle = [
        MotorOutputSample(s.t_vehicle_s, (1000.0,) * 8) if isinstance(s, MotorOutputSample) else s
        for s in samples
        if s.t_vehicle_s < 3.0
    ]
    pipeline = FaultPipeline(vehicle, settings=IN_AIR)
    assert pipeline.feed_all(idle) == []
    pipeline = FaultPipeline(vehicle, settings=IN_AIR)
    flight = [s for s in samples if s.t_vehicle_s < 4.0]
    flight.insert(len(flight) // 2, status(flight[len(flight) // 2].t_vehicle_s, armed=False))
    events = pipeline.feed_all(flight)
    assert [e["event"] for e in events] == ["fdd_started", "fdd_stopped"]
    assert events[1]["reason"] == "disarmed"


def test_a_reboot_starts_afresh(vehicle, rotor2_run):
    """Vehicle time jumps back (the vehicle rebooted): the fault of the first flight does not
    carry into the second, which is diagnosed on its own."""
    first = [s for s in telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S)]
    second = telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S)
    events = FaultPipeline(vehicle, settings=IN_AIR).feed_all(first + second)
    stops = of(events, "fdd_stopped")
    assert [e["reason"] for e in stops] == ["vehicle time went back (reboot)"]
    assert [e["rotor"] for e in of(events, "fault_identified")] == [2, 2]


def test_end_stops_diagnosis_for_good(vehicle, rotor2_run):
    """end() (the mission is landing): fdd_stopped with its reason and no restart, nor any
    alarm, from whatever the vehicle sends after, a rotor fault included."""
    samples = telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S)
    before = [s for s in samples if s.t_vehicle_s < BOOT_S + T_FAULT_S - 1.0]
    after = [s for s in samples if s.t_vehicle_s >= BOOT_S + T_FAULT_S - 1.0]
    pipeline = FaultPipeline(vehicle, settings=IN_AIR)
    events = [e for s in before for e in pipeline.feed(s)]
    assert [e["event"] for e in events] == ["fdd_started"]
    ended = pipeline.end("landing")
    assert [(e["event"], e["reason"]) for e in ended] == [("fdd_stopped", "landing")]
    assert pipeline.feed_all(after) == [] and not pipeline.running
    # the same samples without end(): the fault is found (the test can fail)
    assert of(FaultPipeline(vehicle, settings=IN_AIR).feed_all(samples), "fault_identified")


def test_model_mismatch_is_one_event_per_episode_with_its_count(vehicle, rotor2_run):
    """A second rotor alarming while rotor 2's fault is being diagnosed (a monitor made to say so
    0.5 s after the fault, as a model that does not fit would): one model_mismatch when the
    episode ends, counting every alarm in it, not one per alarm."""
    from collections import deque

    from qball_gcs.core.fault import FaultDetected, FaultMonitor

    t_second_s = BOOT_S + T_FAULT_S + 0.5

    class SecondRotorToo(FaultMonitor):
        def step(self, t_s, loss, loss_sigma):
            events = super().step(t_s, loss, loss_sigma)
            if t_s >= t_second_s and 3 not in self._detected:
                self._detected[3] = FaultDetected(3, float(t_s))
                self._windows[3] = deque()
                events = (*events, self._detected[3])
            return events

    samples = telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S)
    pipeline = FaultPipeline(vehicle, settings=IN_AIR, monitor_cls=SecondRotorToo)
    events = pipeline.feed_all(samples)
    alarms = [e for e in events if e["event"] in ("fault_detected", "fault_identified")]
    assert [(e["event"], e["rotor"]) for e in alarms[:2]] == [
        ("fault_detected", 2),
        ("fault_detected", 3),
    ]
    in_episode = alarms[1:]  # from the second rotor's alarm on
    assert len(in_episode) >= 2  # rotor 2 is identified in it, at least
    [mismatch] = of(events, "model_mismatch")
    assert mismatch["rotors"] == [2, 3] and mismatch["count"] == len(in_episode)
    assert mismatch["t_start_s"] == in_episode[0]["t_vehicle_s"] == mismatch["t_vehicle_s"]
    assert mismatch["t_end_s"] == in_episode[-1]["t_vehicle_s"]
    assert events.index(mismatch) > events.index(in_episode[-1])  # reported when it ends


# ---- the tracking check (core/fdd/tracking.py): a filter that has lost track ---------------


def _losing_track(from_s, to_s):
    """The estimator, but its innovations 1000 times their scatter between two vehicle times
    (what a filter that has lost track reports)."""

    class Losing(RotorLossEstimator):
        def update_stacked(self, t_s, **measurements):
            used = super().update_stacked(t_s, **measurements)
            if used and from_s <= t_s < to_s:
                self.last_nis_per_dim["stacked"] *= 1000.0
            return used

    return Losing


def test_a_fault_transient_does_not_pause(vehicle, rotor2_run):
    samples = telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S)
    events = FaultPipeline(vehicle, settings=IN_AIR).feed_all(samples)
    assert not of(events, "fdd_paused")
    assert [e["rotor"] for e in of(events, "fault_detected")] == [2]


def test_lost_track_pauses_once_and_resumes_when_it_tracks(vehicle, rotor2_run):
    # lost after the model-fit window (2 s), tried again soon, so that it resumes before the fault
    tracking = TrackingTuning(window_s=1.0, retry_after_s=0.5)
    settings = IN_AIR.model_copy(update={"tracking": tracking, "restored_after_s": 0.5})
    cls = _losing_track(BOOT_S + 2.1, BOOT_S + 3.0)
    samples = telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S)
    events = FaultPipeline(vehicle, settings=settings, estimator_cls=cls).feed_all(samples)
    paused, resumed = of(events, "fdd_paused"), of(events, "fdd_resumed")
    assert len(paused) == 1 and len(resumed) == 1
    assert paused[0]["cause"] == resumed[0]["cause"] == "model_misfit"
    assert paused[0]["median_nis_per_dim"] > 5.0 and paused[0]["reason"]
    assert "telemetry" in paused[0]  # the same shape as the other pauses
    assert BOOT_S + 2.5 <= paused[0]["t_vehicle_s"] <= BOOT_S + 2.7  # half the window missed
    # restarted after the retry delay and good telemetry, resumed after a full good window
    assert paused[0]["t_vehicle_s"] + 1.5 <= resumed[0]["t_vehicle_s"] < BOOT_S + T_FAULT_S
    assert [e["rotor"] for e in of(events, "fault_detected")] == [2]
    assert BOOT_S + T_FAULT_S <= of(events, "fault_detected")[0]["t_vehicle_s"] <= BOOT_S + 5.5
    assert status_text({"event": "fdd_paused", **paused[0]})[1].endswith("model misfit")


def test_a_model_that_keeps_missing_stays_paused_without_alarms(vehicle, rotor2_run):
    settings = IN_AIR.model_copy(update={"tracking": TrackingTuning(retry_after_s=0.5)})
    cls = _losing_track(BOOT_S + 2.1, math.inf)  # after the model-fit window
    samples = telemetry_samples(rotor2_run, vehicle, boot_s=BOOT_S)
    events = FaultPipeline(vehicle, settings=settings, estimator_cls=cls).feed_all(samples)
    assert [e["cause"] for e in of(events, "fdd_paused")] == ["model_misfit"]  # retried quietly
    assert not of(events, "fdd_resumed")
    assert not of(events, "fault_detected") and not of(events, "model_mismatch")
