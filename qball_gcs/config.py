"""Read and validate configuration files at the edge; the core receives validated values.

A config file is TOML with a `[vehicle]` table (see `configs/qball_x4.toml`), an optional
`[limits]` table and an optional `[fdd]` table (fault diagnosis: motor order, frame, estimator and
monitor tuning; see `qball_gcs/fdd_settings.py`). Errors name the file and the field, in one line.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pydantic import BaseModel, ConfigDict, ValidationError

from qball_gcs.core.params import PlanningLimits, VehicleParams
from qball_gcs.fdd_settings import FddSettings

DEFAULT_PRESET = "qball_x4"
_SOURCE_CONFIGS = Path(__file__).resolve().parent.parent / "configs"


class ConfigError(Exception):
    """A configuration file is missing, unreadable or invalid. The message is for the user."""


class VehicleConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    vehicle: VehicleParams
    limits: PlanningLimits = PlanningLimits()
    fdd: FddSettings = FddSettings()  # motor order, frame, estimator and monitor tuning


def resolve_config_path(name_or_path: str | Path) -> Path:
    """A path as given, else a preset name looked up in ./configs and the source tree's configs/."""
    given = Path(name_or_path)
    if given.is_file():
        return given
    stem = given.name if given.suffix == ".toml" else f"{given.name}.toml"
    for folder in (Path.cwd() / "configs", _SOURCE_CONFIGS):
        candidate = folder / stem
        if given.parent == Path(".") and candidate.is_file():
            return candidate
    if given.is_dir():
        raise ConfigError(f"{given}: is a directory, not a TOML config file")
    raise ConfigError(f"{given}: no such config file or preset")


def read_toml(path: Path) -> dict:
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def format_validation_error(path: Path, exc: ValidationError) -> str:
    """One line naming the first bad field, e.g. `file.toml: vehicle.mass_kg: must be > 0`."""
    first = exc.errors()[0]
    field = ".".join(str(part) for part in first["loc"]) or "(top level)"
    more = len(exc.errors()) - 1
    suffix = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
    return f"{path}: {field}: {first['msg']}{suffix}"


def validate_file(path: Path, model: type[BaseModel]) -> BaseModel:
    data = read_toml(path)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(path, exc)) from None


def load_vehicle_config(name_or_path: str | Path = DEFAULT_PRESET) -> VehicleConfig:
    """Load a vehicle preset (name such as `qball_x4`) or a TOML file path."""
    path = resolve_config_path(name_or_path)
    return validate_file(path, VehicleConfig)  # type: ignore[return-value]
