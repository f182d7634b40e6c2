"""The vehicle's parameter table and its two wire encodings.

PX4 sends integer parameters with their 4 bytes reinterpreted as a float (bytewise encoding);
ArduPilot casts them to float. Both use PARAM_VALUE.param_type to say what the value really is
(ArduPilot's own types: INT8, INT16, INT32, REAL32, as a 4.7 SITL reports them).
Parameters whose name starts with SIM_ belong to the simulator, the rest imitate the autopilot;
FRAME_* and SERVOn_FUNCTION describe the plant's motors (frame.py) and cannot be changed.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

from sitl.vehicle.modes import Style

MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32 = 2, 4, 6
MAV_PARAM_TYPE_REAL32 = 9


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float
    is_int: bool
    minimum: float
    maximum: float
    description: str
    param_type: int  # PARAM_VALUE.param_type


def _f(name, default, lo, hi, text) -> ParamSpec:
    return ParamSpec(name, float(default), False, lo, hi, text, MAV_PARAM_TYPE_REAL32)


def _i(name, default, lo, hi, text, param_type=MAV_PARAM_TYPE_INT32) -> ParamSpec:
    return ParamSpec(name, int(default), True, lo, hi, text, param_type)


def _i8(name, default, lo, hi, text) -> ParamSpec:
    return _i(name, default, lo, hi, text, MAV_PARAM_TYPE_INT8)


def _i16(name, default, lo, hi, text) -> ParamSpec:
    return _i(name, default, lo, hi, text, MAV_PARAM_TYPE_INT16)


_COMMON = (
    _i("SYS_FAILURE_EN", 0, 0, 1, "1 allows MAV_CMD_INJECT_FAILURE (as PX4)"),
    _i("SIM_ENGINE_FAIL", 0, 0, 15, "bitmask of failed rotors, bit 0 = rotor 1 (ArduPilot SITL)"),
    _f("SIM_ENGINE_MUL", 0.0, 0.0, 1.0, "thrust multiplier of the rotors in SIM_ENGINE_FAIL"),
    _f("SIM_SPEEDUP", 1.0, 0.0, 1000.0, "simulated seconds per wall second (read only)"),
)

_PX4 = (
    _f("COM_OF_LOSS_T", 1.0, 0.0, 60.0, "offboard setpoint loss timeout before failsafe [s]"),
    _f("SIM_OF_LAND_T", 5.0, 0.0, 600.0, "hold time after offboard loss before landing [s]"),
    _f("COM_DISARM_PRFLT", 10.0, -1.0, 60.0, "disarm if armed and not taken off within [s]"),
    _f("MIS_TAKEOFF_ALT", 1.0, 0.1, 10.0, "AUTO.TAKEOFF altitude above home [m]"),
    _i("MAV_SYS_ID", 1, 1, 255, "MAVLink system id (read only)"),
)

_ARDUPILOT = (
    _f("GUID_TIMEOUT", 3.0, 0.1, 5.0, "GUIDED velocity/acceleration target expiry [s]"),
    _i("GUID_OPTIONS", 0, 0, 65535, "bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust, not climb"),
    _i8("DISARM_DELAY", 10, 0, 127, "disarm if armed and on the ground for [s]"),
    # SET_ATTITUDE_TARGET's climb-rate thrust: 1 climbs at WPNAV_SPEED_UP, 0 sinks at _DN.
    _f("WPNAV_SPEED_UP", 250.0, 10.0, 1000.0, "climb rate at thrust 1 in climb-rate mode [cm/s]"),
    _f("WPNAV_SPEED_DN", 150.0, 10.0, 500.0, "descent rate at thrust 0 in climb-rate mode [cm/s]"),
    _i16("SYSID_THISMAV", 1, 1, 255, "MAVLink system id (read only)"),
    # GCS failsafe (ArduCopter events.cpp): no heartbeat from SYSID_MYGCS for FS_GCS_TIMEOUT.
    _i8("FS_GCS_ENABLE", 0, 0, 7, "GCS failsafe: 0 off, 1/2/3/6 RTL, 4/5 Land, 7 Brake"),
    _f("FS_GCS_TIMEOUT", 5.0, 2.0, 120.0, "GCS heartbeat loss before the GCS failsafe [s]"),
    _i16("SYSID_MYGCS", 255, 1, 255, "the GCS's system id: its heartbeats (any component) count"),
    _i("FS_OPTIONS", 16, 0, 63, "8: continue landing, 16: continue in STABILIZE / LOITER"),
    # RTL (ArduCopter mode_rtl.cpp): climb to RTL_ALT (less near home: the cone), home, land.
    _i("RTL_ALT", 1500, 30, 300000, "RTL return altitude above home, at least [cm]"),
    _f("RTL_CONE_SLOPE", 3.0, 0.0, 10.0, "RTL climbs at most slope x distance home (0: off)"),
    _i("RTL_LOIT_TIME", 5000, 0, 60000, "RTL hover over home before descending [ms]"),
    # The plant's motors (frame.py; set at start from the plant, read only).
    _i16("MOT_PWM_MIN", 1000, 0, 2200, "ESC pulse at zero throttle [us] (read only)"),
    _i16("MOT_PWM_MAX", 2000, 0, 2200, "ESC pulse at full throttle [us] (read only)"),
    _i8("FRAME_CLASS", 1, 0, 15, "1: quad (read only)"),
    _i8("FRAME_TYPE", 0, 0, 18, "0: plus, 1: X (read only)"),
    *(_i16(f"SERVO{n}_FUNCTION", 32 + n, 0, 200, f"output {n} drives motor (value - 32), read only")
      for n in range(1, 5)),
)  # fmt: skip

_PLANT = ("FRAME_CLASS", "FRAME_TYPE", "MOT_PWM_MIN", "MOT_PWM_MAX")
READ_ONLY = frozenset(
    {"SIM_SPEEDUP", "MAV_SYS_ID", "SYSID_THISMAV", *_PLANT}
    | {f"SERVO{n}_FUNCTION" for n in range(1, 5)}
)


class ParamError(ValueError):
    """A PARAM_SET the vehicle refuses (unknown name, out of range, read only)."""


def encode_wire(style: Style, value: float, is_int: bool) -> tuple[float, int]:
    """(PARAM_VALUE.param_value, param_type) for a value."""
    if not is_int:
        return float(value), MAV_PARAM_TYPE_REAL32
    if style is Style.PX4:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0], MAV_PARAM_TYPE_INT32
    return float(int(value)), MAV_PARAM_TYPE_INT32


def decode_wire(style: Style, wire_value: float, is_int: bool) -> float:
    """A PARAM_SET value back into the parameter's own type."""
    if not is_int:
        return float(wire_value)
    if style is Style.PX4:
        return struct.unpack("<i", struct.pack("<f", wire_value))[0]
    if math.isnan(wire_value):
        raise ParamError("NaN for an integer parameter")
    return int(round(wire_value))


