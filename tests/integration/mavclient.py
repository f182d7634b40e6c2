"""A minimal pymavlink ground station on a loopback UDP socket, for driving the SITL in tests."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink


class MavClient:
    """Listens on 127.0.0.1:<port> (the SITL sends there) and replies to whoever sent to it."""

    def __init__(self, signing_key: bytes | None = None, system_id: int = 255):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)  # fast streams
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.peer = None
        self.mav = mavlink.MAVLink(self, srcSystem=system_id, srcComponent=190)
        self.mav.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        self.received: list = []
        self._pending: list = []

    def write(self, frame: bytes) -> None:
        self.sock.sendto(frame, self.peer)

    def send(self, message) -> None:
        self.mav.send(message)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.peer)

    def poll(self, duration_s: float = 0.0) -> list:
        out = []
        deadline = time.monotonic() + duration_s
        while True:
            try:
                data, source = self.sock.recvfrom(65535)
            except TimeoutError:
                if time.monotonic() >= deadline:
                    break
                continue
            self.peer = source
            for message in self.mav.parse_buffer(data) or []:
                if not isinstance(message, mavlink.MAVLink_bad_data):
                    out.append(message)
            if time.monotonic() >= deadline:
                break
        self.received.extend(out)
        return out

    def wait_for(self, kind: str, condition=lambda m: True, timeout_s: float = 10.0):
        """The first matching message after those already examined by earlier waits."""
        deadline = time.monotonic() + timeout_s
        while True:
            while self._pending:
                message = self._pending.pop(0)
                if message.get_type() == kind and condition(message):
                    return message
            if time.monotonic() >= deadline:
                raise TimeoutError(f"no {kind} matching within {timeout_s} s")
            self._pending.extend(self.poll(0.02))

    def flush(self) -> None:
        """Forget what arrived so far: the next wait_for sees only newer messages."""
        self.poll(0.0)
        self._pending.clear()

    def connect(self, timeout_s: float = 10.0):
        heartbeat = self.wait_for("HEARTBEAT", timeout_s=timeout_s)
        self.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        return heartbeat

    def command(self, command: int, *params: float, timeout_s: float = 2.0, attempts: int = 3):
        """COMMAND_LONG, resent (confirmation + 1) if no ACK comes, as ground stations do."""
        p = list(params) + [0.0] * (7 - len(params))
        for confirmation in range(attempts):
            self.send(mavlink.MAVLink_command_long_message(1, 1, command, confirmation, *p))
            try:
                return self.wait_for("COMMAND_ACK", lambda m: m.command == command, timeout_s)
            except TimeoutError:
                continue
        raise TimeoutError(f"no COMMAND_ACK for {command} after {attempts} attempts")

    def close(self) -> None:
        self.sock.close()


POSITION_ONLY_MASK = 0x0DF8  # ignore velocity, acceleration, yaw rate (ArduPilot's usual)


class SetpointStreamer:
    """Sends a position setpoint every `period_s` of wall time from a thread, like a companion.

    `last_sent_sim_s` records the vehicle's simulated time at the last send (white box)."""

    def __init__(self, client: MavClient, server, position_ned_m, period_s: float = 0.04):
        import threading

        self.client, self.server = client, server
        self.position_ned_m = position_ned_m
        self.period_s = period_s
        self.last_sent_sim_s = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _send(self) -> None:
        n, e, d = self.position_ned_m
        self.client.send(
            mavlink.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, 1, POSITION_ONLY_MASK, n, e, d, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )
        self.last_sent_sim_s = self.server.sim.t_s

    def _run(self) -> None:
        while not self._stop.is_set():
            self._send()
            self._stop.wait(self.period_s)

    def __enter__(self):
        self._send()
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def __exit__(self, *exc):
        self.stop()
