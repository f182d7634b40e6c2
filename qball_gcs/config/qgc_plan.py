"""QGroundControl plan files (.plan, JSON): read, checked item by item, then resolved to legs.

A plan says where to fly in latitude / longitude; a mission's legs are metres from home. So a
plan is read and checked when the mission is loaded (an item qball-gcs cannot fly is refused
then, naming it, before anything connects), and resolved against the vehicle's own home at
flight time (`resolve_route`), when HOME_POSITION has given home's latitude, longitude and AMSL
altitude. The plan's plannedHomePosition is only a consistency check: a plan drawn for another
field is refused.

Flown: NAV_TAKEOFF (22, climbs in place, as ArduCopter), NAV_WAYPOINT (16), NAV_LAND (21, at its
position or, without one, where the vehicle is), NAV_RETURN_TO_LAUNCH (20: home at the current
altitude, then land), in frames GLOBAL (0, AMSL) and GLOBAL_RELATIVE_ALT (3, above home) and
their _INT twins (5, 6). Payload and speed items that change nothing about where the vehicle
goes are skipped with a warning; anything else (loiters, jumps, delays, ROI, terrain frames,
survey and other ComplexItems) is refused.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib.resources.abc import Traversable
from pathlib import Path

from qball_gcs.core.geodesy import GeodeticPoint, horizontal_distance_m, ned_from_geodetic_m

NAV_WAYPOINT, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF = 16, 20, 21, 22
_AMSL_FRAMES = frozenset({0, 5})  # MAV_FRAME_GLOBAL, _INT: altitude above mean sea level
_RELATIVE_FRAMES = frozenset({3, 6})  # MAV_FRAME_GLOBAL_RELATIVE_ALT, _INT: above home
_NAV = frozenset({NAV_WAYPOINT, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF})
PLAN_HOME_MAX_M = 100.0  # a plan whose home is farther from the vehicle's is for another field
SAME_POINT_M = 0.001  # a waypoint this close to the last one is no leg

# Items that change nothing about where the vehicle goes (speeds are the planner's: settling
# times come from the limits; cameras and gimbals are payload): skipped with a warning.
SKIPPED = {
    178: "DO_CHANGE_SPEED", 200: "DO_CONTROL_VIDEO", 202: "DO_DIGICAM_CONFIGURE",
    203: "DO_DIGICAM_CONTROL", 205: "DO_MOUNT_CONTROL", 206: "DO_SET_CAM_TRIGG_DIST",
    214: "DO_SET_CAM_TRIGG_INTERVAL", 530: "SET_CAMERA_MODE", 531: "SET_CAMERA_ZOOM",
    532: "SET_CAMERA_FOCUS", 1000: "DO_GIMBAL_MANAGER_PITCHYAW", 2000: "IMAGE_START_CAPTURE",
    2001: "IMAGE_STOP_CAPTURE", 2500: "VIDEO_START_CAPTURE", 2501: "VIDEO_STOP_CAPTURE",
}  # fmt: skip
COMMAND_NAMES = {
    NAV_WAYPOINT: "NAV_WAYPOINT", 17: "NAV_LOITER_UNLIM", 18: "NAV_LOITER_TURNS",
    19: "NAV_LOITER_TIME", NAV_RETURN_TO_LAUNCH: "NAV_RETURN_TO_LAUNCH", NAV_LAND: "NAV_LAND",
    NAV_TAKEOFF: "NAV_TAKEOFF", 31: "NAV_LOITER_TO_ALT", 82: "NAV_SPLINE_WAYPOINT",
    84: "NAV_VTOL_TAKEOFF", 85: "NAV_VTOL_LAND", 93: "NAV_DELAY", 112: "CONDITION_DELAY",
    113: "CONDITION_CHANGE_ALT", 114: "CONDITION_DISTANCE", 115: "CONDITION_YAW",
    176: "DO_SET_MODE", 177: "DO_JUMP", 179: "DO_SET_HOME", 181: "DO_SET_RELAY",
    182: "DO_REPEAT_RELAY", 183: "DO_SET_SERVO", 184: "DO_REPEAT_SERVO", 189: "DO_LAND_START",
    195: "DO_SET_ROI_LOCATION", 201: "DO_SET_ROI", 211: "DO_GRIPPER", 3000: "DO_VTOL_TRANSITION",
    **SKIPPED,
}  # fmt: skip
FRAME_NAMES = {
    0: "GLOBAL", 1: "LOCAL_NED", 2: "MISSION", 3: "GLOBAL_RELATIVE_ALT", 4: "LOCAL_ENU",
    5: "GLOBAL_INT", 6: "GLOBAL_RELATIVE_ALT_INT", 7: "LOCAL_OFFSET_NED", 10: "GLOBAL_TERRAIN_ALT",
    11: "GLOBAL_TERRAIN_ALT_INT",
}  # fmt: skip


class PlanError(ValueError):
    """A plan file qball-gcs cannot fly; the message names the file and the item."""


def command_name(command: int) -> str:
    return COMMAND_NAMES.get(command, f"MAV_CMD {command}")


@dataclass(frozen=True)
class PlanItem:
    """One SimpleItem: its place in the plan (1-based, as QGC numbers them; home is 0)."""

    number: int
    command: int
    frame: int
    params: tuple[float, ...]  # param1..param7; null (QGC's NaN) is NaN

    @property
    def label(self) -> str:
        return f"item {self.number} ({command_name(self.command)})"

    @property
    def position(self) -> tuple[float, float] | None:
        """(lat_deg, lon_deg), or None when the item gives none (NaN, or 0, 0)."""
        lat, lon = self.params[4], self.params[5]
        if not (math.isfinite(lat) and math.isfinite(lon)) or (lat == 0.0 and lon == 0.0):
            return None
        return lat, lon

    @property
    def altitude_m(self) -> float:
        return self.params[6]


@dataclass(frozen=True)
class QgcPlan:
    """A checked plan: the items to fly, in order, and the warnings for those skipped."""

    source: str
    items: tuple[PlanItem, ...]
    planned_home: GeodeticPoint | None
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class RouteLeg:
    """A leg's target relative to home: metres north and east, metres above home."""

    north_m: float
    east_m: float
    altitude_m: float
    yaw_deg: float  # QGC's empty yaw keeps the heading flown before
    label: str


