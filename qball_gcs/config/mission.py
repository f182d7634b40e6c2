"""Missions: TOML files (bundled ones: `qball-gcs presets`), validated, errors naming the field.

A mission names a vehicle preset, a flight altitude, planning limits and legs whose targets are
relative to home (north_m, east_m from home; altitudes above home; the altitude is the mission's
unless a leg sets its own). Home is the vehicle's HOME_POSITION, or the take-off point of a
vehicle that sends none; the flight machine converts to the autopilot's local NED frame
(qball_gcs/flight/targets.py).

Instead of legs, a mission may name a QGroundControl plan (`plan = "square.plan"`, relative to the
mission file), or be one (`--mission FILE.plan`): its items are checked on load and become legs
once the vehicle's home is known (`resolve_plan`, config/qgc_plan.py).
"""

from __future__ import annotations

from enum import StrEnum
from importlib.resources.abc import Traversable
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, model_validator

from qball_gcs.config.bundled import find_mission, mission_names
from qball_gcs.config.qgc_plan import PlanError, QgcPlan, Route, read_plan, resolve_route
from qball_gcs.config.vehicle import (
    ConfigError,
    VehicleConfig,
    load_vehicle_config,
    validate_file,
)
from qball_gcs.core.geodesy import GeodeticPoint
from qball_gcs.core.params import PlanningLimits
from qball_gcs.core.settling import PlanMode


class SetpointKind(StrEnum):
    POSITION = "position"  # position + velocity + acceleration feed-forward
    ATTITUDE = "attitude"  # attitude + thrust


class OnLinkReturn(StrEnum):
    RESUME = "resume"  # re-plan from the current state (eq 8) and go on
    LAND = "land"


class OnFaultInfeasible(StrEnum):
    LAND = "land"
    RETURN = "return"  # home, when the damaged vehicle can still reach it


class FaultSettings(BaseModel):
    """What the service does about rotor faults (paper III.C-E): hold, identify, re-plan."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    enabled: bool = Field(True, description="run fault diagnosis and the re-planning policy")
    hold_settling_s: float = Field(900.0, gt=0.0, description="temporary trajectory's t_s [s]")
    min_hold_s: float = Field(0.0, ge=0.0, description="hold at least this long [s]")
    identify_timeout_s: float = Field(
        30.0, gt=0.0, description="land if the fault is not identified within this [s]"
    )
    on_infeasible: OnFaultInfeasible = OnFaultInfeasible.LAND
    max_settling_s: float | None = Field(
        None, gt=0.0, description="endurance: a slower re-planned leg counts as infeasible [s]"
    )
    max_speedup: float = Field(
        3.0, gt=0.0, description="diagnosis stands aside on a simulator sped up beyond this"
    )


class Leg(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    north_m: float
    east_m: float = 0.0
    altitude_m: float | None = Field(None, gt=0.0, le=100.0)
    yaw_deg: float = 0.0


class Mission(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    name: str = "mission"
    vehicle: str = "qball_x4"
    altitude_m: float = Field(0.3, gt=0.0, le=100.0, description="flight altitude above home [m]")
    plan_mode: PlanMode = PlanMode.EXACT
    setpoint: SetpointKind = SetpointKind.POSITION
    stream_rate_hz: float = Field(50.0, ge=1.0, le=200.0)
    settle_s: float = Field(3.0, ge=0.0, description="hover after each leg's settling time [s]")
    hold_tolerance_m: float = Field(
        0.05, gt=0.0, description="a leg starts once the vehicle is this close to its hold point"
    )
    hold_max_s: float = Field(
        10.0, ge=0.0, description="...or after hovering this long for it [s] (0: do not wait)"
    )
    trim_gain_per_s: float = Field(
        0.0, ge=0.0, le=5.0,
        description="integral action on position in hover [1/s] (0: off): removes the standing "
        "error an autopilot's proportional position loop leaves (PX4: velocity-estimate bias)",
    )  # fmt: skip
    first_leg_at_s: float = Field(
        0.0, ge=0.0, description="hover after take-off until this vehicle time [s since boot]"
    )
    on_link_return: OnLinkReturn = OnLinkReturn.RESUME
    link_wait_s: float = Field(30.0, gt=0.0, description="how long to wait for a lost link [s]")
    limits: PlanningLimits = PlanningLimits()
    faults: FaultSettings = FaultSettings()
    legs: list[Leg] = Field(default_factory=list)
    plan: str | None = Field(None, description="a QGroundControl .plan file instead of legs")
    _qgc: QgcPlan | None = PrivateAttr(None)  # the plan, read and checked on load

    @model_validator(mode="after")
    def _legs_or_plan(self) -> Mission:
        if self.plan is None and not self.legs:
            raise ValueError('a mission needs [[legs]] or a plan = "FILE.plan"')
        if self.plan is not None and self.legs:
            raise ValueError("give [[legs]] or a plan, not both")
        return self

    @property
    def qgc_plan(self) -> QgcPlan | None:
        """The QGroundControl plan this mission flies, still to be resolved against home."""
        return self._qgc

    def with_plan(self, plan: QgcPlan) -> Mission:
        copy = self.model_copy()
        copy._qgc = plan
        return copy


# A plan file alone carries no limits: it flies with these (the Qball-X4's Fig 1 pitch limit on
# both tilt axes; climbs are bounded by the motors' saturation, as for every mission).
PLAN_ONLY_LIMITS = PlanningLimits(theta_max_deg=10.0, phi_max_deg=10.0)


def resolve_plan(mission: Mission, home: GeodeticPoint) -> tuple[Mission, Route]:
    """A plan mission as legs relative to the vehicle's `home` (PlanError when it cannot be)."""
    if mission.qgc_plan is None:
        raise ValueError("resolve_plan: the mission flies no plan")
    route = resolve_route(mission.qgc_plan, home)
    legs = [
        {"north_m": leg.north_m, "east_m": leg.east_m, "altitude_m": leg.altitude_m,
         "yaw_deg": leg.yaw_deg}
        for leg in route.legs
    ]  # fmt: skip
    fields = {**mission.model_dump(), "altitude_m": route.takeoff_altitude_m, "plan": None}
    try:  # a plan that only takes off and lands still hovers its settle time over home
        resolved = Mission.model_validate({**fields, "legs": legs or [{"north_m": 0.0}]})
    except ValueError as exc:  # an altitude above a mission's 100 m
        raise PlanError(_first_error(exc)) from None
    return resolved.with_plan(mission.qgc_plan), route


