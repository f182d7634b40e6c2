"""The public Python API: the names docs/python-api.md promises, and its example, run as written."""

from __future__ import annotations

import re
import subprocess
import sys

from conftest import ROOT

import qball_gcs


def documented_example() -> str:
    text = (ROOT / "docs" / "python-api.md").read_text()
    return re.search(r"```python\n(.*?)```", text, re.S).group(1)


def test_every_exported_name_resolves():
    for name in qball_gcs.__all__:
        assert getattr(qball_gcs, name) is not None, name
    assert {"plan_leg", "Plan", "VehicleParams", "PlanningLimits", "Trajectory",
            "load_vehicle_config", "FaultPipeline", "open_log", "FaultDetected",
            "FaultIdentified"} <= set(qball_gcs.__all__)  # fmt: skip


def test_documented_example_runs_as_written(tmp_path, synthetic_flight):
    code = documented_example().replace('"flight.tlog"', repr(str(synthetic_flight.path)))
    script = tmp_path / "example.py"
    script.write_text(code)
    result = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path, timeout=300
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "settling time 5.4605 s, binding pitch"
    arrived = re.match(r"arrived within (\d+) mm, peak pitch ([\d.]+) deg", lines[1])
    assert arrived and int(arrived.group(1)) < 30  # the onboard controller tracks the plan
    assert 8.0 < float(arrived.group(2)) < 11.0  # the planned 10 deg peak, as flown


def test_simulate_follows_the_plan_and_a_fault_shows(qball):
    from sitl import ScheduledFault, simulate

    plan = qball_gcs.plan_leg(
        qball, qball_gcs.PlanningLimits(theta_max_deg=10.0), (0.0, 0.0, 0.3, 0.0),
        (-1.5, 0.0, 0.3, 0.0),
    )  # fmt: skip
    healthy = simulate(plan.trajectory, qball, seed=1)
    assert healthy.final_error_m() < 0.03
    assert abs(healthy.t_s[0] + 1.0) < 1e-9 and healthy.position_ned_m.shape[1] == 3
    tracking = abs(healthy.position_ned_m - healthy.desired_ned_m).max()
    assert tracking < 0.06  # along the whole leg, not only at the end
    faulty = simulate(plan.trajectory, qball, seed=1, faults=[ScheduledFault(2.0, 2, 0.3)])
    after = faulty.t_s > 2.0
    assert abs(faulty.motor_pwm[after, 1] - healthy.motor_pwm[after, 1]).max() > 1e-3
