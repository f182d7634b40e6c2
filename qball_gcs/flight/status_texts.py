"""What a pilot must know, as STATUSTEXT: a session event (shared/events.py record) to a MAVLink
severity and a short line for the operator's ground station, or None for events that are only
bookkeeping. Pure: no I/O; io/operator.py sends the result (chunked when longer than 50 bytes).

Severities follow MAV_SEVERITY (RFC 5424): a rotor fault is a primary system failing
(CRITICAL); landing because of it is CRITICAL too; what changes the flight without danger
(return, pilot override, link lost, diagnosis off) is a WARNING; re-plans and link restored are
NOTICE; routine progress is INFO. Every line starts with "QB" so that it reads apart from the
autopilot's own texts.
"""

from __future__ import annotations

EMERGENCY, ALERT, CRITICAL, ERROR, WARNING, NOTICE, INFO, DEBUG = range(8)  # MAV_SEVERITY
PREFIX = "QB"
# errors that only repeat what the event before them said (pilot_override, decision: land)
_SAID_BEFORE = frozenset({"pilot_override", "fault_landed"})


def status_text(record: dict) -> tuple[int, str] | None:
    """(MAV_SEVERITY, text) for an event record the pilot must see, else None."""
    render = _RENDER.get(record.get("event"))
    if render is None:
        return None
    said = render(record)
    if said is None:
        return None
    severity, text = said
    return severity, f"{PREFIX} {text}"


def _binding(name: str | None) -> str:
    """`rotor2` -> `rotor 2 binds`; None -> `no limit binds`."""
    if not name:
        return "no limit binds"
    if name.startswith("rotor") and name[5:].isdigit():
        return f"rotor {name[5:]} binds"
    return f"{name} binds"


def _rotor(record: dict) -> str:
    """The model's rotor, and the autopilot's motor output when it is numbered otherwise."""
    rotor, output = record.get("rotor"), record.get("motor_output")
    if output is None or output == rotor:
        return f"rotor {rotor}"
    return f"rotor {rotor} (motor {output})"


def _leg_started(r: dict):
    return INFO, f"{r['leg']}: t_s {r['settling_time_s']:.2f} s, {_binding(r.get('binding'))}"


def _leg_done(r: dict):
    return INFO, f"{r['leg']} done: error {r['error_m']:.2f} m"


def _fault_detected(r: dict):
    return CRITICAL, f"{_rotor(r)} fault detected"


def _hold_started(r: dict):
    return NOTICE, f"holding to diagnose rotor {r['rotor']}"


def _fault_identified(r: dict):
    w, sigma = r["w"], r["sigma"]
    return WARNING, f"{_rotor(r)} lost {w:.0%} (w {w:.2f} sd {sigma:.2f})"


def _decision(r: dict):
    decision = r.get("decision")
    if decision == "return":
        return WARNING, f"returning home: {r['reason']}"
    if decision == "land":
        return CRITICAL, f"landing: {r['reason']}"
    return None  # continue: `replanned` says it


def _replanned(r: dict):
    reason = r.get("reason", "")
    why = {"fault: continue": "fault", "fault: return": "to home", "link restored": "link back"}
    plan = f"t_s {r['settling_time_s']:.2f} s, {_binding(r.get('binding'))}"
    return NOTICE, f"re-planned ({why.get(reason, reason)}): {plan}"


def _not_applicable(r: dict):
    if r.get("reason") == "model_misfit":
        return WARNING, "diagnosis off: model does not fit vehicle"
    return WARNING, f"diagnosis off: vehicle is a {r.get('vehicle_type', 'non-quadrotor')}"


def _mismatch(r: dict):
    rotors = ", ".join(str(rotor) for rotor in r.get("rotors", []))
    return WARNING, f"diagnosis: alarms on rotors {rotors} at once"


def _mode(r: dict):
    reason = r.get("reason")
    return (NOTICE, f"mode {r['mode']}: {reason}") if reason else None


def _error(r: dict):
    if r.get("outcome") in _SAID_BEFORE:
        return None
    return ERROR, f"error: {r['message']}"


def _mission_complete(r: dict):
    legs = r.get("legs", [])
    return INFO, f"mission complete: {len(legs)} leg{'s' if len(legs) != 1 else ''}"


_PAUSE_CAUSE = {  # fdd_paused's causes (core/fdd/pipeline.py, flight/fault_supervisor.py)
    "clock_rate": "simulator too fast",
    "stream_gap": "telemetry gap",
    "telemetry_poor": "telemetry too poor",
    "model_misfit": "model misfit",
}

_RENDER = {
    "leg_started": _leg_started,
    "leg_done": _leg_done,
    "fault_detected": _fault_detected,
    "hold_started": _hold_started,
    "fault_identified": _fault_identified,
    "decision": _decision,
    "replanned": _replanned,
    "link_lost": lambda r: (WARNING, "link to vehicle lost: setpoints stopped"),
    "link_restored": lambda r: (NOTICE, "link restored"),
    "fdd_not_applicable": _not_applicable,
    "model_mismatch": _mismatch,
    "fdd_paused": lambda r: (
        WARNING,
        f"diagnosis paused: {_PAUSE_CAUSE.get(r.get('cause'), 'telemetry')}",
    ),
    "fdd_resumed": lambda r: (NOTICE, "diagnosis resumed"),
    "fdd_started": lambda r: (INFO, "diagnosis running"),
    "fdd_stopped": lambda r: (NOTICE, f"diagnosis stopped: {r.get('reason', '')}"),
    "pilot_override": lambda r: (WARNING, "pilot override: setpoints stopped"),
    "mode": _mode,
    "landed": lambda r: (INFO, "landed"),
    "mission_complete": _mission_complete,
    "error": _error,
}
