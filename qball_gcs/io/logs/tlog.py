"""MAVLink telemetry logs (.tlog, the MAVProxy / QGroundControl format): read fast, write live.

Reading never uses pymavlink's file reader (its blocking read at the end of a tlog never returns,
and it decodes every message): the file is scanned once for CRC-valid frames (`mavframes`), the
record timestamps are cleaned (`logclock`), and only the message types a caller asks for are
decoded (`mavdecode`) into ordinary pymavlink message objects.

Writing appends records as they happen, both directions, each record handed to the operating
system at once, so a killed process loses nothing it had written.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qball_gcs.io.logs.logclock import LogClock, clean_times, window_mask
from qball_gcs.io.logs.logfile import LogError, read_log_bytes
from qball_gcs.io.logs.mavdecode import FrameDecoder
from qball_gcs.io.logs.mavframes import (
    MAGIC_V1,
    MAGIC_V2,
    TIMESTAMP_LEN,
    FrameIndex,
    ScanCounts,
    scan_frames,
)

DEFAULT_DIALECT = "ardupilotmega"
# Fewer valid frames than this covering under 1 % of the file: not a tlog, just chance matches.
_MIN_FRAMES_FOR_SPARSE_FILE = 5


@dataclass(frozen=True)
class TlogFile:
    """A scanned tlog: where every valid frame is, the cleaned log clock and what was skipped."""

    path: Path
    data: bytes
    frames: FrameIndex
    clock: LogClock
    dialect: str = DEFAULT_DIALECT

    @property
    def counts(self) -> ScanCounts:
        return self.frames.counts

    @property
    def messages(self) -> int:
        """Frames that passed their CRC (skipped ones are in `counts`)."""
        return len(self.frames.msg_id)

    @property
    def t0_s(self) -> float:
        """Log time of the first record [Unix s]; the origin of time windows."""
        return float(self.clock.t_s[0]) if self.messages else 0.0

    def decoder(self) -> FrameDecoder:
        return FrameDecoder(self.dialect)

    def stream_counts(self, window: np.ndarray | None = None) -> dict[str, int]:
        """Message name -> count (within a boolean record mask if given), most frequent first."""
        ids = self.frames.msg_id if window is None else self.frames.msg_id[window]
        values, counts = np.unique(ids, return_counts=True)
        names = self.decoder()
        by_name = Counter(
            {names.name_of(int(v)): int(c) for v, c in zip(values, counts, strict=True)}
        )
        return dict(by_name.most_common())

    def sender_counts(self, name: str) -> dict[tuple[int, int], int]:
        """(sysid, compid) -> how many messages of this type each sender sent."""
        ids = list(self.decoder().ids_of([name]))
        chosen = np.isin(self.frames.msg_id, ids)
        keys = self.frames.sysid[chosen] * 256 + self.frames.compid[chosen]
        values, counts = np.unique(keys, return_counts=True)
        return {(int(v) // 256, int(v) % 256): int(c) for v, c in zip(values, counts, strict=True)}

    def heartbeat_senders(self) -> dict[tuple[int, int], tuple[int, object]]:
        """(sysid, compid) -> (heartbeats it sent, its first one), senders in order."""
        return {
            sender: (count, next(self.iter_messages(["HEARTBEAT"], sender=sender))[1])
            for sender, count in self.sender_counts("HEARTBEAT").items()
        }

    def window_mask(self, from_s: float | None = None, to_s: float | None = None) -> np.ndarray:
        """Records whose log time, in seconds since the first record, is in [from_s, to_s]."""
        return window_mask(self.clock.t_s, self.t0_s, from_s, to_s)

    def iter_messages(
        self,
        names: Iterable[str],
        window: np.ndarray | None = None,
        sender: tuple[int, int] | None = None,
    ) -> Iterator[tuple[float, object]]:
        """(log time [Unix s], pymavlink message) for the named types only, in file order.

        window: boolean mask over records (see window_mask); sender: (sysid, compid) to keep.
        Each message also carries the log time as `_timestamp`, as pymavlink's reader sets it.
        """
        decoder = self.decoder()
        wanted = np.isin(self.frames.msg_id, list(decoder.ids_of(names)))
        if window is not None:
            wanted &= window
        if sender is not None:
            wanted &= (self.frames.sysid == sender[0]) & (self.frames.compid == sender[1])
        chosen = np.flatnonzero(wanted)
        yield from decode_frames(
            decoder, self.data, self.frames.start[chosen], self.frames.length[chosen],
            self.clock.t_s[chosen],
        )  # fmt: skip


def decode_frames(decoder: FrameDecoder, data: bytes, first, size, t_s):
    """(t_s, message) for the frames at offsets `first` (arrays) of data, stamped `_timestamp`
    as pymavlink's reader stamps them."""
    decode = decoder.decode
    for at, length, t in zip(first.tolist(), size.tolist(), t_s.tolist(), strict=True):
        message = decode(data[at : at + length])
        message._timestamp = t
        yield t, message


