"""The vehicle's MAVLink endpoint: decodes what clients send, acknowledges every command, answers
parameter and message requests, and sends the telemetry streams when they are due.

Flight decisions are the autopilot's (autopilot.py) and its rules' (rules.py): which streams go
unasked, what REQUEST_DATA_STREAM starts, what an unknown request is answered; this module only
speaks MAVLink.
"""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.vehicle import telemetry
from sitl.vehicle.clock import StreamSchedule
from sitl.vehicle.link import LinkStats, UdpLink
from sitl.vehicle.mavconst import ACCEPTED, DENIED

if TYPE_CHECKING:
    from sitl.vehicle.autopilot import SimulatedAutopilot
from sitl.vehicle.modes import decode_custom_mode
from sitl.vehicle.params import ParamError, ParamTable
from sitl.vehicle.setpoints import decode_attitude_target, decode_position_target
from sitl.vehicle.telemetry import TelemetryContext

CMD_SET_MESSAGE_INTERVAL, CMD_GET_MESSAGE_INTERVAL = 511, 510
CMD_REQUEST_MESSAGE, CMD_REQUEST_AUTOPILOT_CAPABILITIES = 512, 520
MAX_INTERVAL_US = 2**31 - 1  # MESSAGE_INTERVAL.interval_us is an int32
_IGNORED = frozenset({"HEARTBEAT", "MANUAL_CONTROL", "RADIO_STATUS"})
MAX_STREAM_RATE_HZ = 50  # REQUEST_DATA_STREAM rates above are cut to this (as ArduPilot)
# What ArduPilot counts as the ground station being there (GCS_Common: sysid_mygcs_seen).
_GCS_PRESENCE = frozenset({"HEARTBEAT", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE"})


class Endpoint:
    """MAVLink side of one simulated vehicle over one or more links."""

    def __init__(
        self,
        links: list[UdpLink],
        autopilot: SimulatedAutopilot,
        params: ParamTable,
        system_id: int = 1,
        component_id: int = 1,
    ):
        self.links = links
        self.autopilot = autopilot
        self.params = params
        self.ids = (system_id, component_id)
        self.rules = autopilot.rules
        self.schedule = StreamSchedule(self.rules.unasked_rates_hz)
        self.ctx = TelemetryContext(autopilot.vehicle, autopilot, self.rules)
        self.readings = None
        self.handled = 0
        self._homes_announced = 0  # the autopilot's home_sets already sent (announces_changes)
        self._mode_announced = autopilot.mode
        self._handlers = {
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_MODE": self._on_set_mode,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target,
            "SET_ATTITUDE_TARGET": self._on_attitude_target,
            "REQUEST_DATA_STREAM": self._on_request_data_stream,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "TIMESYNC": self._on_timesync,
        }

    # ----- stats -------------------------------------------------------------------------
    def stats(self) -> LinkStats:
        total = LinkStats()
        for link in self.links:
            total.add(link.stats)
        return total

    # ----- outgoing ----------------------------------------------------------------------
    def _builds(self, msg_id: int) -> bool:
        return msg_id in telemetry.BUILDERS and msg_id not in self.rules.lacks_messages

    def _build(self, msg_id: int):
        if not self._builds(msg_id) or self.readings is None:
            return None
        return telemetry.BUILDERS[msg_id](self.ctx, self.readings)

    def broadcast(self, message) -> None:
        for link in self.links:
            link.send(message)

    def send_due(self, readings) -> None:
        """Streams due at the readings' time, then queued STATUSTEXTs."""
        self.readings = readings
        stats = self.stats()
        self.ctx.link_errors = stats.malformed + stats.unsigned_rejected
        for msg_id in self.schedule.pop_due(readings.t_s):
            message = self._build(msg_id)
            if message is not None:
                self.broadcast(message)
        if self.rules.announces_changes:
            self._announce_changes()
        while self.autopilot.statustexts:
            severity, text = self.autopilot.statustexts.popleft()
            self.broadcast(mavlink.MAVLink_statustext_message(severity, text.encode(), 0, 0))

    def _announce_changes(self) -> None:
        """ArduPilot sends HOME_POSITION whenever home is set (at boot, at arming) and HEARTBEAT
        as soon as the mode changes."""
        if self.autopilot.home_sets != self._homes_announced:
            self._homes_announced = self.autopilot.home_sets
            self.broadcast(self._build(mavlink.MAVLINK_MSG_ID_HOME_POSITION))
        if self.autopilot.mode is not self._mode_announced:
            self._mode_announced = self.autopilot.mode
            self.broadcast(self._build(mavlink.MAVLINK_MSG_ID_HEARTBEAT))

    # ----- incoming ----------------------------------------------------------------------
    def poll(self) -> int:
        """Handle everything waiting on the links; returns the number of messages handled."""
        count = 0
        for link in self.links:
            for message in link.poll():
                self._dispatch(message, link)
                count += 1
        self.handled += count
        return count

    def _for_us(self, message) -> bool:
        target_system = getattr(message, "target_system", 0)
        target_component = getattr(message, "target_component", 0)
        return target_system in (0, self.ids[0]) and target_component in (0, self.ids[1])

    def _dispatch(self, message, link: UdpLink) -> None:
        kind = message.get_type()
        if kind in _GCS_PRESENCE:
            self.autopilot.heard_from_gcs(message.get_srcSystem())
        if kind in _IGNORED or not self._for_us(message):
            return
        handler = self._handlers.get(kind)
        if handler is None:
            return
        try:
            handler(message, link)
        except (ValueError, OverflowError, struct.error):
            # Field values no check above foresaw (the fuzz test finds none today): drop the
            # message like a malformed frame rather than lose the vehicle.
            link.count_malformed("invalid_fields")

    def _ack(self, link: UdpLink, message, command: int, result: int) -> None:
        link.send(
            mavlink.MAVLink_command_ack_message(
                command, result, 0, 0, message.get_srcSystem(), message.get_srcComponent()
            )
        )

    def _on_command_long(self, message, link: UdpLink) -> None:
        params = (
            message.param1, message.param2, message.param3, message.param4,
            message.param5, message.param6, message.param7,
        )  # fmt: skip
        self._command(message, link, message.command, params)

    def _on_command_int(self, message, link: UdpLink) -> None:
        params = (
            message.param1, message.param2, message.param3, message.param4,
            float(message.x), float(message.y), message.z,
        )  # fmt: skip
        self._command(message, link, message.command, params)

    def _command(self, message, link: UdpLink, command: int, p: tuple[float, ...]) -> None:
        if command in (CMD_REQUEST_MESSAGE, CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            wanted = (
                mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
                if command == CMD_REQUEST_AUTOPILOT_CAPABILITIES
                else _as_msg_id(p[0])
            )
            reply = None if wanted is None else self._build(wanted)
            result = ACCEPTED if reply is not None else self.rules.request_refusal
            self._ack(link, message, command, result)
            if reply is not None:
                link.send(reply)
            return
        if command == CMD_SET_MESSAGE_INTERVAL:
            self._ack(link, message, command, self._set_interval(p[0], p[1]))
            return
        if command == CMD_GET_MESSAGE_INTERVAL:
            msg_id = _as_msg_id(p[0])
            msg_id = msg_id if msg_id is not None and msg_id <= 0xFFFF else None  # a uint16 field
            self._ack(link, message, command, ACCEPTED if msg_id is not None else DENIED)
            if msg_id is not None:
                interval = self.schedule.interval_s(msg_id)
                interval_us = -1 if interval is None else int(interval * 1e6)
                link.send(mavlink.MAVLink_message_interval_message(msg_id, interval_us))
            return
        self._ack(link, message, command, self.autopilot.command(command, p))

    def _set_interval(self, msg_param: float, interval_param: float) -> int:
        msg_id = _as_msg_id(msg_param)
        if msg_id is None or not self._builds(msg_id) or not math.isfinite(interval_param):
            return self.rules.interval_refusal
        if 0 < interval_param < 1000 or interval_param > MAX_INTERVAL_US:  # > 1 kHz, or int32
            return DENIED
        self.schedule.set_interval(msg_id, interval_param, self.autopilot.t_s)
        return ACCEPTED

    def _on_set_mode(self, message, link: UdpLink) -> None:
        mode = None
        if message.base_mode & 1:
            mode = decode_custom_mode(self.rules.style, message.custom_mode)
        result = self.autopilot.set_mode_request(message.base_mode, message.custom_mode, mode)
        self._ack(link, message, mavlink.MAVLINK_MSG_ID_SET_MODE, result)

    def _on_request_data_stream(self, message, link: UdpLink) -> None:
        """ArduPilot's stream groups: start one, or all (id 0), at a rate (0 stops), or stop it;
        the group's messages take that rate whatever SET_MESSAGE_INTERVAL gave them before."""
        if message.start_stop not in (0, 1):
            return
        hz = min(message.req_message_rate, MAX_STREAM_RATE_HZ) if message.start_stop else 0
        interval_us = 1e6 / hz if hz > 0 else -1
        for msg_id in self.rules.data_stream(message.req_stream_id):
            self.schedule.set_interval(msg_id, interval_us, self.autopilot.t_s)

    def _on_position_target(self, message, link: UdpLink) -> None:
        readings = self.autopilot.readings
        target = decode_position_target(
            self.rules.style,
            message.coordinate_frame,
            message.type_mask,
            (message.x, message.y, message.z),
            (message.vx, message.vy, message.vz),
            (message.afx, message.afy, message.afz),
            message.yaw,
            readings.position_ned_m,
            readings.attitude_rpy_rad[2],
        )
        if target is None:
            self.autopilot.invalid_setpoint()
        else:
            self.autopilot.position_target(target)

    def _on_attitude_target(self, message, link: UdpLink) -> None:
        target = decode_attitude_target(message.type_mask, tuple(message.q), message.thrust)
        if target is None:
            self.autopilot.invalid_setpoint()
        else:
            self.autopilot.attitude_target(target)

    # ----- parameters --------------------------------------------------------------------
    def _param_value(self, name: str):
        value, kind = self.params.wire(name)
        return mavlink.MAVLink_param_value_message(
            name.encode(), value, kind, len(self.params), self.params.index(name)
        )

    def _on_param_request_list(self, message, link: UdpLink) -> None:
        for name in self.params.names:
            link.send(self._param_value(name))

    def _on_param_request_read(self, message, link: UdpLink) -> None:
        name = _param_name(message.param_id)
        if message.param_index >= 0:
            names = self.params.names
            name = names[message.param_index] if message.param_index < len(names) else None
        if name in self.params:
            link.send(self._param_value(name))

    def _on_param_set(self, message, link: UdpLink) -> None:
        name = _param_name(message.param_id)
        if name not in self.params:
            self.autopilot.say(4, f"Unknown parameter {name}")
            return
        try:
            self.params.set_from_wire(name, message.param_value)
        except ParamError as exc:
            self.autopilot.say(4, str(exc))
        self.broadcast(self._param_value(name))  # the value now in force, as both autopilots do

    def _on_timesync(self, message, link: UdpLink) -> None:
        if message.tc1 == 0:
            now_ns = int(self.autopilot.t_s * 1e9)
            link.send(mavlink.MAVLink_timesync_message(now_ns, message.ts1))


def _as_msg_id(value: float) -> int | None:
    if value is None or not math.isfinite(value) or value < 0 or value != int(value):
        return None
    return int(value)


def _param_name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")
    return raw
