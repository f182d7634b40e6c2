"""MAVLink links opened from URLs, with every message in both directions logged as it goes.

URLs follow pymavlink and MAVProxy (`scheme://` is accepted too):
    udp:HOST:PORT      listen on HOST:PORT, answer whoever talks (as QGroundControl on 14550)
    udpin:HOST:PORT    the same, explicitly
    udpout:HOST:PORT   send to HOST:PORT
    tcp:HOST:PORT      connect to a TCP server (ArduPilot SITL: tcp:127.0.0.1:5760)
    tcpin:HOST:PORT    accept one TCP client
    /dev/ttyUSB0,57600 or serial:/dev/ttyUSB0:57600   a serial port at a baud rate
`to_mavsdk` translates the same URL into MAVSDK's spelling. Malformed packets are counted and
skipped; `send` is safe from several threads.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from dataclasses import dataclass

DEFAULT_GCS_SYSTEM_ID = 255
DEFAULT_GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
_NET_SCHEMES = ("udp", "udpin", "udpout", "tcp", "tcpin")


class LinkError(Exception):
    """A URL that cannot be parsed or a link that cannot be opened; the message is for the user."""


@dataclass(frozen=True)
class LinkUrl:
    """A parsed link URL: `scheme` is one of udpin, udpout, tcp, tcpin, serial."""

    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"{self.device},{self.baud}"
        return f"{self.scheme}:{self.host}:{self.port}"


def parse_url(text: str) -> LinkUrl:
    """Parse a pymavlink-style link URL; raises LinkError with what is wrong."""
    raw = text.strip()
    if raw.startswith("serial:"):
        device, _, baud = raw.removeprefix("serial:").removeprefix("//").rpartition(":")
        return _serial(text, device, baud)
    if raw.startswith("/") or raw.upper().startswith("COM"):
        device, _, baud = raw.partition(",")
        return _serial(text, device, baud or "57600")
    scheme, sep, rest = raw.replace("://", ":", 1).partition(":")
    if not sep or scheme not in _NET_SCHEMES:
        raise LinkError(
            f"{text!r}: unknown link; expected udp:HOST:PORT, udpin:, udpout:, tcp:, tcpin: "
            "or a serial device such as /dev/ttyUSB0,57600"
        )
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise LinkError(f"{text!r}: expected {scheme}:HOST:PORT")
    port = _number(text, "port", port_text)
    if not 0 < port < 65536:
        raise LinkError(f"{text!r}: port {port} is out of range 1..65535")
    if scheme in ("udpout", "tcp") and host in ("0.0.0.0", "::"):
        raise LinkError(f"{text!r}: {scheme} needs the address of the other end, not {host}")
    return LinkUrl("udpin" if scheme == "udp" else scheme, host=host, port=port)


def _serial(text: str, device: str, baud_text: str) -> LinkUrl:
    if not device:
        raise LinkError(f"{text!r}: expected a serial device, e.g. /dev/ttyUSB0,57600")
    baud = _number(text, "baud rate", baud_text)
    if baud <= 0:
        raise LinkError(f"{text!r}: baud rate must be positive")
    return LinkUrl("serial", device=device, baud=baud)


def _number(text: str, what: str, value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise LinkError(f"{text!r}: {what} {value!r} is not a whole number") from None


def to_pymavlink(url: LinkUrl) -> str:
    return url.device if url.scheme == "serial" else f"{url.scheme}:{url.host}:{url.port}"


def to_mavsdk(url: LinkUrl) -> str:
    """The same link in MAVSDK's URL syntax (udpin://, udpout://, tcpout://, tcpin://, serial://)."""
    if url.scheme == "serial":
        return f"serial://{url.device}:{url.baud}"
    scheme = {"tcp": "tcpout"}.get(url.scheme, url.scheme)
    return f"{scheme}://{url.host}:{url.port}"


@dataclass
class LinkStats:
    received: int = 0
    sent: int = 0
    bad_packets: int = 0


class Link:
    """A live MAVLink connection (pymavlink underneath), MAVLink 2, ardupilotmega dialect.

    `tap(message, outgoing)` is called for every message received or sent, e.g. a tlog writer.
    """

    def __init__(
        self,
        url: LinkUrl,
        *,
        source_system: int = DEFAULT_GCS_SYSTEM_ID,
        source_component: int = DEFAULT_GCS_COMPONENT_ID,
        tap=None,
    ):
        self.url = url
        self.stats = LinkStats()
        self._tap = tap
        self._send_lock = threading.Lock()
        self._conn = _open(url, source_system, source_component)
        self.mav = self._conn.mav  # message constructors: link.mav.heartbeat_encode(...)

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

    @property
    def bad_packets(self) -> int:
        return self.stats.bad_packets

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._conn.close()


def _open(url: LinkUrl, source_system: int, source_component: int):
    # pymavlink picks MAVLink 1 or 2 from this variable when the dialect is loaded.
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    mavutil.set_dialect("ardupilotmega")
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
