"""One rule set per autopilot: what qball-sitl does differently as PX4 or as ArduCopter.

The vehicle core (autopilot.py) keeps what both share and asks its `AutopilotRules` wherever
they differ: which modes and setpoints they take and what they answer, what they say, their
failsafes and timers, and how they present themselves on the link (heartbeat flags, estimator
flags, unasked streams, data-stream groups). px4_rules.py and ardupilot_rules.py implement it;
`rules_for` picks one. Methods get the vehicle (a `SimulatedAutopilot`) to read its state and
to act through its public methods. Simulated seconds throughout.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from sitl.vehicle.ardupilot_rules import ArduCopterRules
from sitl.vehicle.modes import FlightMode, Style
from sitl.vehicle.params import ParamTable
from sitl.vehicle.px4_rules import Px4Rules

if TYPE_CHECKING:
    from sitl.vehicle.autopilot import SimulatedAutopilot
    from sitl.vehicle.setpoints import AttitudeTarget, PositionTarget


class AutopilotRules(Protocol):
    style: Style  # the wire encodings (modes.py, params.py, setpoints.py)
    # An offboard position setpoint above a vehicle on the ground lifts it off (PX4), or waits
    # for a take-off (ArduCopter GUIDED: not flown, and no reason not to auto-disarm).
    position_setpoints_lift_off: bool
    setpoints_end_takeoff: bool  # a new setpoint ends an autopilot take-off
    offboard_entry_holds: bool  # entering OFFBOARD / GUIDED holds, forgetting old setpoints
    # On the link: AUTOPILOT_VERSION's version and capability bits beyond the shared ones;
    # the streams sent unasked, and while the estimator starts up [Hz by message id]; the
    # messages of the other autopilot it lacks; the answers to an interval or a message it
    # cannot send; whether it sends HOME_POSITION when home is set and HEARTBEAT when the mode
    # changes, between the streamed ones.
    version: tuple[int, int, int]
    capabilities_extra: int
    unasked_rates_hz: dict[int, float]
    start_up_rates_hz: dict[int, float]
    lacks_messages: frozenset[int]
    interval_refusal: int
    request_refusal: int
    announces_changes: bool

    # --- arming, modes and commands: MAV_RESULT values; a refusal says why where theirs do ---
    def prearm_ok(self, vehicle: SimulatedAutopilot) -> bool: ...
    def arming_refusal(self, vehicle: SimulatedAutopilot) -> int | None: ...
    def disarm_refusal(self, vehicle: SimulatedAutopilot) -> int: ...
    def arming_text(self, armed: bool, reason: str) -> str: ...
    def mode_request(self, vehicle: SimulatedAutopilot, mode: FlightMode) -> int: ...
    def undecoded_mode_result(self, vehicle: SimulatedAutopilot, base_mode, number) -> int: ...
    def takeoff_command(self, vehicle: SimulatedAutopilot, altitude: float) -> int: ...
    def other_command(self, vehicle: SimulatedAutopilot, command_id: int, p) -> int: ...

    # --- setpoints: whether one is taken, one the decoder refused, SET_ATTITUDE_TARGET's
    # thrust as the plant's normalised thrust, and the timeout (True: it acted) ---
    def accepts_setpoint(
        self, vehicle: SimulatedAutopilot, target: PositionTarget | AttitudeTarget
    ) -> bool: ...
    def invalid_setpoint(self, vehicle: SimulatedAutopilot) -> None: ...
    def collective_thrust(self, vehicle: SimulatedAutopilot, target: AttitudeTarget) -> float: ...
    def setpoints_expired(self, vehicle: SimulatedAutopilot, t_s: float) -> bool: ...

    # --- failsafes and timers: a ground station heard; ticks before and after the modes ---
    def heard_from_gcs(self, system_id: int, t_s: float) -> None: ...
    def link_tick(self, vehicle: SimulatedAutopilot, t_s: float) -> None: ...
    def failsafe_tick(self, vehicle: SimulatedAutopilot, t_s: float) -> None: ...
    def disarm_delay_s(self, params: ParamTable) -> float: ...

    # --- on the link: HEARTBEAT (base_mode, system_status), estimator flags, whether positions
    # are sent yet, and a REQUEST_DATA_STREAM group's messages ---
    def heartbeat_state(self, vehicle: SimulatedAutopilot) -> tuple[int, int]: ...
    def estimator_flags(self, ready: bool) -> int: ...
    def sends_position(self, vehicle: SimulatedAutopilot) -> bool: ...
    def data_stream(self, stream_id: int) -> tuple[int, ...]: ...


def rules_for(style: Style, params: ParamTable) -> AutopilotRules:
    """The rules of `style`, reading (and watching) the vehicle's `params`."""
    return Px4Rules() if style is Style.PX4 else ArduCopterRules(params)