def _first_error(exc: ValueError) -> str:
    errors = getattr(exc, "errors", None)
    if errors is None:
        return str(exc)
    first = errors()[0]
    where = ".".join(str(part) for part in first["loc"])
    return f"{where}: {first['msg']}"


def _read_plan(path: Path | Traversable) -> QgcPlan:
    try:
        return read_plan(path)
    except PlanError as exc:
        raise ConfigError(str(exc)) from None


def resolve_mission_path(name_or_path: str | Path) -> Path | Traversable:
    """A file path as given, else the bundled mission of that name."""
    given = Path(name_or_path)
    if given.is_file():
        return given
    bundled = find_mission(given.name) if given.parent == Path(".") else None
    if bundled is not None:
        return bundled
    raise ConfigError(
        f"{given}: no such mission file (bundled missions: {', '.join(mission_names())})"
    )


def load_mission(name_or_path: str | Path) -> tuple[Mission, VehicleConfig]:
    """The validated mission and the vehicle preset it names; a .plan file is a mission with
    the default settings and PLAN_ONLY_LIMITS."""
    path = resolve_mission_path(name_or_path)
    if path.name.endswith(".plan"):
        mission = Mission(name=Path(path.name).stem, plan=path.name, limits=PLAN_ONLY_LIMITS)
        return mission.with_plan(_read_plan(path)), load_vehicle_config(mission.vehicle)
    mission = validate_file(path, Mission)
    if mission.plan is not None:
        mission = mission.with_plan(_read_plan(path.parent / mission.plan))
    vehicle_ref = Path(mission.vehicle)
    # A vehicle file named relative to the mission file; bundled missions name bundled presets.
    relative = isinstance(path, Path) and not vehicle_ref.is_absolute()
    if relative and (path.parent / vehicle_ref).is_file():
        vehicle_ref = path.parent / vehicle_ref
    return mission, load_vehicle_config(vehicle_ref)  # type: ignore[return-value]
