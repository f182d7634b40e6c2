"""MAVLink links opened from URLs (qball_gcs/shared/urls.py), with every message in both
directions logged as it goes. Malformed packets are counted and skipped; `send` is safe from
several threads.

Who qball-gcs is on the link depends on its role:
- alone, it is the vehicle's ground station: system 255 (ArduCopter's SYSID_MYGCS default, so
  ArduCopter's GCS failsafe covers qball-gcs's death), component 190, a MAV_TYPE_GCS heartbeat;
- beside an operator's ground station on a forward (io/router.py), it becomes a companion of the
  vehicle once the vehicle is heard (`become_companion`): the vehicle's own system id, component
  191 (MAV_COMP_ID_ONBOARD_COMPUTER), a MAV_TYPE_ONBOARD_CONTROLLER heartbeat. Ground stations
  file status texts by system (QGroundControl ignores and warns about a "vehicle" using its own
  id 255), and the operator's GCS, not qball-gcs, is then the one the autopilot's GCS failsafe
  watches.
"""

from __future__ import annotations

import contextlib
import os
import socket
import threading
import time
from dataclasses import dataclass

from qball_gcs.shared.urls import LinkError, LinkUrl, parse_url, to_mavsdk, to_pymavlink

DEFAULT_GCS_SYSTEM_ID = 255
DEFAULT_GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
COMPANION_COMPONENT_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
MAV_TYPE_GCS = 6
MAV_TYPE_ONBOARD_CONTROLLER = 18


@dataclass
class LinkStats:
    received: int = 0
    sent: int = 0
    bad_packets: int = 0
    relayed: int = 0  # frames from forwards written to the vehicle as they came


class Link:
    """A live MAVLink connection (pymavlink underneath), MAVLink 2, ardupilotmega dialect.

    `tap(message, outgoing)` is called for every message received, sent or relayed, e.g. a tlog
    writer. `mirror(frame)` gets the raw bytes of every frame received from the vehicle and of
    every message sent to it (not of relayed ones), e.g. the forwards of io/router.py.
    """

    def __init__(
        self,
        url: LinkUrl,
        *,
        source_system: int = DEFAULT_GCS_SYSTEM_ID,
        source_component: int = DEFAULT_GCS_COMPONENT_ID,
        tap=None,
        mirror=None,
    ):
        self.url = url
        self.stats = LinkStats()
        self._tap = tap
        self._mirror = mirror
        self._send_lock = threading.Lock()
        self._conn = open_connection(url, source_system, source_component)
        self.mav = self._conn.mav  # message constructors: link.mav.heartbeat_encode(...)
        self.heartbeat_type = MAV_TYPE_GCS

    def become_companion(self, vehicle_system_id: int) -> None:
        """From now on speak as a component of the vehicle's own system (see the module text)."""
        with self._send_lock:
            self.mav.srcSystem = vehicle_system_id
            self.mav.srcComponent = COMPANION_COMPONENT_ID
            self.heartbeat_type = MAV_TYPE_ONBOARD_CONTROLLER

    def recv(self, timeout_s: float):
        """The next valid message, or None after timeout_s; bad packets are counted and skipped."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                message = self._conn.recv_match(
                    blocking=True, timeout=max(0.0, deadline - time.monotonic())
                )
            except (OSError, ConnectionError):
                time.sleep(0.05)  # a TCP peer gone or an ICMP refusal: the caller sees silence
                message = None
            if message is None:
                return None
            if message.get_type() == "BAD_DATA":
                self.stats.bad_packets += 1
                if time.monotonic() >= deadline:
                    return None
                continue
            self.stats.received += 1
            if self._tap is not None:
                self._tap(message, False)
            if self._mirror is not None:
                self._mirror(bytes(message.get_msgbuf()))  # as it came: signature, sender kept
            return message

    def send(self, message) -> None:
        """Pack and send a pymavlink message (made with `link.mav.<name>_encode(...)`)."""
        with self._send_lock:
            try:
                self._conn.mav.send(message)
            except OSError:
                return  # nobody listening yet (udpin before the first packet) or link down
            self.stats.sent += 1
            if self._tap is not None:
                self._tap(message, True)
            if self._mirror is not None:
                self._mirror(bytes(message.get_msgbuf()))

    def relay(self, message) -> None:
        """Write a frame another station sent (a forward) to the vehicle unchanged, and log it."""
        with self._send_lock:
            try:
                self._conn.write(message.get_msgbuf())
            except OSError:
                return
            self.stats.relayed += 1
            if self._tap is not None:
                self._tap(message, True)

    @property
    def bad_packets(self) -> int:
        return self.stats.bad_packets

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._conn.close()


def open_connection(url: LinkUrl, source_system: int, source_component: int):
    """A pymavlink connection for `url` (MAVLink 2, ardupilotmega, robust parsing); LinkError
    with the reason when it cannot be opened, or when its host does not resolve."""
    # pymavlink picks MAVLink 1 or 2 from this variable when the dialect is loaded.
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    mavutil.set_dialect("ardupilotmega")
    if url.scheme != "serial":
        _resolve(url)
    try:
        conn = mavutil.mavlink_connection(
            to_pymavlink(url),
            baud=url.baud or 57600,
            source_system=source_system,
            source_component=source_component,
            autoreconnect=url.scheme == "tcp",
            retries=0,
        )
    except (OSError, ConnectionError) as exc:
        raise LinkError(f"{url}: cannot open: {exc.strerror or exc}") from None
    except Exception as exc:  # pymavlink raises plain Exceptions for serial and TCP failures
        raise LinkError(f"{url}: cannot open: {exc}") from None
    conn.mav.robust_parsing = True
    return conn


def _resolve(url: LinkUrl) -> None:
    """pymavlink's udpout swallows a host that does not resolve, on every send: say so now."""
    try:
        socket.getaddrinfo(url.host, url.port, type=socket.SOCK_DGRAM)
    except OSError as exc:
        raise LinkError(f"{url}: cannot resolve {url.host!r}: {exc.strerror or exc}") from None


__all__ = ["Link", "LinkError", "LinkStats", "LinkUrl", "parse_url", "to_mavsdk", "to_pymavlink"]
