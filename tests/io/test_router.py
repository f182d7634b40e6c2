"""Forwards on loopback (no vehicle): frames go out raw, valid frames from a forward are relayed
and bad ones counted, a silent or refusing forward costs the sender nothing, and a forward that
cannot be opened is one clear error."""

from __future__ import annotations

import os
import socket
import time

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from qball_gcs.io.router import Router  # noqa: E402
from qball_gcs.shared.urls import LinkError, parse_url  # noqa: E402


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _until(predicate, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return False


class Station:
    """A ground station's socket: sends to the forward, reads what comes back."""

    def __init__(self, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(2.0)
        self.to = ("127.0.0.1", port)
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)

    def send(self, message) -> bytes:
        frame = bytes(message.pack(self.mav))
        self.sock.sendto(frame, self.to)
        return frame


def test_frames_both_ways_and_bad_packets_counted():
    port = _free_port()
    router = Router.open([parse_url(f"udpin:127.0.0.1:{port}")])
    relayed = []
    router.start(relayed.append)
    station = Station(port)
    try:
        beat = station.send(station.mav.heartbeat_encode(6, 8, 0, 0, 4))
        assert _until(lambda: len(relayed) == 1)
        assert bytes(relayed[0].get_msgbuf()) == beat  # unchanged: sender ids, sequence
        bad = bytearray(beat)
        bad[-1] ^= 0xFF  # a wrong CRC
        station.sock.sendto(bytes(bad), station.to)
        station.sock.sendto(b"\x00garbage" * 8, station.to)
        forward = router.forwards[0]
        assert _until(lambda: forward.stats.bad_packets >= 2)
        vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        frame = bytes(vehicle.attitude_encode(1234, 0.1, 0.2, 0.3, 0, 0, 0).pack(vehicle))
        router.broadcast(frame)
        data, _ = station.sock.recvfrom(1024)
        assert data == frame
        assert len(relayed) == 1  # the bad ones went nowhere
        assert router.stats()["forward_received"] == 1 and router.stats()["forward_sent"] == 1
    finally:
        router.close()
        station.sock.close()


def test_a_forward_nobody_listens_to_never_blocks():
    router = Router.open([parse_url(f"udpout:127.0.0.1:{_free_port()}")])
    router.start(lambda message: None)
    try:
        started = time.monotonic()
        for _ in range(5000):  # more than its queue holds: the oldest go, counted
            router.broadcast(b"\xfd" + bytes(40))
        assert time.monotonic() - started < 1.0
        forward = router.forwards[0]
        assert _until(lambda: forward.stats.sent + forward.stats.dropped == 5000)
    finally:
        router.close()


def test_a_forward_that_cannot_be_opened_is_one_clear_error():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        with pytest.raises(LinkError, match=rf"--forward udpin:127.0.0.1:{port}: cannot open"):
            Router.open([parse_url(f"udpout:127.0.0.1:{port}"), parse_url(f"udp:127.0.0.1:{port}")])
    with pytest.raises(LinkError, match="cannot resolve 'no-such-host.invalid'"):
        Router.open([parse_url("udpout:no-such-host.invalid:14550")])
    vehicle = parse_url("udp:127.0.0.1:14550")
    with pytest.raises(LinkError, match="the vehicle's link"):
        Router.open([parse_url("udpin:127.0.0.1:14550")], vehicle)
    with pytest.raises(LinkError, match="given twice"):
        Router.open([parse_url("udpout:127.0.0.1:1"), parse_url("udpout:127.0.0.1:1")])
