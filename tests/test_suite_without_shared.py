"""The suite itself: a clone with no ../shared beside it (what anyone who clones the project has)
passes, the tests that need the reference logs and SITL builds skipped with their reason.

Two checks. Statically, every test that names ../shared (directly, through a module-level name
or a fixture built on it) is marked `shared`. Then the marked tests are run from a copy of the
tree in a folder with no ../shared: every one must skip, with a reason that says so, and none
may fail or error.
"""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from conftest import ROOT

TESTS = ROOT / "tests"
# Names through which a test reaches ../shared (conftest's and the SITL runners').
SHARED_ROOTS = {
    "SHARED", "SHARED_LOGS", "shared_file", "shared_log", "require_px4", "running_px4",
    "PX4_SITL", "RUN_SH", "require_ardupilot", "running_ardupilot", "ARDUPILOT_SITL",
}  # fmt: skip


def _names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} | {
        n.attr for n in ast.walk(node) if isinstance(n, ast.Attribute)
    }


def _marks_shared(node: ast.AST) -> bool:
    """A decorator list or pytestmark value that carries pytest.mark.shared."""
    return any(
        isinstance(n, ast.Attribute) and n.attr == "shared"
        and isinstance(n.value, ast.Attribute) and n.value.attr == "mark"
        for n in ast.walk(node)
    )  # fmt: skip


def _decorated_shared(func: ast.FunctionDef) -> bool:
    return _marks_shared(ast.Module(func.decorator_list, []))


def _is_fixture(func: ast.FunctionDef) -> bool:
    return any("fixture" in _names(d) for d in func.decorator_list)


def unmarked_shared_tests(path: Path) -> list[str]:
    """The tests of one module that reach ../shared without the `shared` mark."""
    tree = ast.parse(path.read_text())
    shared = set(SHARED_ROOTS)
    module_marked = False
    assignments = [n for n in tree.body if isinstance(n, ast.Assign | ast.AnnAssign)]
    for node in assignments:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        if any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in targets):
            module_marked = _marks_shared(node.value)
    functions = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
    helpers = [f for f in functions if not f.name.startswith("test_") and not _is_fixture(f)]
    changed = True
    while changed:  # module-level names and helpers built on shared ones, to a fixed point
        changed = False
        for node in assignments:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            new = {t.id for t in targets if isinstance(t, ast.Name)} - shared
            if new and node.value is not None and _names(node.value) & shared:
                shared |= new
                changed = True
        for helper in helpers:
            if helper.name not in shared and _names(helper) & shared:
                shared.add(helper.name)
                changed = True
    shared_fixtures = {
        f.name for f in functions
        if _is_fixture(f) and _names(f) & shared and not _decorated_shared(f)
    }  # fmt: skip
    unmarked = []
    for func in functions:
        if not func.name.startswith("test_") or module_marked:
            continue
        reaches = _names(func) & shared or {a.arg for a in func.args.args} & shared_fixtures
        if reaches and not _decorated_shared(func):
            unmarked.append(f"{path.relative_to(ROOT)}::{func.name}")
    return unmarked


def test_every_test_that_reads_shared_is_marked():
    unmarked = [name for path in sorted(TESTS.rglob("test_*.py"))
                for name in unmarked_shared_tests(path)]  # fmt: skip
    assert unmarked == []


def _copy_tree(to: Path) -> Path:
    checkout = to / "checkout"  # its parent has no shared/ folder
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", ".pytest_cache")
    for name in ("qball_gcs", "sitl", "tests", "examples"):
        shutil.copytree(ROOT / name, checkout / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, checkout / name)
    return checkout


def test_tests_that_need_shared_skip_with_their_reason_in_a_clone_without_it(tmp_path):
    checkout = _copy_tree(tmp_path)
    assert not (checkout.parent / "shared").exists()
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-m", "shared", "-q", "-rs", "-p", "no:cacheprovider",
         "-p", "no:xdist", "-o", "addopts="],
        cwd=checkout, capture_output=True, text=True, timeout=600,
        env={**os.environ, "PYTHONPATH": str(checkout), "PYTHONWARNINGS": "ignore"},
    )  # fmt: skip
    out = done.stdout
    assert done.returncode == 0, out[-3000:] + done.stderr[-2000:]
    summary = out.strip().splitlines()[-1]
    assert "skipped" in summary and not re.search(r"\d+ (failed|error|passed)", summary), summary
    reasons = [line for line in out.splitlines() if line.startswith("SKIPPED")]
    assert reasons and all("shared" in line for line in reasons), reasons
