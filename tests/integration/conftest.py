"""Fixtures that run the SITL on loopback: in a thread (white box) or as `qball-sitl`."""

from __future__ import annotations

import threading
from contextlib import contextmanager

import pytest

from integration.mavclient import MavClient
from sitl.events import EventLog
from sitl.faults import FaultSchedule
from sitl.link import UdpLink, parse_link_url
from sitl.modes import Style
from sitl.server import SitlOptions, SitlServer
from sitl.simulation import Simulation


@contextmanager
def running_sitl(vehicle, ports, *, style=Style.PX4, speedup=10.0, key=None, faults=()):
    """Start a SitlServer in a thread sending to 127.0.0.1:<port> for each port; always stop it."""
    Simulation(vehicle).advance(0.001)  # load the compiled kernel before clients connect
    events: list[dict] = []
    log = EventLog()
    log.subscribe(events.append)
    links = [UdpLink(parse_link_url(f"udpout:127.0.0.1:{p}"), 1, 1, key) for p in ports]
    sim = Simulation(vehicle, physics_hz=1000.0, seed=0)
    server = SitlServer(
        sim, vehicle, links, SitlOptions(style, speedup), log, FaultSchedule.of(faults)
    )
    server.events_seen = events
    stop = threading.Event()
    thread = threading.Thread(target=server.run, args=(stop,), daemon=True)
    thread.start()
    try:
        yield server
    finally:
        stop.set()
        thread.join(timeout=10)
        server.close()


@pytest.fixture
def client():
    gcs = MavClient()
    try:
        yield gcs
    finally:
        gcs.close()
