"""ArduCopter's RTL, as qball-sitl flies it: climb, return, hover over home, land.

After ArduCopter's mode_rtl.cpp: the return altitude is RTL_ALT above home, or the current one
if higher; near home the climb is cut to the cone RTL_CONE_SLOPE x distance (at least 2.5 m
above where it is, RTL_ABS_MIN_CLIMB); it climbs in place, flies home at that altitude, hovers
RTL_LOIT_TIME, then lands. Positions NED [m]; the plant's controller smooths each step.
"""

from __future__ import annotations

import enum
import math

from sitl.vehicle.params import ParamTable

REACHED_M = 0.1  # a phase's point is reached within this
ABS_MIN_CLIMB_M = 2.5  # RTL_ABS_MIN_CLIMB
MIN_CONE_SLOPE = 0.5  # RTL_MIN_CONE_SLOPE: shallower cones are ignored


class RtlPhase(enum.Enum):
    CLIMB = "climb"
    RETURN = "return"
    LOITER = "loiter"
    LAND = "land"


def return_down_m(
    params: ParamTable, position_ned_m: tuple[float, float, float],
    home_ned_m: tuple[float, float, float],
) -> float:  # fmt: skip
    """The NED down coordinate RTL flies home at (mode_rtl.cpp compute_return_target)."""
    above_home_m = home_ned_m[2] - position_ned_m[2]
    target_m = max(params.get("RTL_ALT") / 100.0, above_home_m)
    slope = params.get("RTL_CONE_SLOPE")
    if slope >= MIN_CONE_SLOPE:
        distance_m = math.dist(position_ned_m[:2], home_ned_m[:2])
        target_m = min(target_m, max(distance_m * slope, above_home_m + ABS_MIN_CLIMB_M))
    return home_ned_m[2] - max(target_m, above_home_m)


class ReturnToLaunch:
    """One RTL from where it was engaged. `step(t_s, position)` returns the point to hold now,
    or None once it is time to land (then the autopilot commands the plant's landing)."""

    def __init__(self, params: ParamTable, position_ned_m, home_ned_m):
        self.params = params
        self.home_ned_m = tuple(home_ned_m)
        self.down_m = return_down_m(params, tuple(position_ned_m), self.home_ned_m)
        self.phase = RtlPhase.CLIMB
        self._climb_to = (position_ned_m[0], position_ned_m[1], self.down_m)
        self._loiter_until_s = math.inf
        self._changed = True

    def step(self, t_s: float, position_ned_m) -> tuple[tuple[float, float, float] | None, bool]:
        """(point to hold or None to land, whether that changed since the last step)."""
        if self.phase is RtlPhase.CLIMB and math.dist(position_ned_m, self._climb_to) < REACHED_M:
            self._enter(RtlPhase.RETURN)
        home_high = (self.home_ned_m[0], self.home_ned_m[1], self.down_m)
        if self.phase is RtlPhase.RETURN and math.dist(position_ned_m, home_high) < REACHED_M:
            self._enter(RtlPhase.LOITER)
            self._loiter_until_s = t_s + self.params.get("RTL_LOIT_TIME") / 1000.0
        if self.phase is RtlPhase.LOITER and t_s >= self._loiter_until_s:
            self._enter(RtlPhase.LAND)
        changed, self._changed = self._changed, False
        point = {RtlPhase.CLIMB: self._climb_to, RtlPhase.RETURN: home_high,
                 RtlPhase.LOITER: home_high}.get(self.phase)  # fmt: skip
        return point, changed

    def _enter(self, phase: RtlPhase) -> None:
        self.phase, self._changed = phase, True
