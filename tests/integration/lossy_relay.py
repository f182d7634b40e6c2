"""A UDP relay with a telemetry radio's faults, both directions, seeded: loss, latency with
jitter (so reordered), duplicates (sitl/channel.py decides each datagram's fate, in wall
time: a radio is real time whatever the simulator's speed-up).

    vehicle --udpout--> relay.vehicle_port | relay --> 127.0.0.1:gcs_port (connect listens)
    and back: replies from connect go to the vehicle's address the relay last heard from.
"""

from __future__ import annotations

import selectors
import socket
import threading
import time

from sitl.channel import ChannelSpec, LossyChannel


class LossyRelay:
    def __init__(self, gcs_port: int, spec: ChannelSpec, seed: int = 0):
        self.spec = spec
        self._gcs = ("127.0.0.1", gcs_port)
        self._vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_side.bind(("127.0.0.1", 0))
        self._gcs_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._gcs_side.bind(("127.0.0.1", 0))
        self.vehicle_port = self._vehicle_side.getsockname()[1]
        self.down = LossyChannel(spec, seed=2 * seed + 1)
        self.up = LossyChannel(spec, seed=2 * seed + 2)
        self._vehicle: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-relay", daemon=True)

    def __enter__(self) -> LossyRelay:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._vehicle_side.close()
        self._gcs_side.close()

    def _run(self) -> None:
        selector = selectors.DefaultSelector()
        selector.register(self._vehicle_side, selectors.EVENT_READ, "down")
        selector.register(self._gcs_side, selectors.EVENT_READ, "up")
        while not self._stop.is_set():
            for key, _ in selector.select(timeout=0.002):
                data, address = key.fileobj.recvfrom(65535)
                if key.data == "down":
                    self._vehicle = address
                    self.down.send(time.monotonic(), data)
                else:
                    self.up.send(time.monotonic(), data)
            now = time.monotonic()
            for data in self.down.due(now):
                self._gcs_side.sendto(data, self._gcs)
            for data in self.up.due(now):
                if self._vehicle is not None:
                    self._vehicle_side.sendto(data, self._vehicle)
        selector.close()
