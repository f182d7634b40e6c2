"""What the flight state machine (machine.py) hears and says: the vehicle's state as a `Tick`,
the actions it asks the executor for, how a flight ends, and the report of each leg. Frozen
values (LegReport excepted: the executor fills in what was measured)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import NamedTuple

from qball_gcs.core.reference import Trajectory
from qball_gcs.io.modes import VehicleMode

Pose = tuple[float, float, float, float]  # x, y, z, yaw (paper frame)


class Outcome(StrEnum):
    COMPLETE = "complete"
    REFUSED = "refused"  # infeasible before arming, or a leg that became infeasible
    LINK_LOST = "link_lost"
    FAULT_LANDED = "fault_landed"
    TIMED_OUT = "timed_out"  # the vehicle did not do what it was told in time
    OVERRIDDEN = "overridden"  # a pilot or the vehicle's failsafe took it out of OFFBOARD


class Tick(NamedTuple):
    """The vehicle now. t_s is its clock (it stops with the link); wall_s is the executor's
    monotonic clock, for waits that must end even when the vehicle is silent. A NamedTuple,
    immutable as the other values here: one is made at every executor poll (50 per second of
    vehicle time, also in a lockstep campaign flight), and a frozen dataclass of twelve fields
    costs several times more to make."""

    t_s: float
    wall_s: float
    pose: Pose  # measured, yaw as the autopilot reports it
    rate: Pose  # measured velocity (x, y, z) and 0 for yaw
    position_t_s: float  # vehicle time of the position sample: a fresh one shows the link is back
    link_alive: bool = True
    armed: bool = False
    on_ground: bool = True
    offboard: bool = False  # in the mode that follows our setpoints (OFFBOARD / GUIDED)
    clock_rate: float = 1.0  # vehicle seconds per wall second (a sped-up simulator runs faster)
    home: Pose | None = None  # HOME_POSITION's local x, y, z in the paper frame, if any was sent
    home_updates: int = 0  # HOME_POSITION messages so far: a new one may move home

    def wall_deadline(self, vehicle_s: float, margin_wall_s: float) -> float:
        """A wall time by which vehicle_s of vehicle time should have passed, with a margin."""
        return self.wall_s + vehicle_s / max(self.clock_rate, 1.0) + margin_wall_s


# --- actions ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Stream:
    """Stream `trajectory` from now on, its t = 0 being vehicle time t0_s."""

    trajectory: Trajectory
    t0_s: float


@dataclass(frozen=True)
class StartStream:
    pass


@dataclass(frozen=True)
class PauseStream:
    pass


@dataclass(frozen=True)
class ResumeStream:
    pass


@dataclass(frozen=True)
class SetMode:
    mode: VehicleMode  # the autopilot's own name for it comes from io/modes.py
    reason: str | None = None


@dataclass(frozen=True)
class Arm:
    pass


@dataclass(frozen=True)
class Disarm:
    pass


@dataclass(frozen=True)
class TakeOff:
    """ArduPilot's NAV_TAKEOFF: the autopilot climbs by itself."""

    altitude_m: float


@dataclass(frozen=True)
class Emit:
    event: str
    fields: dict = field(default_factory=dict)


@dataclass(frozen=True)
class LegDone:
    """A leg's settling time and hover are over: the executor reports its error and peak pitch."""

    number: int
    target: Pose
    t0_s: float
    settling_time_s: float


@dataclass(frozen=True)
class Finish:
    outcome: Outcome
    reason: str = ""


Action = (
    Stream | StartStream | PauseStream | ResumeStream | SetMode | Arm | Disarm | TakeOff | Emit
    | LegDone | Finish
)  # fmt: skip


@dataclass
class LegReport:
    target: Pose
    settling_time_s: float
    binding: str | None
    error_m: float | None = None
    peak_pitch_deg: float | None = None  # measured, over the leg's settling time
    started_at_s: float | None = None  # vehicle time the leg's trajectory started
    planned_peak_pitch_deg: float | None = None  # |theta| the plan reaches
