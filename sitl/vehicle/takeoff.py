"""Where the vehicle is in its take-off: on the ground, climbing to a target, or airborne.

Only an autopilot's own take-off climbs to a target (PX4's AUTO.TAKEOFF, ArduCopter's NAV_TAKEOFF
in GUIDED); a vehicle lifted by offboard setpoints goes from the ground to airborne directly.
Ground and air follow the plant's ground contact, read once per tick at its start, so that every
decision of a tick sees the same phase. Positions NED [m].
"""

from __future__ import annotations

import enum

REACHED_M = 0.1  # the take-off is done within this of its target altitude


class TakeoffPhase(enum.Enum):
    ON_GROUND = "on_ground"
    CLIMBING = "climbing"
    AIRBORNE = "airborne"


class Takeoff:
    """The phase, and the target while climbing. The autopilot calls `observe` at the start of
    every tick and `reached` where it acts on a finished climb."""

    def __init__(self) -> None:
        self.phase = TakeoffPhase.ON_GROUND
        self.target_down_m: float | None = None  # set while climbing only

    @property
    def climbing(self) -> bool:
        return self.phase is TakeoffPhase.CLIMBING

    @property
    def on_ground(self) -> bool:
        """On the ground and not taking off (a climb that has not left the ground yet is not)."""
        return self.phase is TakeoffPhase.ON_GROUND

    def begin(self, target_down_m: float) -> None:
        self.phase, self.target_down_m = TakeoffPhase.CLIMBING, target_down_m

    def end(self, landed: bool) -> None:
        """Stop climbing (another mode, a new target, disarmed); a no-op when not climbing."""
        if self.climbing:
            self._settle(landed)

    def observe(self, landed: bool) -> None:
        """The plant's ground contact at the start of a tick; a climb stays a climb."""
        if not self.climbing:
            self._settle(landed)

    def reached(self, down_m: float) -> float | None:
        """While climbing: the target's down coordinate once within REACHED_M of it (the phase
        is then airborne), else None."""
        if not self.climbing or abs(down_m - self.target_down_m) >= REACHED_M:
            return None
        target = self.target_down_m
        self.phase, self.target_down_m = TakeoffPhase.AIRBORNE, None
        return target

    def _settle(self, landed: bool) -> None:
        self.phase = TakeoffPhase.ON_GROUND if landed else TakeoffPhase.AIRBORNE
        self.target_down_m = None
