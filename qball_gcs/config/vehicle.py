"""Read and validate configuration files at the edge; the core receives validated values.

A config file is TOML with a `[vehicle]` table (see the bundled preset `qball_x4`, listed by
`qball-gcs presets`), an optional `[limits]` table and an optional `[fdd]` table (fault diagnosis:
motor order, frame, estimator and monitor tuning; see `qball_gcs/core/fdd/settings.py`). Errors name
the file and the field, in one line. An optional `[plant]` table (qball_gcs/config/plant.py) tells
qball-sitl which physics and wind to simulate.
"""

from __future__ import annotations

import difflib
import tomllib
import typing
from importlib.resources.abc import Traversable
from pathlib import Path

from pydantic import BaseModel, ConfigDict, ValidationError

from qball_gcs.config.bundled import find_preset, preset_names
from qball_gcs.config.plant import PlantSpec
from qball_gcs.core.fdd.settings import FddSettings
from qball_gcs.core.params import PlanningLimits, VehicleParams

DEFAULT_PRESET = "qball_x4"


class ConfigError(Exception):
    """A configuration file is missing, unreadable or invalid. The message is for the user."""


class VehicleConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    vehicle: VehicleParams
    limits: PlanningLimits = PlanningLimits()
    fdd: FddSettings = FddSettings()  # motor order, frame, estimator and monitor tuning
    plant: PlantSpec = PlantSpec()  # what qball-sitl simulates; the GCS ignores it


def resolve_config_path(name_or_path: str | Path) -> Path | Traversable:
    """A file path as given, else the bundled preset of that name."""
    given = Path(name_or_path)
    if given.is_file():
        return given
    if given.is_dir():
        raise ConfigError(f"{given}: is a directory, not a TOML config file")
    bundled = find_preset(given.name) if given.parent == Path(".") else None
    if bundled is not None:
        return bundled
    raise ConfigError(
        f"{given}: no such config file or preset (presets: {', '.join(preset_names())})"
    )


def read_toml(path: Path | Traversable) -> dict:
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def format_validation_error(
    path: Path | Traversable, exc: ValidationError, model: type[BaseModel] | None = None
) -> str:
    """One line naming every bad field, unknown keys first (a typo such as `norht_m` also makes
    `north_m` missing: the typo is the problem to name), e.g.
    `m.toml: legs.0.norht_m: unknown key (did you mean north_m?); legs.0.north_m: Field required`.
    `model`, when given, supplies the known keys a misspelt one is matched against."""
    errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")  # stable
    known = _field_names(model) if model is not None else set()
    problems = []
    for error in errors:
        field = ".".join(str(part) for part in error["loc"]) or "(top level)"
        if error["type"] == "extra_forbidden":
            key = str(error["loc"][-1]) if error["loc"] else ""
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]}?)" if close else ""
            problems.append(f"{field}: unknown key{hint}")
        else:
            problems.append(f"{field}: {error['msg']}")
    return f"{path}: {'; '.join(problems)}"


def _field_names(model: type[BaseModel]) -> set[str]:
    """Every key a model and the models inside it accept (for matching a misspelt key)."""
    names: set[str] = set()
    pending, seen = [model], set()
    while pending:
        current = pending.pop()
        if current in seen:
            continue
        seen.add(current)
        for name, field in current.model_fields.items():
            names.add(name)
            annotation = field.annotation
            for inner in (annotation, *typing.get_args(annotation)):
                for candidate in (inner, *typing.get_args(inner)):
                    if isinstance(candidate, type) and issubclass(candidate, BaseModel):
                        pending.append(candidate)
    return names


def validate_file(path: Path | Traversable, model: type[BaseModel]) -> BaseModel:
    data = read_toml(path)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(path, exc, model)) from None


def load_vehicle_config(name_or_path: str | Path = DEFAULT_PRESET) -> VehicleConfig:
    """Load a vehicle preset (name such as `qball_x4`) or a TOML file path."""
    path = resolve_config_path(name_or_path)
    return validate_file(path, VehicleConfig)  # type: ignore[return-value]
