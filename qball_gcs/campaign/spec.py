"""A campaign spec: the TOML a user writes to say which flights to draw and how many.

    name = "smoke"
    flights = 12                 # flight k flies with seed + k (k = 0 .. flights - 1)
    seed = 1
    [vehicle]   estimator = "paper_fig1"   plant = "paper_fig1"    (presets or paths)
    [mission]   files = ["fig2"]  or  Mission fields (altitude_m, limits, faults, ...) and
    [mission.random]   legs = [1, 3]   distance_m = [0.5, 2.0]   heading_deg = [0, 360]
    [faults]    probability = 0.8   rotors = [1, 2, 3, 4]   w = [0.2, 0.5]   onset_s = [8, 12]
    [disturbances]   sensor_noise_scale = [1, 2]   parameter_mismatch_pct = 5
                     turbulence = "light"   wind_m_s = [0, 3]   wind_from_deg = [0, 360]
                     (qball-sitl's wind model: the plant config's [plant] table, its gusts kept)
    [roc]       thresholds_s = [1e-4, 1.0]   points = 40

A range is a number or [low, high], drawn uniformly. Paths in the spec are relative to its file.
Errors name the file and the field, in one line (ConfigError).
"""

from __future__ import annotations

import hashlib
import json
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from qball_gcs.config.bundled import campaign_names, find_campaign
from qball_gcs.config.mission import Leg, Mission
from qball_gcs.config.plant import TURBULENCE_W20_M_S as TURBULENCE_LEVELS
from qball_gcs.config.vehicle import ConfigError, validate_file

# "light / moderate / severe": the wind at 20 ft that sets the Dryden intensity, as qball-sitl's
# --turbulence takes it (MIL-F-8785C low altitude)
TURBULENCE_W20_M_S = {"none": 0.0, **TURBULENCE_LEVELS}


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


Range = float | Annotated[list[float], Field(min_length=2, max_length=2)]


def bounds(value: Range) -> tuple[float, float]:
    """(low, high) of a range given as a number or [low, high]."""
    return (float(value), float(value)) if isinstance(value, int | float) else tuple(value)


def _ordered(value: Range) -> Range:
    low, high = bounds(value)
    if high < low:
        raise ValueError(f"range [{low}, {high}] has its high end below its low end")
    return value


class VehicleChoice(_Frozen):
    estimator: str | None = Field(None, description="what qball-gcs plans and diagnoses with")
    plant: str | None = Field(None, description="what is simulated; default: the estimator")


class RandomLegs(_Frozen):
    """Legs drawn per flight, each from the previous waypoint: a distance and a heading."""

    legs: Annotated[list[int], Field(min_length=2, max_length=2)] | int = 1
    distance_m: Range = Field([0.5, 2.0])
    heading_deg: Range = Field([0.0, 360.0])

    _check = field_validator("distance_m", "heading_deg")(_ordered)

    @field_validator("legs")
    @classmethod
    def _legs(cls, value):
        low, high = bounds(value)
        if not 1 <= low <= high <= 20:
            raise ValueError("needs 1 <= low <= high <= 20 legs")
        return value

    @field_validator("distance_m")
    @classmethod
    def _distance(cls, value):
        if bounds(value)[0] <= 0:
            raise ValueError("distances must be > 0")
        return value


class MissionChoice(_Frozen):
    """Either mission files (drawn uniformly per flight) or random legs on a mission template."""

    model_config = ConfigDict(frozen=True, extra="allow", allow_inf_nan=False)

    files: list[str] = Field(default_factory=list)
    random: RandomLegs | None = None

    @model_validator(mode="after")
    def _one_source(self) -> MissionChoice:
        if bool(self.files) == (self.random is not None):
            raise ValueError("give either files = [...] or a [mission.random] table")
        if self.files and self.template_fields:
            raise ValueError(f"{sorted(self.template_fields)[0]}: mission files bring their own")
        if self.random is not None:
            self.template()  # the Mission fields must validate as a mission
        return self

    @property
    def template_fields(self) -> dict:
        return dict(self.model_extra or {})

    def template(self, legs: list[Leg] | None = None) -> Mission:
        fields = {"name": "random", **self.template_fields}
        return Mission.model_validate({**fields, "legs": legs or [Leg(north_m=1.0)]})


