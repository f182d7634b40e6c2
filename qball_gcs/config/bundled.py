"""The presets, missions and campaign specs shipped in the package, read with importlib.resources.

Looked up by name (`qball_x4`, `fig1a`), so they work from any directory once installed.
"""

from __future__ import annotations

import re
from importlib.resources import files
from importlib.resources.abc import Traversable

_PRESETS = "presets"
_MISSIONS = "missions"
_CAMPAIGNS = "campaigns"


def _folder(kind: str) -> Traversable:
    return files("qball_gcs.config") / kind


def _names(kind: str) -> list[str]:
    toml = [p.name for p in _folder(kind).iterdir() if p.name.endswith(".toml")]
    return sorted(name[: -len(".toml")] for name in toml)


def preset_names() -> list[str]:
    """Names of the bundled vehicle presets, sorted."""
    return _names(_PRESETS)


def mission_names() -> list[str]:
    """Names of the bundled missions, sorted: TOML missions by name, QGC plans as FILE.plan."""
    plans = [p.name for p in _folder(_MISSIONS).iterdir() if p.name.endswith(".plan")]
    return sorted(_names(_MISSIONS) + plans)


def campaign_names() -> list[str]:
    """Names of the bundled campaign specs (`qball-gcs campaign NAME`), sorted."""
    return _names(_CAMPAIGNS)


def _find(kind: str, name: str) -> Traversable | None:
    stem = name[: -len(".toml")] if name.endswith(".toml") else name
    candidate = _folder(kind) / f"{stem}.toml"
    return candidate if candidate.is_file() else None


def find_preset(name: str) -> Traversable | None:
    """The bundled preset called `name` (with or without `.toml`), or None."""
    return _find(_PRESETS, name)


def find_mission(name: str) -> Traversable | None:
    """The bundled mission called `name` (with or without `.toml`; a plan as `NAME.plan`)."""
    if name.endswith(".plan"):
        candidate = _folder(_MISSIONS) / name
        return candidate if candidate.is_file() else None
    return _find(_MISSIONS, name)


def find_campaign(name: str) -> Traversable | None:
    """The bundled campaign spec called `name` (with or without `.toml`), or None."""
    return _find(_CAMPAIGNS, name)


def summary(resource: Traversable) -> str:
    """The first sentence of a bundled file's leading comment: what it is, in one line."""
    if resource.name.endswith(".plan"):
        return "A QGroundControl plan, flown relative to the vehicle's home."
    lines = []
    for line in resource.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("# ").strip())
    text = " ".join(lines)
    end = re.search(r"\.\s+(?=[A-Z])", text)  # a sentence ends before a capital, not at "i.e."
    return text if end is None else text[: end.start() + 1]
