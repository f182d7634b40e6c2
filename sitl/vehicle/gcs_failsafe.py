"""ArduCopter's GCS failsafe, its timing: the ground station's heartbeat lost, then found again.

As ArduCopter (events.cpp failsafe_gcs_check, GCS_Common handle_heartbeat): every HEARTBEAT
from system SYSID_MYGCS counts, whatever its component or type (a ground station or a companion
speaking as system 255); nothing is watched until the first one has been seen; the failsafe
starts when none has come for FS_GCS_TIMEOUT and clears with the next one. What the vehicle
does then is the autopilot's (autopilot.py). Simulated seconds throughout.
"""

from __future__ import annotations

import enum

from sitl.vehicle.params import ParamTable


class GcsLink(enum.Enum):
    LOST = "lost"
    RESTORED = "restored"


# FS_GCS_ENABLE -> what the vehicle does. qball-sitl has no SmartRTL and no AUTO missions: the
# fallback ArduCopter itself takes (RTL or LAND) stands in, as its parameter table documents.
ACTIONS = {1: "RTL", 2: "RTL", 3: "RTL", 4: "LAND", 5: "LAND", 6: "RTL", 7: "BRAKE"}
CONTINUE_IF_LANDING = 8  # FS_OPTIONS bit 3
CONTINUE_IF_PILOT_CONTROL = 16  # FS_OPTIONS bit 4 (ArduCopter's default)
NONE, DISARM = "none", "DISARM"


def response(
    action: str, options: int, *, armed: bool, landed: bool, landing: bool, pilot_mode: bool
) -> tuple[str, str]:
    """(STATUSTEXT, what to do: NONE, DISARM or the action's mode) on losing the GCS, in the
    order of ArduCopter's failsafe_gcs_on_event (its battery and AUTO cases have no
    counterpart here)."""
    if not armed:
        return "GCS Failsafe", NONE
    if landed:
        return "GCS Failsafe - Disarming", DISARM
    if landing and options & CONTINUE_IF_LANDING:
        return "GCS Failsafe - Continuing Landing", "LAND"
    if pilot_mode and options & CONTINUE_IF_PILOT_CONTROL:
        return "GCS Failsafe - Continuing Pilot Control", NONE
    return "GCS Failsafe", action


class GcsFailsafe:
    """Call `heard(system_id, t_s)` for each ground-station heartbeat and `check(t_s)` every
    tick; check returns LOST or RESTORED on the tick the link changes, else None."""

    def __init__(self, params: ParamTable):
        self.params = params
        self.last_heard_s: float | None = None
        self.active = False

    @property
    def enabled(self) -> bool:
        return "FS_GCS_ENABLE" in self.params and self.params.get("FS_GCS_ENABLE") != 0

    @property
    def action(self) -> str | None:
        """The mode FS_GCS_ENABLE asks for (RTL, LAND, BRAKE), or None when disabled."""
        return ACTIONS.get(int(self.params.get("FS_GCS_ENABLE"))) if self.enabled else None

    def heard(self, system_id: int, t_s: float) -> None:
        if "SYSID_MYGCS" in self.params and system_id == self.params.get("SYSID_MYGCS"):
            self.last_heard_s = t_s

    def check(self, t_s: float) -> GcsLink | None:
        if not self.enabled or self.last_heard_s is None:
            return None
        silent_s = t_s - self.last_heard_s
        if self.active and silent_s < self.params.get("FS_GCS_TIMEOUT"):
            self.active = False
            return GcsLink.RESTORED
        if not self.active and silent_s > self.params.get("FS_GCS_TIMEOUT"):
            self.active = True
            return GcsLink.LOST
        return None
