"""Fault detection, isolation and identification: the monitor's rules on synthetic estimates, and
the whole chain (closed-loop flight, injected rotor loss, UKF, monitor) against the known fault."""

import numpy as np
import pytest
from closed_loop import Scenario, feed, flyable_vehicle, simulate
from pydantic import ValidationError

from qball_gcs.core.fault import FaultDetected, FaultIdentified, FaultMonitor, MonitorTuning
from qball_gcs.core.ukf import RotorLossEstimator

# ---- the monitor on synthetic estimates -------------------------------------------------------


def _feed_constant(monitor, w_by_time, dt=0.01, t_end=3.0, sigma=0.02):
    events = []
    for k in range(int(round(t_end / dt)) + 1):
        t = k * dt
        events += monitor.step(t, w_by_time(t), np.full(4, sigma))
    return events


def _step_on_rotor(rotor, w, t_fault):
    def loss(t):
        out = np.zeros(4)
        if t >= t_fault:
            out[rotor - 1] = w
        return out

    return loss


def test_cusum_alarm_time_follows_drift_and_threshold():
    tuning = MonitorTuning(drift=0.1, threshold_s=0.021)
    events = _feed_constant(FaultMonitor(tuning), _step_on_rotor(3, 0.3, 1.0))
    detected = [e for e in events if isinstance(e, FaultDetected)]
    assert len(detected) == 1 and detected[0].rotor == 3
    # S grows by (0.3 - 0.1) per second from t = 1: passes 0.021 at the 11th sample
    assert detected[0].t_vehicle_s == pytest.approx(1.10, abs=1e-9)


def test_larger_threshold_trades_delay_for_fewer_alarms():
    bump = _step_on_rotor(1, 0.25, 1.0)

    def blip(t):  # a 0.1 s excursion to 0.25, then healthy again
        return bump(t) if t < 1.1 else np.zeros(4)

    def delay(threshold):
        events = _feed_constant(FaultMonitor(MonitorTuning(threshold_s=threshold)), bump)
        return events[0].t_vehicle_s - 1.0

    assert delay(0.005) < delay(0.02) < delay(0.08)
    assert _feed_constant(FaultMonitor(MonitorTuning(threshold_s=0.005)), blip)
    assert not _feed_constant(FaultMonitor(MonitorTuning(threshold_s=0.02)), blip)


def test_estimates_below_the_drift_never_alarm():
    rng = np.random.default_rng(0)
    monitor = FaultMonitor()
    for k in range(20000):
        assert not monitor.step(k * 0.01, rng.uniform(0.0, 0.099, 4), np.full(4, 0.02))
    assert np.all(monitor.statistic == 0.0)


def test_identification_waits_for_a_stable_estimate():
    tuning = MonitorTuning(ident_window_s=0.5, ident_spread=0.03)

    def settling(t):  # jumps to 0.5 at t = 1, then oscillates down to 0.4 by t = 2
        out = np.zeros(4)
        if t >= 1.0:
            out[1] = 0.4 + 0.1 * max(0.0, 2.0 - t) * np.cos(20 * t)
        return out

    events = _feed_constant(FaultMonitor(tuning), settling)
    identified = [e for e in events if isinstance(e, FaultIdentified)]
    assert len(identified) == 1 and identified[0].rotor == 2
    # spread over the window falls to 0.03 only once the envelope 0.2 (2 - t) is small enough
    assert 2.0 < identified[0].t_vehicle_s < 2.5
    assert identified[0].w == pytest.approx(0.4, abs=0.01)
    assert identified[0].sigma == pytest.approx(0.02)


def test_a_transient_that_settles_back_to_healthy_is_not_identified():
    def transient(t):
        out = np.zeros(4)
        if 1.0 <= t < 1.3:
            out[0] = 0.5
        return out

    events = _feed_constant(FaultMonitor(), transient)
    assert [type(e) for e in events] == [FaultDetected]


def test_an_uncertain_estimate_is_not_identified():
    monitor = FaultMonitor(MonitorTuning(ident_sigma_max=0.05))
    events = _feed_constant(monitor, _step_on_rotor(4, 0.4, 1.0), sigma=0.08)
    assert [type(e) for e in events] == [FaultDetected]


def test_stale_or_repeated_estimates_are_ignored_and_gaps_capped():
    monitor = FaultMonitor(MonitorTuning(max_dt_s=0.1, threshold_s=0.05))
    high = np.array([0.5, 0, 0, 0])
    assert not monitor.step(0.0, high, np.full(4, 0.02))
    assert not monitor.step(10.0, high, np.full(4, 0.02))  # a 10 s gap counts as 0.1 s
    assert monitor.statistic[0] == pytest.approx(0.04)
    assert not monitor.step(9.0, high, np.full(4, 0.02))  # older: ignored
    assert monitor.statistic[0] == pytest.approx(0.04)


def test_tuning_is_validated():
    with pytest.raises(ValidationError):
        MonitorTuning(drift=0.0)
    with pytest.raises(ValidationError):
        MonitorTuning(max_dt_s=1.0, ident_window_s=0.5)


# ---- the whole chain on a closed-loop flight ------------------------------------------------


