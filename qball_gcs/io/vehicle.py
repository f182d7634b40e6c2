"""A connected vehicle: who it is, what it reports, and the commands a ground station sends.

Runs a receiver thread that keeps the latest telemetry (through io/codec.py), the vehicle clock,
heartbeat times (for link-loss detection) and command acknowledgements, and a 1 Hz heartbeat of
qball-gcs's own (a GCS's alone, a companion's beside an operator's GCS: see io/link.py). PX4 and
ArduPilot differences live in io/modes.py and here, nowhere else.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from dataclasses import dataclass

from qball_gcs.core.geodesy import GeodeticPoint
from qball_gcs.core.telemetry import (
    PositionSample,
    VehicleStatusSample,
)
from qball_gcs.io.codec import TelemetryCodec, is_vehicle_heartbeat
from qball_gcs.io.link import Link
from qball_gcs.io.modes import Autopilot, VehicleMode, mode_name, mode_of, set_mode_params
from qball_gcs.io.readiness import Readiness, Verdict
from qball_gcs.io.vehicle_clock import VehicleClock

MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_IN_PROGRESS = 5
MAV_AUTOPILOT_INVALID = 8
MAV_LANDED_STATE_ON_GROUND, MAV_LANDED_STATE_IN_AIR, MAV_LANDED_STATE_TAKEOFF = 1, 2, 3
AUTOPILOT_VERSION_ID = 148
HOME_POSITION_ID = 242
_READINESS_KINDS = frozenset(
    {"ESTIMATOR_STATUS", "EKF_STATUS_REPORT", "SYS_STATUS", "GPS_RAW_INT", "STATUSTEXT",
     "LOCAL_POSITION_NED"}
)  # fmt: skip
_PROGRESS_EVERY_S = 10.0  # a waiting line this often while the reason stays the same
_ARM_RETRY_S = 1.0
QBALL_SITL_UID_PREFIX = 0x51424C4C5834  # "QBLLX4": qball-sitl's AUTOPILOT_VERSION.uid

# What the estimator, the streamer and the mission logic read, at these rates [Hz].
TELEMETRY_RATES_HZ = {
    "LOCAL_POSITION_NED": 50.0,
    "ATTITUDE": 50.0,
    "SERVO_OUTPUT_RAW": 50.0,
    "HIGHRES_IMU": 50.0,
    "EXTENDED_SYS_STATE": 5.0,
    "SYS_STATUS": 2.0,
    "GPS_RAW_INT": 1.0,
    "HOME_POSITION": 0.5,
}
# Why a vehicle is not ready yet: each autopilot names its estimator's health differently.
ESTIMATOR_RATES_HZ = {Autopilot.PX4: {"ESTIMATOR_STATUS": 1.0},
                      Autopilot.ARDUPILOT: {"EKF_STATUS_REPORT": 1.0}}  # fmt: skip


class VehicleError(Exception):
    """The vehicle did not answer or refused; the message is for the user."""


class CommandRefused(VehicleError):
    """A COMMAND_ACK with a result other than accepted / in progress."""

    def __init__(self, message: str, result: int, attempt: int = 0):
        super().__init__(message)
        self.result = result
        self.attempt = attempt  # 0: the first try; more: a resend after no answer came


@dataclass(frozen=True)
class Identity:
    system_id: int
    component_id: int
    autopilot: Autopilot
    vehicle_type: int
    is_qball_sitl: bool = False

    @property
    def name(self) -> str:
        return "qball-sitl" if self.is_qball_sitl else self.autopilot.value


class Vehicle:
    """One vehicle on one link. Start with `Vehicle.connect(link, timeout_s)`."""

    def __init__(self, link: Link, identity: Identity, *, heartbeat_timeout_s: float = 1.5):
        self.link = link
        self.identity = identity
        self.clock = VehicleClock()
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self._codec = TelemetryCodec()
        self._lock = threading.Condition()
        self._latest: dict[type, object] = {}
        self._acks: dict[int, int] = {}
        self._last_heard_wall = time.monotonic()
        self._custom_mode = 0
        self._armed = False
        self._landed_state = 0
        self._home_ned: tuple[float, float, float] | None = None
        self._home_geodetic: GeodeticPoint | None = None
        self.home_updates = 0  # HOME_POSITION messages seen: a new one may move home
        self.readiness = Readiness(expect_estimator=not identity.is_qball_sitl)
        self._listeners = []
        self._running = True
        self._threads = [
            threading.Thread(target=self._receive_loop, name="mavlink-rx", daemon=True),
            threading.Thread(target=self._heartbeat_loop, name="gcs-heartbeat", daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    # --- connection ----------------------------------------------------------------------

    @classmethod
    def connect(cls, link: Link, timeout_s: float = 10.0, *, companion: bool = False) -> Vehicle:
        """Wait for an autopilot's heartbeat (and its AUTOPILOT_VERSION), then start; as a
        companion of the vehicle's system from then on when `companion` (io/link.py)."""
        deadline = time.monotonic() + timeout_s
        heartbeat = None
        while time.monotonic() < deadline:
            _send_heartbeat(link)  # udpout / tcp peers only answer once they hear us
            message = link.recv(0.5)
            if _is_autopilot_heartbeat(message):
                heartbeat = message
                break
        if heartbeat is None:
            raise VehicleError(
                f"no autopilot heartbeat on {link.url} within {timeout_s:g} s: "
                "is the vehicle (or qball-sitl) running and sending to this address?"
            )
        system_id, component_id = heartbeat.get_srcSystem(), heartbeat.get_srcComponent()
        if companion:
            link.become_companion(system_id)
        autopilot = Autopilot.from_heartbeat(heartbeat.autopilot)
        uid = _autopilot_uid(link, system_id, component_id, min(2.0, deadline - time.monotonic()))
        is_sitl = uid is not None and uid >> 16 == QBALL_SITL_UID_PREFIX
        identity = Identity(system_id, component_id, autopilot, heartbeat.type, is_sitl)
        vehicle = cls(link, identity)
        vehicle._on_heartbeat(heartbeat)
        return vehicle

    def close(self) -> None:
        self._running = False
        for thread in self._threads:
            thread.join(timeout=2.0)

    def add_listener(self, callback) -> None:
        """callback(sample) for every telemetry sample, from the receiver thread."""
        self._listeners.append(callback)

    # --- state ---------------------------------------------------------------------------

    @property
    def link_alive(self) -> bool:
        """Heard from the vehicle within heartbeat_timeout_s. Any message counts, not only
        heartbeats: after an outage the link is back with the first position (50 Hz), not a
        second later with the next heartbeat, which may be too late for the vehicle's own
        offboard-loss timer."""
        return time.monotonic() - self._last_heard_wall < self.heartbeat_timeout_s

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> VehicleMode | None:
        return mode_of(self.identity.autopilot, self._custom_mode)

    @property
    def mode_name(self) -> str:
        return mode_name(self.identity.autopilot, self._custom_mode)

    @property
    def on_ground(self) -> bool:
        return self._landed_state == MAV_LANDED_STATE_ON_GROUND

    def latest(self, kind: type):
        """The newest sample of a kind (PositionSample, AttitudeSample, ...), or None."""
        return self._latest.get(kind)

    def position(self) -> PositionSample | None:
        return self._latest.get(PositionSample)

    def wait_for(self, predicate, timeout_s: float, what: str) -> None:
        """Block until predicate() is true (checked on every message), or raise VehicleError."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while not predicate():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise VehicleError(f"timed out after {timeout_s:g} s waiting for {what}")
                self._lock.wait(min(remaining, 0.1))

    # --- commands ------------------------------------------------------------------------

    def command(self, command_id: int, *params: float, timeout_s: float = 1.5, retries: int = 6):
        """COMMAND_LONG with up to 7 params; waits for COMMAND_ACK and raises unless accepted.
        Six tries: over a radio losing 25 % each way a command and its answer both arrive in 56 %
        of tries, so three tries failed an arming or mode change in about 1 flight of 3."""
        values = [*params, *([0.0] * (7 - len(params)))]
        for attempt in range(retries):
            with self._lock:
                self._acks.pop(command_id, None)
            self.link.send(
                self.link.mav.command_long_encode(
                    self.identity.system_id,
                    self.identity.component_id,
                    command_id,
                    attempt,
                    *values,
                )
            )
            deadline = time.monotonic() + timeout_s
            with self._lock:
                while command_id not in self._acks and time.monotonic() < deadline:
                    self._lock.wait(0.05)
                result = self._acks.pop(command_id, None)
            if result in (MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS):
                return
            if result is not None:
                raise CommandRefused(
                    f"command {command_id} refused by the vehicle (result {result})",
                    result,
                    attempt,
                )
        raise VehicleError(f"command {command_id}: no acknowledgement after {retries} tries")

    def request_telemetry(self, rates_hz: dict[str, float] | None = None) -> None:
        """SET_MESSAGE_INTERVAL for each stream; a stream the vehicle refuses is not fatal."""
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        if rates_hz is None:
            rates_hz = {**TELEMETRY_RATES_HZ, **ESTIMATOR_RATES_HZ[self.identity.autopilot]}
        for name, hz in rates_hz.items():
            message_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
            # A refusal is not fatal: an older autopilot streams at its own rates.
            with contextlib.suppress(VehicleError):
                self.command(MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 1e6 / hz, retries=2)

    def set_mode(self, mode: VehicleMode) -> None:
        self.command(MAV_CMD_DO_SET_MODE, *set_mode_params(self.identity.autopilot, mode))
        self.wait_for(lambda: self.mode is mode, 3.0, f"mode {mode.value}")

    def arm(self, retry_until: float | None = None, report=None) -> None:
        """Arm; a "temporarily rejected" refusal (a vehicle still settling its estimator) is
        retried until wall time `retry_until`, report(verdict) told why each time."""
        while True:
            try:
                self.command(MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
                break
            except CommandRefused as exc:
                temporary = exc.result == MAV_RESULT_TEMPORARILY_REJECTED
                if not temporary or retry_until is None or time.monotonic() > retry_until:
                    text = self.readiness.last_text()
                    why = f"arming refused: {exc}" + (f": {text}" if text else "")
                    raise VehicleError(why) from None
                if report is not None:
                    report(self._arm_refusal())
                time.sleep(_ARM_RETRY_S)
        self.wait_for(lambda: self._armed, 3.0, "the vehicle to report armed")

    def _arm_refusal(self) -> Verdict:
        time.sleep(0.2)  # PX4 sends its reason just after the ack
        with self._lock:
            verdict = self.readiness.verdict()
            text = self.readiness.last_text()
        reason = "arming temporarily rejected" + (f" (vehicle says: {text})" if text else "")
        return Verdict(False, reason, verdict.details)

    def ready(self) -> Verdict:
        with self._lock:
            return self.readiness.verdict()

    def wait_ready(self, timeout_s: float, report) -> None:
        """Block until the position estimate is usable (see wait_until_ready)."""
        wait_until_ready(self.ready, timeout_s, report)

    def home_ned(self) -> tuple[float, float, float] | None:
        """HOME_POSITION's local x, y, z [m, NED], the newest the vehicle sent, or None."""
        return self._home_ned

    def home_geodetic(self) -> GeodeticPoint | None:
        """HOME_POSITION's latitude, longitude and AMSL altitude, or None (none sent yet, or
        a vehicle without a global position, which sends 0, 0)."""
        return self._home_geodetic

    def request_home(self) -> None:
        """Ask for HOME_POSITION once (autopilots send it on request; PX4 streams it too)."""
        self.link.send(
            self.link.mav.command_long_encode(
                self.identity.system_id, self.identity.component_id, MAV_CMD_REQUEST_MESSAGE,
                0, HOME_POSITION_ID, 0, 0, 0, 0, 0, 0,
            )
        )  # fmt: skip

    def disarm(self) -> None:
        self.command(MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        self.wait_for(lambda: not self._armed, 3.0, "the vehicle to report disarmed")

    def takeoff(self, altitude_m: float) -> None:
        """ArduPilot GUIDED: climb to altitude_m above home (param7). ArduCopter refuses a
        NAV_TAKEOFF once it has left the ground ("can't takeoff again"), so a resend after a
        lost answer is refused while the first is flown: taking off or in the air, that is
        success."""
        nan = math.nan if self.identity.autopilot is Autopilot.PX4 else 0.0
        try:
            self.command(MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, nan, nan, nan, altitude_m)
        except CommandRefused as exc:
            flying = (MAV_LANDED_STATE_IN_AIR, MAV_LANDED_STATE_TAKEOFF)
            with self._lock:
                if exc.attempt == 0 or self._landed_state not in flying:
                    raise

    # --- receiving -----------------------------------------------------------------------

    def _receive_loop(self) -> None:
        while self._running:
            message = self.link.recv(0.2)
            if message is None:
                continue
            if message.get_srcSystem() != self.identity.system_id:
                continue
            self._last_heard_wall = time.monotonic()
            with self._lock:
                self._dispatch(message)
                self._lock.notify_all()

    def _dispatch(self, message) -> None:
        kind = message.get_type()
        if kind == "HEARTBEAT":
            if message.get_srcComponent() == self.identity.component_id:
                self._on_heartbeat(message)
            return
        if kind == "COMMAND_ACK":
            if self._ack_is_ours(message):
                self._acks[message.command] = message.result
            return
        if kind == "EXTENDED_SYS_STATE":
            self._landed_state = message.landed_state
            return
        if kind in _READINESS_KINDS:
            self.readiness.observe(message)
        if kind == "HOME_POSITION":
            self._home_ned = (float(message.x), float(message.y), float(message.z))
            self._home_geodetic = _geodetic(message)
            self.home_updates += 1
            return
        sample = self._codec.decode(message)
        if sample is None or isinstance(sample, VehicleStatusSample):
            return
        self.clock.observe(sample.t_vehicle_s)  # every timed sample (status was returned above)
        self._latest[type(sample)] = sample
        for listener in self._listeners:
            listener(sample)

    def _ack_is_ours(self, message) -> bool:
        """An acknowledgement of our command, not of one the operator's GCS sent through a
        forward (MAVLink 2 acks name whom they answer; 0 is anyone, as in MAVLink 1)."""
        me = self.link.mav
        target_system = getattr(message, "target_system", 0)
        target_component = getattr(message, "target_component", 0)
        return target_system in (0, me.srcSystem) and target_component in (0, me.srcComponent)

    def _on_heartbeat(self, message) -> None:
        status = self._codec.decode(message)  # arming state: fault diagnosis reads it too
        if status is not None:
            for listener in self._listeners:
                listener(status)
        self._custom_mode = message.custom_mode
        self._armed = bool(message.base_mode & 128)

    def _heartbeat_loop(self) -> None:
        while self._running:
            _send_heartbeat(self.link)
            for _ in range(10):
                if not self._running:
                    return
                time.sleep(0.1)


def _is_autopilot_heartbeat(message) -> bool:
    return (
        message is not None
        and message.get_type() == "HEARTBEAT"
        and is_vehicle_heartbeat(message)
        and Autopilot.from_heartbeat(message.autopilot) is not None
    )


def _geodetic(home_position) -> GeodeticPoint | None:
    lat, lon = home_position.latitude, home_position.longitude
    if lat == 0 and lon == 0:
        return None
    return GeodeticPoint(lat * 1e-7, lon * 1e-7, home_position.altitude * 1e-3)


def _send_heartbeat(link: Link) -> None:
    link.send(link.mav.heartbeat_encode(link.heartbeat_type, MAV_AUTOPILOT_INVALID, 0, 0, 4))


def _autopilot_uid(link: Link, system_id: int, component_id: int, timeout_s: float) -> int | None:
    """Ask for AUTOPILOT_VERSION once and return its uid, or None if it does not come."""
    link.send(
        link.mav.command_long_encode(
            system_id,
            component_id,
            MAV_CMD_REQUEST_MESSAGE,
            0,
            AUTOPILOT_VERSION_ID,
            0,
            0,
            0,
            0,
            0,
            0,
        )
    )
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        message = link.recv(max(0.0, deadline - time.monotonic()))
        if message is not None and message.get_type() == "AUTOPILOT_VERSION":
            return message.uid
    return None


def wait_until_ready(ready, timeout_s: float, report) -> None:
    """Poll ready() -> Verdict until it says ready; report(verdict) when the reason changes and
    every _PROGRESS_EVERY_S while it stays; VehicleError with the reason on timeout. Shared by
    both backends (pymavlink here, MAVSDK in mavsdk_backend.py)."""
    start = time.monotonic()
    last_reason, last_report = None, -math.inf
    while True:
        verdict = ready()
        now = time.monotonic()
        if verdict.ready:
            if last_reason is not None:
                report(verdict)
            return
        if verdict.reason != last_reason or now - last_report >= _PROGRESS_EVERY_S:
            report(verdict)
            last_reason, last_report = verdict.reason, now
        if now - start > timeout_s:
            raise VehicleError(
                f"vehicle not ready after {timeout_s:g} s: {verdict.reason} "
                "(--ready-timeout waits longer)"
            )
        time.sleep(0.1)
