"""A telemetry radio's faults as a model: loss, latency with jitter, duplicates, for one direction.

What a 433/915 MHz telemetry radio does to MAVLink between a vehicle and a ground station:
packets are lost (a few to tens of per cent), arrive late by a latency that varies from packet
to packet (so they can overtake each other: reordered), and now and then twice. `LossyChannel`
decides each packet's fate from its own seeded generator, so a lockstep flight
(`sitl.fly_mission(channel=...)`) and a UDP relay (tests/integration/lossy_relay.py) with the
same spec and seed behave alike.

Latency is drawn uniformly in [latency_s - jitter_s, latency_s + jitter_s] (never below 0),
for each copy of a packet apart.
"""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass


@dataclass(frozen=True)
class ChannelSpec:
    """One direction of the link: the share lost and duplicated, latency and its jitter [s]."""

    loss: float = 0.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    duplicate: float = 0.0

    def __post_init__(self):
        if not (0.0 <= self.loss < 1.0 and 0.0 <= self.duplicate < 1.0):
            raise ValueError(f"loss and duplicate must be in [0, 1): {self}")
        if self.latency_s < 0.0 or self.jitter_s < 0.0:
            raise ValueError(f"latency and jitter must be >= 0: {self}")


class LossyChannel:
    """Packets in at their send time, out at their arrival time: `send(t_s, packet)`, then
    `due(t_s)` for those that have arrived by `t_s`, in arrival order."""

    def __init__(self, spec: ChannelSpec, seed: int = 0):
        self.spec = spec
        self._random = random.Random(seed)
        self._queue: list[tuple[float, int, object]] = []
        self._seq = 0
        self.sent = self.lost = self.duplicated = 0

    def send(self, t_s: float, packet) -> None:
        spec, rnd = self.spec, self._random
        self.sent += 1
        if rnd.random() < spec.loss:
            self.lost += 1
            return
        copies = 1
        if rnd.random() < spec.duplicate:
            self.duplicated += 1
            copies = 2
        for _ in range(copies):
            delay_s = spec.latency_s + spec.jitter_s * (2.0 * rnd.random() - 1.0)
            self._seq += 1
            heapq.heappush(self._queue, (t_s + max(0.0, delay_s), self._seq, packet))

    def due(self, t_s: float) -> list:
        """Packets that have arrived by `t_s`, oldest arrival first."""
        out = []
        queue = self._queue
        while queue and queue[0][0] <= t_s:
            out.append(heapq.heappop(queue)[2])
        return out