@pytest.fixture(scope="module")
def vehicle(qball):
    return flyable_vehicle(qball)


def diagnose(vehicle, scenario, plant=None):
    """Fly the scenario (on `plant`, default the filter's own vehicle), run the UKF and the
    monitor; return the monitor's events."""
    run = simulate(plant or vehicle, scenario)
    estimator, monitor = RotorLossEstimator(vehicle, state0=run.truth[0]), FaultMonitor()
    events = []
    for sample in run.samples:
        feed(estimator, sample)
        if sample.kind == "attitude":  # one estimate per control tick, as a service would poll it
            events += monitor.observe(estimator.estimate())
    return events


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
@pytest.mark.parametrize("w", [0.2, 0.4, 0.6])
def test_rotor_fault_is_detected_isolated_and_identified(vehicle, rotor, w):
    t_fault = 5.0
    sc = Scenario(duration_s=10.5, fault_rotor=rotor, fault_w=w, fault_t_s=t_fault, seed=rotor)
    events = diagnose(vehicle, sc)
    detected = [e for e in events if isinstance(e, FaultDetected)]
    identified = [e for e in events if isinstance(e, FaultIdentified)]
    assert [e.rotor for e in detected] == [rotor], "alarm on another rotor"
    assert t_fault <= detected[0].t_vehicle_s <= t_fault + 0.5
    assert [e.rotor for e in identified] == [rotor]
    assert identified[0].t_vehicle_s <= t_fault + 5.0
    assert identified[0].w == pytest.approx(w, abs=0.05)
    assert identified[0].sigma < 0.05


def test_complete_loss_is_identified_before_the_vehicle_tumbles(vehicle):
    """w = 1 cannot be flown: the vehicle spins up and tumbles within a second or two (and then
    the estimates of the other rotors mean nothing). What must hold is what comes first."""
    sc = Scenario(duration_s=7.0, fault_rotor=3, fault_w=1.0, hover_z_m=30.0)
    events = diagnose(vehicle, sc)
    assert [(type(e), e.rotor) for e in events[:2]] == [(FaultDetected, 3), (FaultIdentified, 3)]
    assert events[0].t_vehicle_s <= 5.5 and events[1].t_vehicle_s <= 6.0
    assert events[1].w == pytest.approx(1.0, abs=0.05)


def test_pwm_telemetry_at_20_hz_is_enough(vehicle):
    """The controller runs at 100 Hz but reports its commands at 20 Hz (a SERVO_OUTPUT_RAW rate):
    the held input is wrong between samples, yet a 1 m move raises no alarm and the loss is
    still found. (At 10 Hz healthy estimates reach 0.14 during the move: too close to the drift.)
    """
    sc = Scenario(
        duration_s=10.5, fault_rotor=2, fault_w=0.4, pwm_every=5, waypoints=((1.0, 1.0, 0, 1.0),)
    )
    events = diagnose(vehicle, sc)
    assert [(type(e), e.rotor) for e in events] == [(FaultDetected, 2), (FaultIdentified, 2)]
    assert events[0].t_vehicle_s <= 5.5 and events[1].t_vehicle_s <= 10.0
    assert events[1].w == pytest.approx(0.4, abs=0.05)


def test_thrust_gain_error_reads_as_a_common_loss_without_alarm(vehicle):
    """The plant's K is 5 % below the filter's: healthy rotors look 5 % lost (below the drift, no
    alarm), and a 40 % loss is identified as the effective 1 - 0.95 * 0.6 = 0.43 it causes."""
    plant = vehicle.model_copy(update={"thrust_gain_n": 0.95 * vehicle.thrust_gain_n})
    sc = Scenario(duration_s=10.0, fault_rotor=2, fault_w=0.4, waypoints=((1.0, 1.0, 0.0, 1.0),))
    events = diagnose(vehicle, sc, plant=plant)
    assert [(type(e), e.rotor) for e in events] == [(FaultDetected, 2), (FaultIdentified, 2)]
    assert events[0].t_vehicle_s <= 5.5
    assert events[1].w == pytest.approx(1 - 0.95 * 0.6, abs=0.05)


def test_no_false_alarm_over_ten_minutes_of_noisy_flight(vehicle):
    """Four missions of 150 s (set-point steps in x, y and z up to 1.5 m, 20 deg of pitch),
    different noise seeds, 50 Hz control and telemetry: not a single event."""
    missions = [
        ((10, 1.5, 0, 1), (40, 1.5, -1, 1.5), (70, 0, -1, 0.7), (100, 0, 0, 1)),
        ((5, 0, 1.5, 1), (35, -1.5, 1.5, 1), (65, -1.5, 0, 1.3), (95, 0, 0, 1)),
        ((20, 0, 0, 2), (50, 1, 1, 2), (80, 0, 0, 1), (110, -1, -1, 1)),
        ((15, 1.5, 1.5, 1.5), (45, 0, 0, 1), (75, -1.5, 0, 1), (105, 0, 0, 0.6)),
    ]
    for seed, waypoints in enumerate(missions):
        sc = Scenario(
            duration_s=150.0, control_hz=50.0, position_every=2, waypoints=waypoints, seed=50 + seed
        )
        assert diagnose(vehicle, sc) == [], f"mission {seed}"
