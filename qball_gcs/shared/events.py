"""What happens, for people (readable lines) and programs (JSON lines): qball-gcs's session
events and qball-sitl's vehicle events alike.

A session's event (`emit`) carries `event`, `t_s` (wall seconds since the session started) and
`t_vehicle_s` (the vehicle's clock, or null before the vehicle is heard); a simulated vehicle's
(`emit_at`) carries `event` and `t_s`, its own simulated time. Events also go, as JSON lines and
flushed at once, to an events file when one is given, and to any subscribed listener. A reader
that goes away (a closed pipe) stops the printing, never the flight.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

HISTORY_EVENTS = 2000


def _plain(value):
    if isinstance(value, float):
        return round(value, 4)
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


class EventLog:
    """stream defaults to stdout; quiet prints nothing (the file and listeners still get all)."""

    def __init__(
        self, *, json_lines: bool = False, stream=None, file: Path | None = None,
        quiet: bool = False,
    ):  # fmt: skip
        self.json_lines = json_lines
        self.stream = None if quiet else (stream if stream is not None else sys.stdout)
        self._path = file  # opened with the first event: a session with none leaves no file
        self._file = None
        self._t0 = time.monotonic()
        self._vehicle_clock = None
        self._lock = threading.Lock()
        self._listeners: list[Callable[[dict], None]] = []
        # The latest events, for a caller's summary; the events file holds them all.
        self.history: deque[dict] = deque(maxlen=HISTORY_EVENTS)

    def subscribe(self, listener: Callable[[dict], None]) -> None:
        """listener(record) for every event from now on, in the emitting thread."""
        self._listeners.append(listener)

    def attach_clock(self, vehicle_clock) -> None:
        self._vehicle_clock = vehicle_clock

    def emit(self, event: str, **fields) -> dict:
        """A session's event, stamped with wall time since the start and the vehicle's clock."""
        t_vehicle = self._vehicle_clock.now() if self._vehicle_clock is not None else None
        record = {
            "event": event,
            "t_s": round(time.monotonic() - self._t0, 3),
            "t_vehicle_s": None if t_vehicle is None else round(t_vehicle, 3),
        }
        record.update({key: _plain(value) for key, value in fields.items()})
        return self._write(record)

    def emit_at(self, event: str, t_s: float, **fields) -> dict:
        """An event at a time the caller keeps (a simulator's seconds), stamped with it alone."""
        record = {"event": event, "t_s": round(t_s, 6)}
        record.update({key: _plain(value) for key, value in fields.items()})
        return self._write(record)

    def _write(self, record: dict) -> dict:
        line = json.dumps(record)
        with self._lock:
            self.history.append(record)
            for listener in self._listeners:
                listener(record)
            if self._path is not None and self._file is None:
                self._file = self._path.open("a", encoding="utf-8")
            if self._file is not None:
                self._file.write(line + "\n")
                self._file.flush()
            if self.stream is not None:
                self._print(line if self.json_lines else readable(record))
        return record

    def _print(self, text: str) -> None:
        try:
            self.stream.write(text + "\n")
            self.stream.flush()
        except (BrokenPipeError, ValueError):  # the reader went away: keep flying, unprinted
            self.stream = None

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


def readable(record: dict) -> str:
    clock = record.get("t_vehicle_s")
    stamp = f"[{record['t_s']:8.2f} s" + (
        f" | vehicle {clock:8.2f} s]" if clock is not None else "]"
    )
    details = ", ".join(
        f"{key}={value}"
        for key, value in record.items()
        if key not in ("event", "t_s", "t_vehicle_s")
    )
    return f"{stamp} {record['event']}" + (f": {details}" if details else "")
