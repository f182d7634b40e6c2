"""qball-sitl's whole vehicle (endpoint, autopilot, rules, plant) on a virtual clock, in process:
a ground station's messages in, every frame the vehicle sends out, no sockets and no waiting."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from qball_gcs.shared.events import EventLog
from sitl.plant.simulation import Simulation
from sitl.vehicle.link import LinkStats
from sitl.vehicle.modes import Style
from sitl.vehicle.server import SitlOptions, SitlServer

GCS_SYSTEM, GCS_COMPONENT = 255, 190
TICK_S = 0.01


class MemoryLink:
    """The vehicle's side of a link: what it sends is parsed back into `sent` (t_s, message)."""

    def __init__(self) -> None:
        self.stats = LinkStats()
        self.inbox: list = []
        self.sent: list = []
        self.now_s = 0.0
        self._mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self._parser = mavlink.MAVLink(None)

    def send(self, message) -> None:
        frame = message.pack(self._mav)
        self.sent.append((self.now_s, self._parser.decode(bytearray(frame))))

    def poll(self) -> list:
        inbox, self.inbox = self.inbox, []
        return inbox

    def count_malformed(self, reason: str) -> None:
        self.stats.malformed += 1

    def close(self) -> None:
        pass


class LockstepVehicle:
    """Send messages as a ground station (system 255), run simulated seconds, read what came."""

    def __init__(self, vehicle_params, style: Style = Style.ARDUPILOT, *, plant=None,
                 estimator_ready_s: float = 0.0, **params):  # fmt: skip
        self.sim = Simulation(vehicle_params, seed=0, plant=plant)
        self.link = MemoryLink()
        self.events: list[dict] = []
        log = EventLog(quiet=True)
        log.subscribe(self.events.append)
        options = SitlOptions(
            style, estimator_ready_s=estimator_ready_s, params=tuple(params.items())
        )
        self.server = SitlServer(self.sim, vehicle_params, [self.link], options, log)
        self.autopilot = self.server.autopilot
        self._gcs = mavlink.MAVLink(None, srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
        self._parser = mavlink.MAVLink(None)
        self.server._tick(0.0)

    # --- in --------------------------------------------------------------------------------
    def send(self, message) -> None:
        frame = message.pack(self._gcs)
        self.link.inbox.append(self._parser.decode(bytearray(frame)))

    def command(self, command: int, *params: float) -> int | None:
        """COMMAND_LONG; its COMMAND_ACK's result (None: no answer). Runs a tick (10 ms) for
        what the vehicle says about it to go out too."""
        p = [*params, *([0.0] * (7 - len(params)))]
        start = len(self.link.sent)
        self.send(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p))
        self.run(TICK_S)
        acks = [m for _, m in self.link.sent[start:] if m.get_type() == "COMMAND_ACK"
                and m.command == command]  # fmt: skip
        return acks[0].result if acks else None

    def target(self, mask: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0),
               frame: int = 1) -> None:  # fmt: skip
        self.send(mavlink.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, frame, mask, *pos, *vel, *acc, 0.0, 0.0))  # fmt: skip

    def heartbeat(self) -> None:
        self.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))

    # --- time ------------------------------------------------------------------------------
    def run(self, seconds: float) -> None:
        """Handle what was sent, then simulate `seconds` (0: just handle it)."""
        end_s = self.sim.t_s + seconds
        while True:
            self.link.now_s = self.sim.t_s
            self.server.endpoint.poll()
            if self.sim.t_s >= end_s - 1e-9:
                return
            t0 = self.sim.t_s
            self.sim.advance(min(self.server._next_event_s(), end_s) - t0)
            self.link.now_s = self.sim.t_s
            self.server._tick(self.sim.t_s - t0)

    # --- out -------------------------------------------------------------------------------
    def sent(self, kind: str | None = None, since_s: float = -math.inf) -> list:
        """What the vehicle sent after simulated time since_s."""
        return [m for t, m in self.link.sent
                if t > since_s and (kind is None or m.get_type() == kind)]  # fmt: skip

    def texts(self, since_s: float = -math.inf) -> list[str]:
        return [m.text for m in self.sent("STATUSTEXT", since_s)]

    def rates_hz(self, seconds: float) -> dict[str, float]:
        """What the vehicle sends over the next `seconds`, per message kind [Hz]."""
        start_s = self.sim.t_s
        self.run(seconds)
        counts: dict[str, int] = {}
        for message in self.sent(since_s=start_s):
            counts[message.get_type()] = counts.get(message.get_type(), 0) + 1
        return {kind: count / seconds for kind, count in counts.items()}

    def latest(self, kind: str):
        found = self.sent(kind)
        return found[-1] if found else None

    def named(self, kind: str) -> list[dict]:
        return [e for e in self.events if e["event"] == kind]
