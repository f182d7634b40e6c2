"""Every script in examples/ runs as a user would run it (from another folder) and says what it
should: the examples are the guide to the Python API, so a broken one is a broken guide."""

import os
import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name: str, *args: str, cwd: Path) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args], cwd=cwd, capture_output=True, text=True,
        timeout=300, env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_every_example_is_tested():
    tested = {"plan_and_fly.py", "fault_in_lockstep.py", "replay_a_log.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_plan_and_fly(tmp_path):
    out = run_example("plan_and_fly.py", cwd=tmp_path)
    assert "settling time 5.4605 s, binding limit pitch" in out
    arrived_mm = float(out.split("arrived within ")[1].split(" mm")[0])
    assert arrived_mm < 10.0


def test_fault_in_lockstep(tmp_path):
    out = run_example("fault_in_lockstep.py", cwd=tmp_path)
    names = [line.split()[2] for line in out.splitlines() if " s  " in line]
    assert names[names.index("fault_detected"):] == [
        "fault_detected", "hold_started", "fault_identified", "decision", "replanned",
        "leg_done", "landed",
    ]  # fmt: skip
    assert "'rotor': 2" in out and out.rstrip().endswith("outcome: complete")


def test_replay_a_log_of_a_simulated_flight(tmp_path):
    out = run_example("replay_a_log.py", cwd=tmp_path)
    assert "'event': 'fault_detected', 'rotor': 3" in out
    assert "'event': 'fault_identified', 'rotor': 3" in out
