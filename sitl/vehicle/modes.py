"""Flight modes and how each autopilot style encodes them on the wire.

Inside the simulator a mode is a `FlightMode`; at the MAVLink edge it becomes PX4's custom mode
(main mode << 16 | sub mode << 24) or ArduCopter's mode number, in HEARTBEAT.custom_mode and in
DO_SET_MODE / SET_MODE requests.
"""

from __future__ import annotations

import enum
import math


class Style(enum.Enum):
    """Which autopilot the vehicle imitates: modes, parameters and offboard semantics."""

    PX4 = "px4"
    ARDUPILOT = "ardupilot"

    @property
    def mav_autopilot(self) -> int:
        return 12 if self is Style.PX4 else 3  # MAV_AUTOPILOT_PX4 / MAV_AUTOPILOT_ARDUPILOTMEGA


class FlightMode(enum.Enum):
    """What the simulated autopilot does. Without an RC link, MANUAL and POSITION hold position."""

    MANUAL = "manual"  # PX4 MANUAL, ArduCopter STABILIZE: the boot mode
    POSITION = "position"  # PX4 POSCTL, ArduCopter LOITER
    HOLD = "hold"  # PX4 AUTO.LOITER (Hold), ArduCopter BRAKE
    TAKEOFF = "takeoff"  # PX4 AUTO.TAKEOFF (ArduCopter takes off inside GUIDED)
    OFFBOARD = "offboard"  # PX4 OFFBOARD, ArduCopter GUIDED: external setpoints
    LAND = "land"  # PX4 AUTO.LAND, ArduCopter LAND
    RTL = "rtl"  # ArduCopter RTL (climb to RTL_ALT, fly home, land); PX4 style has none here


# PX4 (px4_custom_mode.h): main modes and AUTO sub modes.
_PX4_MAIN_MANUAL, _PX4_MAIN_POSCTL, _PX4_MAIN_AUTO, _PX4_MAIN_OFFBOARD = 1, 3, 4, 6
_PX4_SUB_TAKEOFF, _PX4_SUB_LOITER, _PX4_SUB_LAND = 2, 3, 6

_PX4_CODES: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (_PX4_MAIN_MANUAL, 0),
    FlightMode.POSITION: (_PX4_MAIN_POSCTL, 0),
    FlightMode.HOLD: (_PX4_MAIN_AUTO, _PX4_SUB_LOITER),
    FlightMode.TAKEOFF: (_PX4_MAIN_AUTO, _PX4_SUB_TAKEOFF),
    FlightMode.OFFBOARD: (_PX4_MAIN_OFFBOARD, 0),
    FlightMode.LAND: (_PX4_MAIN_AUTO, _PX4_SUB_LAND),
}

# ArduCopter mode numbers (ArduCopter/mode.h).
_COPTER_NUMBERS: dict[FlightMode, int] = {
    FlightMode.MANUAL: 0,  # STABILIZE
    FlightMode.POSITION: 5,  # LOITER
    FlightMode.HOLD: 17,  # BRAKE
    FlightMode.OFFBOARD: 4,  # GUIDED
    FlightMode.LAND: 9,  # LAND
    FlightMode.RTL: 6,  # RTL
}
_COPTER_ALIASES = {16: FlightMode.POSITION, 2: FlightMode.POSITION}  # POSHOLD, ALT_HOLD

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128


def custom_mode(style: Style, mode: FlightMode) -> int:
    """HEARTBEAT.custom_mode for `mode`."""
    if style is Style.PX4:
        main, sub = _PX4_CODES[mode]
        return main << 16 | sub << 24
    return _COPTER_NUMBERS[mode]


def base_mode(armed: bool) -> int:
    return MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)


def mode_name(style: Style, mode: FlightMode) -> str:
    """The name a ground station shows (pymavlink's naming)."""
    px4 = {
        FlightMode.MANUAL: "MANUAL",
        FlightMode.POSITION: "POSCTL",
        FlightMode.HOLD: "LOITER",
        FlightMode.TAKEOFF: "TAKEOFF",
        FlightMode.OFFBOARD: "OFFBOARD",
        FlightMode.LAND: "LAND",
    }
    copter = {
        FlightMode.MANUAL: "STABILIZE",
        FlightMode.POSITION: "LOITER",
        FlightMode.HOLD: "BRAKE",
        FlightMode.OFFBOARD: "GUIDED",
        FlightMode.LAND: "LAND",
        FlightMode.RTL: "RTL",
    }
    return (px4 if style is Style.PX4 else copter)[mode]


def supports(style: Style, mode: FlightMode) -> bool:
    return mode in (_PX4_CODES if style is Style.PX4 else _COPTER_NUMBERS)


def _as_int(value: float) -> int | None:
    """Command parameters arrive as floats, NaN when unused (PX4-style clients)."""
    if value is None or not math.isfinite(value) or value < 0 or value != int(value):
        return None
    return int(value)


def decode_px4(main_mode: float, sub_mode: float) -> FlightMode | None:
    main, sub = _as_int(main_mode), _as_int(sub_mode)
    if main is None:
        return None
    sub = sub or 0
    for mode, (code_main, code_sub) in _PX4_CODES.items():
        if main == code_main and (main != _PX4_MAIN_AUTO or sub == code_sub):
            return mode
    return None


def decode_copter(number: float) -> FlightMode | None:
    value = _as_int(number)
    if value is None:
        return None
    for mode, code in _COPTER_NUMBERS.items():
        if code == value:
            return mode
    return _COPTER_ALIASES.get(value)


def decode_set_mode_command(style: Style, param1: float, param2: float, param3: float):
    """DO_SET_MODE (176): param1 base mode (custom bit required), param2 main / mode number,
    param3 PX4 sub mode. Returns the requested FlightMode or None if not understood."""
    base = _as_int(param1)
    if base is None or not base & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    if style is Style.PX4:
        return decode_px4(param2, param3)
    return decode_copter(param2)


def decode_custom_mode(style: Style, value: int) -> FlightMode | None:
    """SET_MODE (msg 11) carries the heartbeat encoding."""
    if style is Style.PX4:
        return decode_px4((value >> 16) & 0xFF, (value >> 24) & 0xFF)
    return decode_copter(value)
