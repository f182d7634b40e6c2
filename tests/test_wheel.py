"""The built wheel, installed into a fresh virtual environment and run from an empty folder: plan,
presets, demo and replay must work without the source tree (presets and missions are package
data). The fresh venv borrows only the third-party dependencies of this one (a .pth file), so
nothing of qball-gcs can come from the checkout."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from conftest import ROOT


def _run(args, *, cwd, timeout=600, env=None):
    result = subprocess.run(
        args, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env
    )
    assert result.returncode == 0, f"{args}: {result.stderr[-2000:]}"
    return result


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(bin folder of the fresh venv, an empty working folder, its environment)."""
    base = tmp_path_factory.mktemp("wheel")
    # Built from a copy of what the wheel is made of: an in-tree build/ folder could carry
    # modules deleted since into the wheel, and would litter the checkout.
    source = base / "source"
    for name in ("pyproject.toml", "README.md"):
        source.mkdir(exist_ok=True)
        shutil.copy2(ROOT / name, source / name)
    for package in ("qball_gcs", "sitl"):
        shutil.copytree(ROOT / package, source / package,
                        ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))  # fmt: skip
    dist = base / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(source)],
         cwd=base)  # fmt: skip
    wheels = list(dist.glob("qball_gcs-*.whl"))
    assert len(wheels) == 1
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=base)
    python = venv / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
          str(wheels[0])], cwd=base)  # fmt: skip
    site = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                     cwd=base).stdout.strip())  # fmt: skip
    (site / "borrowed_dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    empty = base / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return venv / "bin", empty, env


def test_the_package_comes_from_the_wheel(installed):
    bin_dir, empty, env = installed
    code = "import qball_gcs, sitl; print(qball_gcs.__file__); print(sitl.__file__)"
    where = _run([str(bin_dir / "python"), "-c", code], cwd=empty, env=env)
    for line in where.stdout.splitlines():
        assert str(ROOT) not in line and "site-packages" in line


def test_plan_and_presets_from_an_empty_folder(installed):
    bin_dir, empty, env = installed
    plan = _run([str(bin_dir / "qball-gcs"), "plan", "--x", "-1.5", "--theta-max-deg", "10",
                 "--json"], cwd=empty, env=env)  # fmt: skip
    assert json.loads(plan.stdout)["settling_time_s"] == pytest.approx(5.4605, abs=1e-4)
    listing = json.loads(_run([str(bin_dir / "qball-gcs"), "presets", "--json"], cwd=empty,
                              env=env).stdout)  # fmt: skip
    assert "qball_x4" in listing["presets"] and "fig1a" in listing["missions"]
    assert "square.plan" in listing["missions"]  # the QGC plan ships too
    version = _run([str(bin_dir / "qball-gcs"), "--version"], cwd=empty, env=env)
    assert version.stdout.strip() == "qball-gcs 0.1.0"


def test_demo_and_replay_from_an_empty_folder(installed):
    bin_dir, empty, env = installed
    demo = _run([str(bin_dir / "qball-gcs"), "demo", "--speedup", "6", "--plot", "fig1a.png",
                 "--log-dir", "logs", "--json-events"], cwd=empty, env=env)  # fmt: skip
    # JSON lines on stderr (stdout has the summary), after the progress line's escape codes
    lines = [line[line.index("{"):] for line in demo.stderr.splitlines() if "{" in line]
    events = [json.loads(line) for line in lines]
    assert events[-1]["event"] == "mission_complete"
    assert (empty / "fig1a.png").stat().st_size > 20_000
    tlogs = list((empty / "logs").glob("session-*.tlog"))
    assert len(tlogs) == 1
    replay = _run([str(bin_dir / "qball-gcs"), "replay", str(tlogs[0]), "--json", "--config",
                   "qball_x4"], cwd=empty, env=env)  # fmt: skip
    summary = json.loads(replay.stdout)
    assert summary["vehicle_type"] == "quadrotor" and summary["fdd"]["ran"]


def test_a_bundled_campaign_from_an_empty_folder(installed):
    bin_dir, empty, env = installed
    run = _run([str(bin_dir / "qball-gcs"), "campaign", "smoke", "--flights", "2", "--workers",
                "1", "--out", "smoke", "--json"], cwd=empty, env=env)  # fmt: skip
    summary = json.loads(run.stdout)
    assert summary["flights"] == 2 and summary["failed"] == 0
    assert (empty / "smoke" / "report.md").is_file()