@dataclass(frozen=True)
class Route:
    """A plan resolved against the vehicle's home: take-off altitude and legs, then land."""

    takeoff_altitude_m: float
    legs: tuple[RouteLeg, ...]
    plan_home_offset_m: float | None  # plannedHomePosition to the vehicle's home


# --- reading --------------------------------------------------------------------------------


def read_plan(path: Path | Traversable) -> QgcPlan:
    """Read and check a .plan file; PlanError names the file and the first item it cannot fly."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise PlanError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlanError(f"{path}: not a QGroundControl plan (invalid JSON: {exc})") from None
    try:
        return parse_plan(data, str(path))
    except PlanError as exc:
        raise PlanError(f"{path}: {exc}") from None


def parse_plan(data, source: str = "plan") -> QgcPlan:
    """The plan in a decoded .plan JSON document (see read_plan)."""
    if not isinstance(data, dict) or data.get("fileType") != "Plan":
        raise PlanError('not a QGroundControl plan (no "fileType": "Plan")')
    mission = data.get("mission")
    if not isinstance(mission, dict) or not isinstance(mission.get("items"), list):
        raise PlanError('no "mission" with "items"')
    items, warnings = [], []
    for number, raw in enumerate(mission["items"], start=1):
        item = _simple_item(number, raw)
        if item.command in SKIPPED:
            warnings.append(f"{item.label} skipped: it does not change where the vehicle flies")
            continue
        _check_flyable(item)
        items.append(item)
    _check_order(items)
    return QgcPlan(source, tuple(items), _planned_home(mission), tuple(warnings))


def _simple_item(number: int, raw) -> PlanItem:
    if not isinstance(raw, dict):
        raise PlanError(f"item {number}: not a JSON object")
    kind = raw.get("type")
    if kind == "ComplexItem":
        what = raw.get("complexItemType", "complex item")
        raise PlanError(
            f"item {number} (ComplexItem {what}): cannot be flown; only simple items are "
            "(takeoff, waypoints, land, return): in QGC, replace it by its waypoints"
        )
    if kind != "SimpleItem":
        raise PlanError(f"item {number}: unknown item type {kind!r}")
    command, frame, params = raw.get("command"), raw.get("frame"), raw.get("params")
    if not isinstance(command, int) or not isinstance(frame, int):
        raise PlanError(f"item {number}: command and frame must be integers")
    if not isinstance(params, list) or len(params) != 7:
        raise PlanError(f"item {number} ({command_name(command)}): params must be 7 values")
    values = []
    for value in params:
        if value is None:
            values.append(math.nan)
        elif isinstance(value, int | float) and not isinstance(value, bool):
            values.append(float(value))
        else:
            what = command_name(command)
            raise PlanError(f"item {number} ({what}): param {value!r} is not a number")
    return PlanItem(number, command, frame, tuple(values))


def _check_flyable(item: PlanItem) -> None:
    if item.command not in _NAV:
        raise PlanError(
            f"{item.label}: qball-gcs cannot fly it (it flies NAV_TAKEOFF, NAV_WAYPOINT, "
            "NAV_LAND and NAV_RETURN_TO_LAUNCH; camera and speed items are skipped)"
        )
    if item.command == NAV_RETURN_TO_LAUNCH:
        return  # RTL has no position or altitude
    if item.frame not in _AMSL_FRAMES | _RELATIVE_FRAMES:
        frame = FRAME_NAMES.get(item.frame, str(item.frame))
        raise PlanError(
            f"{item.label}: frame {frame} is not flown (GLOBAL / GLOBAL_RELATIVE_ALT and their "
            "_INT forms are; terrain-following needs terrain data qball-gcs does not have)"
        )
    if item.position is not None:
        lat, lon = item.position
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise PlanError(f"{item.label}: latitude {lat}, longitude {lon} are not degrees")
    needs_altitude = item.command != NAV_LAND
    if needs_altitude and not math.isfinite(item.altitude_m):
        raise PlanError(f"{item.label}: no altitude (param7)")


def _check_order(items: list[PlanItem]) -> None:
    if not any(item.command in (NAV_WAYPOINT, NAV_TAKEOFF) for item in items):
        raise PlanError("no takeoff or waypoint to fly")
    for index, item in enumerate(items):
        if item.command == NAV_TAKEOFF and index != 0:
            raise PlanError(f"{item.label}: a takeoff must be the first item flown")
        if item.command in (NAV_LAND, NAV_RETURN_TO_LAUNCH) and index != len(items) - 1:
            after = items[index + 1]
            raise PlanError(f"{after.label}: nothing can follow {item.label}")


def _planned_home(mission: dict) -> GeodeticPoint | None:
    home = mission.get("plannedHomePosition")
    if not isinstance(home, list) or len(home) != 3:
        return None
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in home):
        return None
    lat, lon, alt = (float(v) for v in home)
    return None if (lat == 0.0 and lon == 0.0) else GeodeticPoint(lat, lon, alt)


# --- resolving against the vehicle's home ----------------------------------------------------


def resolve_route(plan: QgcPlan, home: GeodeticPoint) -> Route:
    """The plan's legs relative to `home` (the vehicle's HOME_POSITION); PlanError when the plan
    was drawn for another field or an altitude is not above home."""
    offset = None
    if plan.planned_home is not None:
        offset = horizontal_distance_m(plan.planned_home, home)
        if offset > PLAN_HOME_MAX_M:
            raise PlanError(
                f"the plan's home is {offset:.0f} m from the vehicle's home (more than "
                f"{PLAN_HOME_MAX_M:g} m): a plan for another field"
            )
    legs: list[RouteLeg] = []
    takeoff_m = None
    north, east, altitude, yaw = 0.0, 0.0, None, 0.0
    for item in plan.items:
        if item.command == NAV_RETURN_TO_LAUNCH:
            legs.append(RouteLeg(0.0, 0.0, _current(altitude, item), yaw, item.label))
            continue
        if item.command != NAV_LAND:
            altitude = _height_above_home_m(item, home)
        if item.command == NAV_TAKEOFF:
            takeoff_m = altitude
            continue
        if item.position is not None:
            north, east, _ = ned_from_geodetic_m(GeodeticPoint(*item.position, 0.0), home)
        if item.command == NAV_LAND and item.position is None:
            continue  # land where it is
        yaw = item.params[3] if math.isfinite(item.params[3]) else yaw
        legs.append(RouteLeg(north, east, _current(altitude, item), yaw, item.label))
    if takeoff_m is None:
        takeoff_m = legs[0].altitude_m
    return Route(takeoff_m, _moving(legs, takeoff_m), offset)


def _moving(legs: list[RouteLeg], takeoff_m: float) -> tuple[RouteLeg, ...]:
    """The legs that go somewhere: a waypoint where the vehicle already is (the first one over
    the take-off point, a land at the last waypoint) is no leg to plan."""
    kept, at = [], (0.0, 0.0, takeoff_m, 0.0)
    for leg in legs:
        here = (leg.north_m, leg.east_m, leg.altitude_m)
        if math.dist(here, at[:3]) >= SAME_POINT_M or leg.yaw_deg != at[3]:
            kept.append(leg)
            at = (*here, leg.yaw_deg)
    return tuple(kept)


def _current(altitude: float | None, item: PlanItem) -> float:
    if altitude is None:
        raise PlanError(f"{item.label}: no altitude to fly at before it")
    return altitude


def _height_above_home_m(item: PlanItem, home: GeodeticPoint) -> float:
    if item.frame in _RELATIVE_FRAMES:
        height = item.altitude_m
    else:
        height = item.altitude_m - home.alt_amsl_m
    if height <= 0.0:
        where = (
            f"{item.altitude_m:g} m AMSL with home at {home.alt_amsl_m:g} m AMSL"
            if item.frame in _AMSL_FRAMES else f"{item.altitude_m:g} m above home"
        )  # fmt: skip
        raise PlanError(f"{item.label}: {where} is not above home")
    return height
