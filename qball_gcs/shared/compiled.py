"""`@compiled`: numba's `njit(cache=True)`, with the on-disk cache keyed on every source it runs.

numba keys a cached function on its own file only: a kernel that calls a function in another
module keeps that function's machine code as it was compiled, so after an edit to the callee
the kernel runs the old code until its cache is cleared (numba issue #1833). A `@compiled`
kernel's cache key also holds a fingerprint of what numba compiles into it: the source of every
jitted function it reaches by name (through module attributes and closures too, transitively)
and the value of every global constant those functions read (numba freezes them into the
machine code). An edit to any of them gives a new key: the kernel is compiled afresh.

The fingerprint is taken when the kernel is first compiled or loaded in a process, not at
import; the files are read then, as numba reads the kernel's own file.
"""

from __future__ import annotations

import hashlib
import inspect
import types
from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit
from numba.core.caching import FunctionCache
from numba.extending import is_jitted

__all__ = ["compiled", "reached_sources", "source_fingerprint"]

_CONSTANT_TYPES = (bool, int, float, complex, str, bytes, np.number, np.bool_)


def compiled(function=None, **options):
    """`numba.njit(cache=True, **options)` whose cache is also keyed on its callees' sources
    (module doc). Use as `@compiled` or `@compiled(fastmath=False, ...)`."""

    def wrap(py_func):
        dispatcher = njit(**options)(py_func)
        dispatcher._cache = _FingerprintedCache(dispatcher.py_func)  # what enable_caching() sets
        return dispatcher

    return wrap if function is None else wrap(function)


class _FingerprintedCache(FunctionCache):
    """numba's own cache of compiled functions, with the sources fingerprint in every key."""

    def __init__(self, py_func):
        super().__init__(py_func)
        self._fingerprint: str | None = None

    def _index_key(self, sig, codegen):
        if self._fingerprint is None:
            self._fingerprint = source_fingerprint(self._py_func)
        return (*super()._index_key(sig, codegen), self._fingerprint)


def source_fingerprint(function) -> str:
    """sha256 over the source files and global constants that `function` (a Python function or
    a numba dispatcher) compiles in: see `reached_sources`."""
    files, constants = reached_sources(function)
    digest = hashlib.sha256()
    for path in sorted(files):
        digest.update(_file_digest(path, *_stamp(path)))
    for constant in sorted(constants):
        digest.update(constant.encode())
    return digest.hexdigest()


def reached_sources(function) -> tuple[set[str], set[str]]:
    """(source files, constants as text) of the jitted functions `function` calls, directly or
    not, and of itself. Followed: the global names and closure cells its code reads, and the
    attributes of modules it reads them from; a jitted function found is walked in turn."""
    start = function.py_func if is_jitted(function) else function
    files: set[str] = set()
    constants: set[str] = set()
    stack, seen = [start], set()
    while stack:
        func = stack.pop()
        if func in seen:
            continue
        seen.add(func)
        files.add(inspect.getfile(func))
        names = _names(func.__code__)
        found = [(name, func.__globals__[name]) for name in names if name in func.__globals__]
        cells = zip(func.__code__.co_freevars, func.__closure__ or (), strict=True)
        found += [(name, cell.cell_contents) for name, cell in cells if _filled(cell)]
        modules = [value for _, value in found if isinstance(value, types.ModuleType)]
        found += [(f"{module.__name__}.{name}", getattr(module, name))
                  for module in modules for name in names if hasattr(module, name)]  # fmt: skip
        for name, value in found:
            if is_jitted(value):
                stack.append(value.py_func)
            elif (text := _constant_text(value)) is not None:
                constants.add(f"{func.__module__}:{name}={text}")
    return files, constants


def _names(code: types.CodeType) -> set[str]:
    """Every global and attribute name the code (and the code nested in it) reads."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def _filled(cell) -> bool:
    try:
        cell.cell_contents  # noqa: B018 - an empty cell raises
    except ValueError:
        return False
    return True


def _constant_text(value) -> str | None:
    """A global value numba freezes into machine code, as text (None for anything else)."""
    if isinstance(value, _CONSTANT_TYPES):
        return repr(value)
    if isinstance(value, np.ndarray):
        return f"{value.dtype}{value.shape}{hashlib.sha256(value.tobytes()).hexdigest()}"
    if isinstance(value, tuple) and all(_constant_text(v) is not None for v in value):
        return repr(value)
    return None


def _stamp(path: str) -> tuple[int, int]:
    stat = Path(path).stat()
    return stat.st_mtime_ns, stat.st_size


@lru_cache(maxsize=256)
def _file_digest(path: str, mtime_ns: int, size: int) -> bytes:
    """sha256 of a file's bytes (memoised per modification time and size, as numba does)."""
    return hashlib.sha256(Path(path).read_bytes()).digest()