class ParamTable:
    """Named parameters with defaults, ranges and change listeners."""

    def __init__(self, style: Style):
        self.style = style
        specs = _COMMON + (_PX4 if style is Style.PX4 else _ARDUPILOT)
        self._specs = {spec.name: spec for spec in sorted(specs, key=lambda s: s.name)}
        self._values = {name: spec.default for name, spec in self._specs.items()}
        self._listeners: list[Callable[[str, float], None]] = []

    def __len__(self) -> int:
        return len(self._specs)

    def __contains__(self, name: str) -> bool:
        return name in self._specs

    @property
    def names(self) -> list[str]:
        return list(self._specs)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def spec(self, name: str) -> ParamSpec:
        try:
            return self._specs[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name}") from None

    def get(self, name: str) -> float:
        self.spec(name)
        return self._values[name]

    def on_change(self, listener: Callable[[str, float], None]) -> None:
        self._listeners.append(listener)

    def set(self, name: str, value: float, *, force: bool = False) -> float:
        """Set and notify listeners; `force` allows read-only ones (the simulator's own)."""
        spec = self.spec(name)
        if name in READ_ONLY and not force:
            raise ParamError(f"{name} is read only")
        if math.isnan(value) or not spec.minimum <= value <= spec.maximum:
            raise ParamError(f"{name}={value} outside [{spec.minimum}, {spec.maximum}]")
        value = int(value) if spec.is_int else float(value)
        self._values[name] = value
        for listener in self._listeners:
            listener(name, value)
        return value

    def wire(self, name: str) -> tuple[float, int]:
        """(param_value, param_type) for PARAM_VALUE; integers in INT32's encoding, typed as
        the autopilot types the parameter."""
        spec = self.spec(name)
        value, _ = encode_wire(self.style, self._values[name], spec.is_int)
        return value, spec.param_type

    def set_from_wire(self, name: str, wire_value: float) -> float:
        spec = self.spec(name)
        return self.set(name, decode_wire(self.style, wire_value, spec.is_int))
