"""Diagnosis over a telemetry radio's faults, in lockstep (sitl.fly_mission with a channel):
the real flight machine and fault pipeline on qball-sitl's plant, the encoded telemetry lost,
delayed, reordered and duplicated on the way down, the setpoints on the way up.

Before the pipeline knew its telemetry was degraded, 3 of these 40 healthy flights (25 % loss
each way, 150 +- 50 ms, 1 % duplicates) raised a fault on rotor 1 within 0.3 s of the leg's
start and were landed (exit 5 live)."""

from __future__ import annotations

import pytest

from qball_gcs.config.mission import load_mission
from qball_gcs.flight.machine import Outcome
from sitl import ScheduledFault, fly_mission
from sitl.channel import ChannelSpec, LossyChannel

BAD_RADIO = ChannelSpec(loss=0.25, latency_s=0.15, jitter_s=0.05, duplicate=0.01)
FAIR_RADIO = ChannelSpec(loss=0.10, latency_s=0.05, jitter_s=0.02, duplicate=0.01)
ALARMS = ("fault_detected", "fault_identified", "model_mismatch", "decision")


def test_the_channel_loses_delays_reorders_and_duplicates_as_specified():
    channel = LossyChannel(BAD_RADIO, seed=5)
    for k in range(20000):
        channel.send(k * 0.02, k)
    arrived = channel.due(1e9)
    assert channel.lost / channel.sent == pytest.approx(0.25, abs=0.01)
    assert channel.duplicated / (channel.sent - channel.lost) == pytest.approx(0.01, abs=0.003)
    assert len(arrived) == channel.sent - channel.lost + channel.duplicated
    overtaken = sum(b < a for a, b in zip(arrived, arrived[1:], strict=False))
    assert overtaken > 1000  # 100 ms of jitter on 20 ms spacing: reordered


@pytest.mark.parametrize("style", ["px4", "ardupilot"])
def test_no_false_alarm_over_20_flights_on_a_bad_radio(style):
    mission, config = load_mission("fig1a")
    for seed in range(20):
        result = fly_mission(mission, config, seed=seed, channel=BAD_RADIO, style=style)
        alarms = [e for e in result.events if e["event"] in ALARMS]
        assert alarms == [], (seed, alarms)
        assert result.outcome is Outcome.COMPLETE, (seed, result.reason)
        assert result.legs[-1].error_m < 0.01, seed


def test_an_injected_fault_is_still_found_on_a_fair_radio():
    mission, config = load_mission("fig2")
    fault = ScheduledFault(31.5, 2, 0.4)
    result = fly_mission(mission, config, faults=[fault], seed=1, channel=FAIR_RADIO)
    (detected,) = result.named("fault_detected")
    assert detected["rotor"] == 2 and 0.0 <= detected["t_vehicle_s"] - 31.5 <= 0.5
    (identified,) = result.named("fault_identified")
    assert identified["w"] == pytest.approx(0.4, abs=0.03)
    assert result.outcome is Outcome.COMPLETE and result.legs[-1].error_m < 0.05


def test_telemetry_too_poor_pauses_without_alarm_and_says_why():
    """Half the packets lost: diagnosis pauses (fdd_paused with the measured figures), raises
    no alarm, and the flight is not landed for it."""
    mission, config = load_mission("fig1a")
    awful = ChannelSpec(loss=0.5, latency_s=0.15, jitter_s=0.05, duplicate=0.01)
    result = fly_mission(mission, config, seed=2, channel=awful)
    assert [e for e in result.events if e["event"] in ALARMS] == []
    paused = result.named("fdd_paused")
    assert paused, [e["event"] for e in result.events]
    first = paused[0]
    assert first["cause"] in ("telemetry_poor", "stream_gap") and first["reason"]
    assert first["telemetry"]["pwm"]["loss"] > 0.3 or "gap" in first["reason"]
    assert result.outcome is Outcome.COMPLETE