def read_tlog(
    path: str | Path,
    dialect: str = DEFAULT_DIALECT,
    progress: Callable[[int, int], None] | None = None,
) -> TlogFile:
    """Scan a tlog. Raises LogError (one line) for a missing, empty or non-tlog file.

    progress(done_bytes, total_bytes) is called now and then during the scan.
    """
    path = Path(path)
    data = read_log_bytes(path)
    total = len(data)
    report = None if progress is None else (lambda done: progress(done, total))
    frames = scan_frames(data, dialect, report)
    found = len(frames.msg_id)
    if found == 0 or (
        found < _MIN_FRAMES_FOR_SPARSE_FILE and frames.valid_bytes < 0.01 * len(data)
    ):
        raise LogError(f"{path}: not a MAVLink telemetry log (no valid MAVLink frames found)")
    return TlogFile(path, data, frames, clean_times(frames.t_us), dialect)


class TlogWriter:
    """Append tlog records as messages go in or out. Use as a context manager, or call close().

    Each record (8-byte big-endian Unix microseconds + the raw frame) goes to the operating system
    in one write, so a killed process loses nothing already written. Timestamps never go backwards
    within one writer, even if the wall clock does. The file is created with its first record, so
    a session that logged nothing leaves no empty file behind.
    """

    def __init__(self, path: str | Path, clock: Callable[[], float] = time.time):
        self.path = Path(path)
        self._clock = clock
        self._fd = -1
        self._closed = False
        self._last_us = 0
        self.records = 0

    def write_frame(self, frame: bytes, t_s: float | None = None) -> None:
        """One raw MAVLink frame (v1 or v2, as sent or received), at t_s [Unix s] or now."""
        if not frame or frame[0] not in (MAGIC_V1, MAGIC_V2):
            raise ValueError("not a MAVLink frame (must start with 0xFE or 0xFD)")
        t_us = round((self._clock() if t_s is None else t_s) * 1e6)
        t_us = max(t_us, self._last_us)
        self._last_us = t_us
        if self._fd < 0:
            if self._closed:
                raise ValueError(f"{self.path}: the writer is closed")
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.write(self._fd, t_us.to_bytes(TIMESTAMP_LEN, "big") + bytes(frame))
        self.records += 1

    def write_message(self, message, t_s: float | None = None) -> None:
        """A pymavlink message that was received or packed for sending (it holds its bytes)."""
        frame = message.get_msgbuf()
        if frame is None:
            raise ValueError(f"{message.get_type()} has no wire bytes yet: pack it before logging")
        self.write_frame(frame, t_s)

    def close(self) -> None:
        self._closed = True
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def discard(self) -> None:
        """Close and delete what was written: a session that never reached a vehicle."""
        self.close()
        self.path.unlink(missing_ok=True)

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["LogError", "TlogFile", "TlogWriter", "read_tlog", "DEFAULT_DIALECT"]
