"""Whole missions in lockstep (sitl.fly_mission): the flight state machine, the fault pipeline and
the simulated Qball-X4 on one virtual clock. The paper's Fig 1(a) and Fig 2, in about a second
each, and the outcomes a live `connect` reports."""

from __future__ import annotations

import pytest

from qball_gcs.config.mission import load_mission
from qball_gcs.flight.machine import Outcome
from sitl import ScheduledFault, flight, fly_mission


def test_fig1a_flies_as_planned():
    mission, config = load_mission("fig1a")
    result = fly_mission(mission, config, seed=3)
    assert result.outcome is Outcome.COMPLETE
    (leg,) = result.legs
    assert leg.settling_time_s == pytest.approx(5.46, abs=0.01) and leg.binding == "pitch"
    assert leg.error_m < 0.01
    assert leg.peak_pitch_deg == pytest.approx(10.0, abs=0.6)  # the limit the plan rides
    kinds = [e["event"] for e in result.events]
    assert kinds[0] == "preflight" and kinds[-1] == "landed"
    assert "fault_detected" not in kinds  # a healthy flight raises no alarm
    assert kinds.count("leg_started") == 2  # take-off and the leg


def test_fig2_fault_is_held_identified_and_replanned():
    mission, config = load_mission("fig2")
    result = fly_mission(mission, config, faults=[ScheduledFault(31.5, 2, 0.4)], seed=1)
    assert result.outcome is Outcome.COMPLETE
    (detected,) = result.named("fault_detected")
    assert detected["rotor"] == 2 and 31.5 < detected["t_vehicle_s"] < 31.5 + 0.15
    (identified,) = result.named("fault_identified")
    assert identified["w"] == pytest.approx(0.4, abs=0.02)
    (replanned,) = result.named("replanned")
    assert replanned["settling_time_s"] >= replanned["healthy_settling_time_s"]
    kinds = [e["event"] for e in result.events]
    order = ["fault_detected", "hold_started", "fault_identified", "decision", "replanned",
             "leg_done", "landed"]  # fmt: skip
    assert [k for k in kinds if k in order] == order
    assert result.legs[0].error_m < 0.02


def test_a_complete_rotor_loss_lands_with_the_reason():
    mission, config = load_mission("fig2")
    result = fly_mission(mission, config, faults=[ScheduledFault(31.5, 2, 1.0)], seed=1)
    assert result.outcome is Outcome.FAULT_LANDED
    (decision,) = result.named("decision")
    assert decision["decision"] == "land" and result.reason == decision["reason"]
    assert result.events[-1]["event"] == "landed"


def test_a_flight_is_deterministic_for_its_seed():
    mission, config = load_mission("fig1a")
    first, again = (fly_mission(mission, config, seed=7) for _ in range(2))
    assert first.events == again.events
    other = fly_mission(mission, config, seed=8)
    assert other.legs[0].error_m != first.legs[0].error_m


def test_the_direct_telemetry_flies_as_the_mavlink_messages_do():
    """The lockstep flight's samples straight from the readings (sitl.vehicle.samples) against
    every message built and decoded as over a link: the same flight, event for event."""
    mission, config = load_mission("fig2")
    faults = [ScheduledFault(31.5, 2, 0.4)]
    direct, mavlink = (fly_mission(mission, config, faults=faults, seed=4, mavlink_telemetry=m)
                       for m in (False, True))  # fmt: skip
    assert direct.named("fault_identified")  # diagnosis ran and acted
    assert direct.events == mavlink.events
    assert direct.t_end_s == mavlink.t_end_s


def test_quiet_substeps_run_together_fly_the_same_flight(monkeypatch):
    """fly_mission simulates the substeps at which nothing is due in one advance() with the
    one before; every substep on its own (nothing ever quiet) gives the same flight."""
    mission, config = load_mission("fig2")
    faults = [ScheduledFault(31.5, 2, 0.4)]
    merged = fly_mission(mission, config, faults=faults, seed=4)
    monkeypatch.setattr(flight._LockstepVehicle, "quiet_until", lambda self, t_s: False)
    each = fly_mission(mission, config, faults=faults, seed=4)
    assert merged.named("fault_identified")
    assert merged.events == each.events and merged.t_end_s == each.t_end_s
