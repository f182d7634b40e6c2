"""STATUSTEXT for the operator: the events a pilot must know, with their severity and a line that
fits one MAVLink message; the texts of a whole faulty flight (sitl.fly_mission), not only of
records written by hand."""

from __future__ import annotations

import pytest

from qball_gcs.config.mission import load_mission
from qball_gcs.flight.status_texts import (
    CRITICAL,
    ERROR,
    INFO,
    NOTICE,
    WARNING,
    status_text,
)
from qball_gcs.io.operator import TEXT_BYTES
from sitl import ScheduledFault, fly_mission


@pytest.mark.parametrize(
    ("record", "expected"),
    [
        ({"event": "leg_started", "leg": "leg 1", "settling_time_s": 5.4605, "binding": "pitch"},
         (INFO, "QB leg 1: t_s 5.46 s, pitch binds")),
        ({"event": "leg_started", "leg": "takeoff", "settling_time_s": 2.1, "binding": "rotor2"},
         (INFO, "QB takeoff: t_s 2.10 s, rotor 2 binds")),
        ({"event": "leg_started", "leg": "leg 2", "settling_time_s": 3.0, "binding": None},
         (INFO, "QB leg 2: t_s 3.00 s, no limit binds")),
        ({"event": "fault_detected", "rotor": 2, "motor_output": 2},
         (CRITICAL, "QB rotor 2 fault detected")),
        ({"event": "fdd_paused", "cause": "stream_gap", "reason": "imu stream silent for 0.40 s"},
         (WARNING, "QB diagnosis paused: telemetry gap")),
        ({"event": "fdd_paused", "cause": "clock_rate", "reason": "..."},
         (WARNING, "QB diagnosis paused: simulator too fast")),
        ({"event": "fdd_resumed", "cause": "stream_gap", "paused_s": 0.4},
         (NOTICE, "QB diagnosis resumed")),
        ({"event": "fault_detected", "rotor": 2, "motor_output": 4},
         (CRITICAL, "QB rotor 2 (motor 4) fault detected")),
        ({"event": "fault_identified", "rotor": 2, "motor_output": 2, "w": 0.4012, "sigma": 0.0104},
         (WARNING, "QB rotor 2 lost 40% (w 0.40 sd 0.01)")),
        ({"event": "replanned", "settling_time_s": 7.123, "binding": "rotor2",
          "reason": "fault: continue"},
         (NOTICE, "QB re-planned (fault): t_s 7.12 s, rotor 2 binds")),
        ({"event": "replanned", "settling_time_s": 3.1, "binding": "pitch",
          "reason": "link restored"},
         (NOTICE, "QB re-planned (link back): t_s 3.10 s, pitch binds")),
        ({"event": "decision", "decision": "return", "reason": "target out of reach"},
         (WARNING, "QB returning home: target out of reach")),
        ({"event": "decision", "decision": "land", "reason": "fault not identified within 8 s"},
         (CRITICAL, "QB landing: fault not identified within 8 s")),
        ({"event": "link_restored"}, (NOTICE, "QB link restored")),
        ({"event": "link_lost"}, (WARNING, "QB link to vehicle lost: setpoints stopped")),
        ({"event": "fdd_not_applicable", "reason": "model_misfit", "misfit": "hover"},
         (WARNING, "QB diagnosis off: model does not fit vehicle")),
        ({"event": "fdd_not_applicable", "vehicle_type": "hexarotor"},
         (WARNING, "QB diagnosis off: vehicle is a hexarotor")),
        ({"event": "pilot_override", "phase": "leg"},
         (WARNING, "QB pilot override: setpoints stopped")),
        ({"event": "mission_complete", "legs": [{}]}, (INFO, "QB mission complete: 1 leg")),
        ({"event": "error", "message": "mission refused: too far", "outcome": "refused"},
         (ERROR, "QB error: mission refused: too far")),
    ],
)  # fmt: skip
def test_each_event_a_pilot_must_know(record, expected):
    assert status_text(record) == expected


@pytest.mark.parametrize(
    "record",
    [
        {"event": "waiting", "reason": "no GPS fix"},  # many, and the autopilot says why
        {"event": "connected", "url": "udpin:127.0.0.1:14550"},
        {"event": "decision", "decision": "continue", "reason": "..."},  # `replanned` says it
        {"event": "mode", "mode": "OFFBOARD"},  # our own switch, no reason: the GCS shows modes
        {"event": "error", "message": "the vehicle left OFFBOARD", "outcome": "pilot_override"},
        {"event": "no_such_event"},
    ],
)
def test_bookkeeping_is_not_said(record):
    assert status_text(record) is None


def test_a_faulty_flight_tells_the_pilot_each_step():
    """Fig 2 in lockstep: fault, hold, identification, re-plan, landing, each said once and in
    order, every line within one STATUSTEXT."""
    mission, config = load_mission("fig2")
    result = fly_mission(mission, config, faults=[ScheduledFault(31.5, 2, 0.4)], seed=1)
    said = [(e["event"], status_text(e)) for e in result.events]
    said = [(event, text) for event, text in said if text is not None]
    assert all(len(text.encode()) <= TEXT_BYTES for _, (_, text) in said), said
    kinds = [event for event, _ in said]
    order = ["leg_started", "fault_detected", "hold_started", "fault_identified", "replanned",
             "leg_done", "landed"]  # fmt: skip
    assert [kinds.index(kind) for kind in order] == sorted(kinds.index(kind) for kind in order)
    severity = dict(said)
    assert severity["fault_detected"] == (CRITICAL, "QB rotor 2 fault detected")
    assert severity["fault_identified"][0] == WARNING
    assert "lost 40%" in severity["fault_identified"][1]
