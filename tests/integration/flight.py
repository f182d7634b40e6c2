"""Shared flight steps for loopback tests (white box: reads the server's simulation)."""

from __future__ import annotations

import time

from integration.mavclient import MavClient, SetpointStreamer

CMD_ARM, CMD_SET_MODE = 400, 176
PX4_OFFBOARD = (1.0, 6.0, 0.0)  # DO_SET_MODE params: custom bit, main 6, sub 0


def wait_until(predicate, timeout_s: float, what: str, client: MavClient | None = None) -> None:
    """Poll `predicate` (draining the client's socket meanwhile) until true or timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        if client is not None:
            client.poll(0.02)
        else:
            time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def px4_offboard_hover(client: MavClient, server, position_ned_m) -> SetpointStreamer:
    """Arm, stream setpoints, switch to OFFBOARD and wait until within 0.1 m of the setpoint.
    Returns the running streamer (stop it to cut the companion off)."""
    client.connect()
    assert client.command(CMD_ARM, 1.0).result == 0
    streamer = SetpointStreamer(client, server, position_ned_m).__enter__()
    assert client.command(CMD_SET_MODE, *PX4_OFFBOARD).result == 0

    def arrived():
        p = server.sim.sensors().position_ned_m
        return sum((a - b) ** 2 for a, b in zip(p, position_ned_m, strict=True)) ** 0.5 < 0.1

    wait_until(arrived, 30.0, "arrival at the setpoint", client)
    return streamer