class FaultDraw(_Frozen):
    probability: float = Field(1.0, ge=0, le=1, description="share of flights with a fault")
    rotors: list[int] = Field([1, 2, 3, 4], min_length=1)
    w: Range = [0.2, 0.5]
    onset_s: Range = Field(description="vehicle time the rotor loses w [s since boot]")

    _check = field_validator("w", "onset_s")(_ordered)

    @field_validator("rotors")
    @classmethod
    def _rotors(cls, value):
        if any(not 1 <= r <= 4 for r in value):
            raise ValueError("rotors are 1..4")
        return value

    @field_validator("w")
    @classmethod
    def _w(cls, value):
        low, high = bounds(value)
        if low < 0 or high > 1:
            raise ValueError("w is a loss of effectiveness within [0, 1]")
        return value

    @field_validator("onset_s")
    @classmethod
    def _onset(cls, value):
        if bounds(value)[0] < 0:
            raise ValueError("onset must be >= 0 s")
        return value


class Disturbances(_Frozen):
    sensor_noise_scale: Range = Field(1.0, description="times qball-sitl's sensor noise")
    parameter_mismatch_pct: float = Field(
        0.0, ge=0, le=50, description="each plant parameter off the estimator's by up to this"
    )
    turbulence: str | float = Field("none", description="none, light, moderate, severe or W20")
    wind_m_s: Range = Field(0.0, description="mean horizontal wind [m/s]")
    wind_from_deg: Range = [0.0, 360.0]

    _check = field_validator("sensor_noise_scale", "wind_m_s", "wind_from_deg")(_ordered)

    @field_validator("sensor_noise_scale", "wind_m_s")
    @classmethod
    def _non_negative(cls, value):
        if bounds(value)[0] < 0:
            raise ValueError("must be >= 0")
        return value

    @field_validator("wind_m_s")
    @classmethod
    def _wind(cls, value):
        if bounds(value)[1] > 30:
            raise ValueError("qball-sitl's wind goes up to 30 m/s")
        return value

    @field_validator("turbulence")
    @classmethod
    def _turbulence(cls, value):
        if isinstance(value, str) and value.lower() not in TURBULENCE_W20_M_S:
            raise ValueError(f"one of {', '.join(TURBULENCE_W20_M_S)}, or W20 in m/s")
        if not isinstance(value, str) and not 0 <= value <= 40:
            raise ValueError("W20 must be within [0, 40] m/s")
        return value

    @property
    def turbulence_w20_m_s(self) -> float:
        value = self.turbulence
        return TURBULENCE_W20_M_S[value.lower()] if isinstance(value, str) else float(value)

    @property
    def windy(self) -> bool:
        return self.turbulence_w20_m_s > 0 or bounds(self.wind_m_s)[1] > 0


class RocGrid(_Frozen):
    """Thresholds of the monitor's CUSUM the ROC is re-scored at, log spaced [w * s]."""

    thresholds_s: Annotated[list[float], Field(min_length=2, max_length=2)] = [1e-4, 1.0]
    points: int = Field(40, ge=2, le=1000)

    @field_validator("thresholds_s")
    @classmethod
    def _positive(cls, value):
        if not 0 < value[0] < value[1]:
            raise ValueError("needs 0 < low < high")
        return value


class CampaignSpec(_Frozen):
    name: str = "campaign"
    flights: int = Field(ge=1, le=1_000_000)
    seed: int = Field(0, ge=0)
    vehicle: VehicleChoice = VehicleChoice()
    mission: MissionChoice
    faults: FaultDraw | None = None
    disturbances: Disturbances = Disturbances()
    roc: RocGrid = RocGrid()

    def seeds(self, flights: int | None = None) -> list[int]:
        return [self.seed + k for k in range(self.flights if flights is None else flights)]

    def digest(self) -> str:
        """What identifies the flights' draws: the same digest, the same flight for a seed."""
        text = json.dumps(self.model_dump(mode="json", exclude={"flights"}), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


class LoadedSpec(BaseModel):
    """A validated spec and the folder its relative paths are relative to."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    spec: CampaignSpec
    base: Path | None  # None: a bundled spec, whose names are bundled presets and missions
    source: str


def resolve_campaign_path(name_or_path: str | Path) -> Path | Traversable:
    given = Path(name_or_path)
    if given.is_file():
        return given
    if given.is_dir():
        raise ConfigError(f"{given}: is a directory, not a campaign spec")
    bundled = find_campaign(given.name) if given.parent == Path(".") else None
    if bundled is not None:
        return bundled
    raise ConfigError(
        f"{given}: no such campaign spec (bundled: {', '.join(campaign_names())})"
    )


def load_spec(name_or_path: str | Path) -> LoadedSpec:
    path = resolve_campaign_path(name_or_path)
    spec = validate_file(path, CampaignSpec)
    base = path.parent if isinstance(path, Path) else None
    return LoadedSpec(spec=spec, base=base, source=str(path))
