"""`@compiled` (qball_gcs.shared.compiled): a kernel's on-disk cache follows edits to the files it
calls. Shown on a small package in a temporary folder, flown in fresh processes as a user would
meet it: compile, edit a callee, run again. numba's own `njit(cache=True)` beside it keeps the
stale machine code (numba issue #1833), which is what the mechanism is for."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from conftest import ROOT

from qball_gcs.core import model, ukf
from qball_gcs.shared.compiled import reached_sources
from sitl.plant import lockstep

CALLEE = """
from qball_gcs.shared.compiled import compiled

GAIN = {gain}

@compiled
def scaled(x):
    return GAIN * x + {offset}
"""

CALLER = """
from numba import njit

from qball_gcs.shared.compiled import compiled
from kpkg import callee
from kpkg.callee import scaled


@compiled
def twice(x):  # calls the callee by name
    return 2.0 * scaled(x)


@compiled
def through_module(x):  # reads the callee's function and constant through its module
    return callee.scaled(x) + callee.GAIN


@njit(cache=True)
def plain(x):  # numba's own cache: keyed on this file alone
    return 2.0 * scaled(x)


@compiled
def alone(x):  # calls nothing elsewhere: its cache entry stays valid
    return x + 1.0
"""

RUN = """
import json
from kpkg import caller
out = {name: getattr(caller, name)(1.0) for name in ("twice", "through_module", "plain", "alone")}
hits = {name: sum(getattr(caller, name).stats.cache_hits.values())
        for name in ("twice", "through_module", "plain", "alone")}
print(json.dumps({"values": out, "hits": hits}))
"""


def _write(folder: Path, gain: float, offset: float) -> None:
    (folder / "callee.py").write_text(CALLEE.format(gain=gain, offset=offset))


def _run(tmp_path: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)]),
           "NUMBA_CACHE_DIR": str(tmp_path / "cache")}  # fmt: skip
    done = subprocess.run([sys.executable, "-c", RUN], env=env, cwd=tmp_path, check=True,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_an_edit_to_a_callee_recompiles_the_kernels_that_call_it(tmp_path):
    package = tmp_path / "kpkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "caller.py").write_text(textwrap.dedent(CALLER))
    _write(package, gain=3.0, offset=0.0)
    first = _run(tmp_path)
    assert first["values"] == {"twice": 6.0, "through_module": 6.0, "plain": 6.0, "alone": 2.0}

    _write(package, gain=5.0, offset=0.5)  # the callee's code and its constant change
    second = _run(tmp_path)
    assert second["values"]["twice"] == 11.0  # 2 (5 x + 0.5)
    assert second["values"]["through_module"] == 10.5  # (5 x + 0.5) + 5
    assert second["hits"]["twice"] == second["hits"]["through_module"] == 0  # compiled afresh
    assert second["values"]["plain"] == 6.0  # numba's own cache ran the old callee
    assert second["hits"]["alone"] == 1  # and what does not call it is still loaded from disk

    third = _run(tmp_path)
    assert third["values"] == second["values"]
    assert third["hits"]["twice"] == third["hits"]["through_module"] == 1  # the new entry serves


def test_the_filter_and_plant_kernels_are_keyed_on_every_file_they_run():
    def names(kernel):
        return {Path(path).relative_to(ROOT).as_posix() for path in reached_sources(kernel)[0]}

    assert names(ukf._cycle_kernel) >= {
        "qball_gcs/core/ukf.py", "qball_gcs/core/unscented.py", "qball_gcs/core/model.py",
        "qball_gcs/shared/rk4.py",
    }  # fmt: skip
    assert names(lockstep.run_steps) >= {
        "sitl/plant/lockstep.py", "sitl/plant/lockstep_aero.py", "sitl/plant/dynamics.py",
        "sitl/plant/control_law.py", "sitl/plant/generic_x.py", "sitl/plant/wind.py",
        "sitl/plant/vibration.py", "qball_gcs/core/model.py", "qball_gcs/shared/rk4.py",
    }  # fmt: skip
    constants = reached_sources(model.rk4_step)[1]
    assert "qball_gcs.core.model:C_MASS=0" in constants  # numba freezes globals: they count too


def test_every_kernel_goes_through_compiled():
    """numba is used in one place: a kernel decorated with numba.njit directly would be cached
    on its own file only."""
    direct = []
    for package in ("qball_gcs", "sitl"):
        for path in sorted((ROOT / package).rglob("*.py")):
            if path.parent.name == "shared" and path.parent.parent.name == "qball_gcs":
                continue
            text = path.read_text()
            if "from numba" in text or "import numba" in text:
                direct.append(path.relative_to(ROOT).as_posix())
    assert direct == []
