"""Forwards: more MAVLink links beside the vehicle's, as MAVProxy's `--out` and mavlink-router.

Every frame from the vehicle and every message qball-gcs sends go to each forward as raw bytes
(`get_msgbuf()`: signature, sender ids and sequence kept), so an operator's ground station on a
forward sees the vehicle and qball-gcs as two components; every valid frame from a forward goes
to the vehicle the same way (`Link.relay`) and into the session log, as MAVProxy logs what its
outputs send. Frames from one forward do not go to the others (MAVProxy's `--out` neither).

Each forward has a receiver thread and a sender thread behind a bounded queue: a forward that is
slow, silent, refusing or gone drops its own frames (counted), never the vehicle's link's time.
Bad packets from a forward (bad CRC, garbage) are counted and not relayed.
"""

from __future__ import annotations

import collections
import contextlib
import threading
from dataclasses import dataclass

from qball_gcs.io.link import COMPANION_COMPONENT_ID, DEFAULT_GCS_SYSTEM_ID, open_connection
from qball_gcs.shared.urls import LinkError, LinkUrl

QUEUE_FRAMES = 2000  # per forward: about 4 s of everything at the streams qball-gcs asks for
_RECV_TIMEOUT_S = 0.2


@dataclass
class ForwardStats:
    received: int = 0  # valid frames from the forward, relayed to the vehicle
    sent: int = 0  # frames written to the forward
    dropped: int = 0  # frames for the forward dropped because its queue was full
    bad_packets: int = 0  # malformed frames from the forward, not relayed


class Forward:
    """One forward link: its connection, queue, counters and two threads."""

    def __init__(self, url: LinkUrl, conn):
        self.url = url
        self.stats = ForwardStats()
        self._conn = conn
        self._queue: collections.deque[bytes] = collections.deque()
        self._ready = threading.Condition()
        self._running = False
        self._threads: list[threading.Thread] = []

    def put(self, frame: bytes) -> None:
        """Queue a frame for the forward; never blocks (a full queue drops the oldest)."""
        with self._ready:
            if len(self._queue) >= QUEUE_FRAMES:
                self._queue.popleft()
                self.stats.dropped += 1
            self._queue.append(frame)
            self._ready.notify()

    def start(self, relay) -> None:
        self._running = True
        self._threads = [
            threading.Thread(target=self._send_loop, name=f"forward-tx {self.url}", daemon=True),
            threading.Thread(target=self._receive_loop, args=(relay,),
                             name=f"forward-rx {self.url}", daemon=True),
        ]  # fmt: skip
        for thread in self._threads:
            thread.start()

    def close(self) -> None:
        """Stop, after sending what is queued (the session's last status texts) for up to 2 s."""
        self._running = False
        with self._ready:
            self._ready.notify_all()
        for thread in self._threads:
            thread.join(timeout=2.0)
        with contextlib.suppress(OSError):
            self._conn.close()

    def _send_loop(self) -> None:
        while True:
            with self._ready:
                while self._running and not self._queue:
                    self._ready.wait(0.5)
                if not self._queue:
                    return  # closed, and all sent
                frames = list(self._queue)
                self._queue.clear()
            for frame in frames:
                try:
                    self._conn.write(frame)
                except OSError:
                    continue  # a TCP peer gone (pymavlink reconnects) or nobody listening yet
                self.stats.sent += 1

    def _receive_loop(self, relay) -> None:
        while self._running:
            try:
                message = self._conn.recv_match(blocking=True, timeout=_RECV_TIMEOUT_S)
            except (OSError, ConnectionError):
                message = None  # refused or reset: the forward is silent, the flight goes on
            if message is None:
                continue
            if message.get_type() == "BAD_DATA":
                self.stats.bad_packets += 1
                continue
            self.stats.received += 1
            relay(message)


class Router:
    """The forwards of one session. `Router.open(urls)` opens them all or none (LinkError)."""

    def __init__(self, forwards: list[Forward]):
        self.forwards = forwards

    @classmethod
    def open(cls, urls: list[LinkUrl], vehicle_url: LinkUrl | None = None) -> Router:
        _check_distinct(urls, vehicle_url)
        forwards: list[Forward] = []
        try:
            for url in urls:
                conn = open_connection(url, DEFAULT_GCS_SYSTEM_ID, COMPANION_COMPONENT_ID)
                forwards.append(Forward(url, conn))
        except LinkError as exc:
            for forward in forwards:
                forward.close()
            raise LinkError(f"--forward {exc}") from None
        return cls(forwards)

    def broadcast(self, frame: bytes) -> None:
        """A frame from the vehicle or of qball-gcs's own: to every forward."""
        for forward in self.forwards:
            forward.put(frame)

    def start(self, relay) -> None:
        """Start the threads; relay(message) writes a forward's frame to the vehicle."""
        for forward in self.forwards:
            forward.start(relay)

    def close(self) -> None:
        for forward in self.forwards:
            forward.close()

    def stats(self) -> dict:
        """Totals over the forwards, for the session summary."""
        totals = ForwardStats()
        for forward in self.forwards:
            for name in vars(totals):
                setattr(totals, name, getattr(totals, name) + getattr(forward.stats, name))
        return {f"forward_{name}": value for name, value in vars(totals).items()}


def _check_distinct(urls: list[LinkUrl], vehicle_url: LinkUrl | None) -> None:
    """The same address twice would share one UDP port (SO_REUSEADDR) and split its traffic."""
    seen = {vehicle_url} if vehicle_url is not None else set()
    for url in urls:
        if url in seen:
            what = "the vehicle's link" if url == vehicle_url else "given twice"
            raise LinkError(f"--forward {url}: {what}")
        seen.add(url)
