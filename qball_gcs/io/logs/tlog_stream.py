"""A tlog read as a stream: any size in bounded memory, for replay.

`read_tlog` (tlog.py) holds the whole file and an index of every frame: fine for a flight, not
for a day of them. Here the file is read a window at a time (`CHUNK_BYTES`), each window scanned
by the same compiled scan (`mavframes_jit.scan_window`, which carries a garbage run or a record
across the window's end), its record times cleaned by `StreamClock` (the same judgement as
`clean_times`), and then it is dropped. Opening makes one pass for what a summary needs (counts,
message types, the senders' heartbeats, the clock); each telemetry iteration is another pass.
Memory is a few windows and their frame indices, whatever the file's size. The frames, their
order, times and counts are those of `read_tlog` (tested); only a log longer than the clock's
first batch has its first and last records judged by that batch's median step.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qball_gcs.io.logs import mavframes_jit as jit
from qball_gcs.io.logs.logclock import StreamClock, window_mask
from qball_gcs.io.logs.logfile import LogError, check_log_path
from qball_gcs.io.logs.mavdecode import FrameDecoder
from qball_gcs.io.logs.mavframes import (
    _MAX_RECORD,
    _MIN_FRAME,
    TIMESTAMP_LEN,
    ScanCounts,
    crc_extra_array,
)
from qball_gcs.io.logs.tlog import decode_frames

DEFAULT_DIALECT = "ardupilotmega"
CHUNK_BYTES = 1 << 20  # a window of the file: 1 MiB
_LOOKAHEAD = 8 * _MAX_RECORD  # past a window's last record start: that record and 4 after it
_NO_TIMES = np.zeros(0)
_MIN_FRAMES_FOR_SPARSE_FILE = 5  # as read_tlog: fewer, covering under 1 %, is chance


@dataclass
class Piece:
    """The valid frames of one window: offsets into the file, ids, senders, cleaned times."""

    base: int  # file offset of data[0]
    data: bytes
    start: np.ndarray  # file offset of each frame's magic byte
    length: np.ndarray
    msg_id: np.ndarray
    sysid: np.ndarray
    compid: np.ndarray
    t_us: np.ndarray  # raw record timestamps
    t_s: np.ndarray | None = None  # cleaned log clock [Unix s]

    def frame(self, i: int) -> bytes:
        first = int(self.start[i]) - self.base
        return self.data[first : first + int(self.length[i])]


@dataclass
class _Totals:
    counters: np.ndarray = field(default_factory=lambda: np.zeros(5, dtype=np.int64))
    bytes: int = 0

    def counts(self) -> ScanCounts:
        names = ("bad_crc", "unknown_id", "truncated", "garbage_runs", "garbage_bytes")
        return ScanCounts(**{n: int(v) for n, v in zip(names, self.counters, strict=True)})


def _windows(
    path: Path, dialect: str, chunk_bytes: int, totals: _Totals,
    progress: Callable[[int], None] | None,
) -> Iterator[Piece]:  # fmt: skip
    """Every window's frames, in file order (times not yet cleaned)."""
    chunk_bytes = max(chunk_bytes, 4 * _LOOKAHEAD)
    extras = crc_extra_array(dialect)
    capacity = chunk_bytes // (TIMESTAMP_LEN + _MIN_FRAME) + 1
    out = np.empty((6, capacity), dtype=np.int64)
    pending = np.zeros(3, dtype=np.int64)
    size = path.stat().st_size
    base = 0
    with path.open("rb") as handle:
        while base < size:
            handle.seek(base)
            data = handle.read(chunk_bytes)
            if not data:
                break
            final = base + len(data) >= size
            buf = np.frombuffer(data, dtype=np.uint8)
            stop = len(data) if final else len(data) - _LOOKAHEAD
            pos, count = jit.scan_window(buf, extras, stop, final, out, totals.counters, pending)
            start, end, msg_id, sysid, compid, t_us = out[:, :count].copy()
            yield Piece(base, data, start + base, end - start, msg_id, sysid, compid, t_us)
            if pending[0]:
                pending[1] -= pos  # the garbage run's start, relative to the next window
            base += pos
            totals.bytes = min(base, size)
            if progress is not None:
                progress(totals.bytes)
            if final:
                break


def _timed(pieces: Iterable[Piece], clock: StreamClock) -> Iterator[Piece]:
    """The pieces with their cleaned times, each as soon as the clock has settled them."""
    waiting: deque[Piece] = deque()
    times: list[np.ndarray] = []
    have = 0

    def ready() -> Iterator[Piece]:
        nonlocal have
        while waiting and have >= len(waiting[0].t_us):
            piece = waiting.popleft()
            joined = np.concatenate(times) if len(times) > 1 else (times or [_NO_TIMES])[0]
            piece.t_s, rest = joined[: len(piece.t_us)], joined[len(piece.t_us) :]
            times[:] = [rest] if len(rest) else []
            have = len(rest)
            yield piece

    for piece in pieces:
        waiting.append(piece)
        settled = clock.push(piece.t_us)
        if len(settled):
            times.append(settled)
            have += len(settled)
        yield from ready()
    settled = clock.finish()
    if len(settled):
        times.append(settled)
        have += len(settled)
    yield from ready()


class TlogStream:
    """A tlog opened for streaming. `open_tlog` makes it (one pass); attributes as a summary
    needs them, for the whole file. Windows (from_s, to_s) are seconds since the first record,
    as `TlogFile.window_mask`."""

    def __init__(self, path: Path, dialect: str, chunk_bytes: int):
        self.path = path
        self.dialect = dialect
        self.chunk_bytes = chunk_bytes
        self.messages = 0
        self.valid_bytes = 0
        self.size = path.stat().st_size
        self.t0_s = 0.0
        self.t_end_s = 0.0
        self.id_counts: Counter[int] = Counter()
        self.counts = ScanCounts()
        self.absurd = self.rejected = self.backwards = 0
        # (sysid, compid) -> [heartbeats, the first one decoded]
        self.heartbeats: dict[tuple[int, int], list] = {}

    def decoder(self) -> FrameDecoder:
        return FrameDecoder(self.dialect)

    def heartbeat_senders(self) -> dict[tuple[int, int], tuple[int, object]]:
        """(sysid, compid) -> (heartbeats it sent, its first one), senders in order."""
        return {sender: tuple(self.heartbeats[sender]) for sender in sorted(self.heartbeats)}

    def pieces(self, progress: Callable[[int], None] | None = None) -> Iterator[Piece]:
        """One pass: every window's frames with cleaned times. Counters land on self."""
        totals, clock = _Totals(), StreamClock()
        yield from _timed(_windows(self.path, self.dialect, self.chunk_bytes, totals, progress),
                          clock)  # fmt: skip
        self.counts = totals.counts()
        self.absurd, self.rejected, self.backwards = clock.absurd, clock.rejected, clock.backwards

    def _open_pass(self, progress) -> None:
        decoder = self.decoder()
        beat_ids = np.array(sorted(decoder.ids_of(["HEARTBEAT"])), dtype=np.int64)
        first = True
        for piece in self.pieces(progress):
            n = len(piece.msg_id)
            if not n:
                continue
            if first:
                self.t0_s, first = float(piece.t_s[0]), False
            self.t_end_s = float(piece.t_s[-1])
            self.messages += n
            self.valid_bytes += int(piece.length.sum()) + TIMESTAMP_LEN * n
            ids, counts = np.unique(piece.msg_id, return_counts=True)
            self.id_counts.update(dict(zip(ids.tolist(), counts.tolist(), strict=True)))
            self._count_heartbeats(piece, beat_ids, decoder)

    def _count_heartbeats(self, piece: Piece, beat_ids: np.ndarray, decoder) -> None:
        rows = np.flatnonzero(np.isin(piece.msg_id, beat_ids))
        if not len(rows):
            return
        keys = piece.sysid[rows] * 256 + piece.compid[rows]
        values, index, counts = np.unique(keys, return_index=True, return_counts=True)
        for key, at, count in zip(values.tolist(), index.tolist(), counts.tolist(), strict=True):
            sender = (key // 256, key % 256)
            if sender in self.heartbeats:
                self.heartbeats[sender][0] += count
            else:
                row = int(rows[at])
                message = decoder.decode(piece.frame(row))
                message._timestamp = float(piece.t_s[row])
                self.heartbeats[sender] = [count, message]

    def in_window(self, piece: Piece, from_s: float | None, to_s: float | None) -> np.ndarray:
        return window_mask(piece.t_s, self.t0_s, from_s, to_s)

    def window_summary(self, from_s: float | None, to_s: float | None):
        """(messages, first time, last time, Counter of ids) of the records in the window."""
        if from_s is None and to_s is None:
            first_last = (self.t0_s, self.t_end_s) if self.messages else (None, None)
            return self.messages, *first_last, Counter(self.id_counts)
        count, ids, first, last = 0, Counter(), None, None
        for piece in self.pieces():
            mask = self.in_window(piece, from_s, to_s)
            chosen = np.flatnonzero(mask)
            if not len(chosen):
                continue
            first = float(piece.t_s[chosen[0]]) if first is None else first
            last = float(piece.t_s[chosen[-1]])
            count += len(chosen)
            values, counts = np.unique(piece.msg_id[chosen], return_counts=True)
            ids.update(dict(zip(values.tolist(), counts.tolist(), strict=True)))
        return count, first, last, ids

    def stream_counts(self, from_s: float | None = None, to_s: float | None = None) -> dict:
        """Message name -> count within the window, most frequent first (as TlogFile's)."""
        return self.named_counts(self.window_summary(from_s, to_s)[3])

    def named_counts(self, id_counts: Counter) -> dict:
        """A Counter of message ids (window_summary's) as name -> count, most frequent first."""
        names = self.decoder()
        by_name = Counter({names.name_of(i): c for i, c in id_counts.items()})
        return dict(by_name.most_common())

    def iter_messages(
        self,
        names: Iterable[str],
        from_s: float | None = None,
        to_s: float | None = None,
        sender: tuple[int, int] | None = None,
    ) -> Iterator[tuple[float, object]]:
        """(log time [Unix s], pymavlink message) for the named types, in file order (a pass)."""
        decoder = self.decoder()
        ids = np.array(sorted(decoder.ids_of(names)), dtype=np.int64)
        for piece in self.pieces():
            wanted = np.isin(piece.msg_id, ids)
            if from_s is not None or to_s is not None:
                wanted &= self.in_window(piece, from_s, to_s)
            if sender is not None:
                wanted &= (piece.sysid == sender[0]) & (piece.compid == sender[1])
            chosen = np.flatnonzero(wanted)
            yield from decode_frames(
                decoder, piece.data, piece.start[chosen] - piece.base, piece.length[chosen],
                piece.t_s[chosen],
            )  # fmt: skip


def open_tlog(
    path: str | Path,
    dialect: str = DEFAULT_DIALECT,
    progress: Callable[[int, int], None] | None = None,
    chunk_bytes: int = CHUNK_BYTES,
) -> TlogStream:
    """Open a tlog for streaming (one pass). Raises LogError as read_tlog does."""
    path = check_log_path(path)
    log = TlogStream(path, dialect, chunk_bytes)
    report = None if progress is None else (lambda done: progress(done, log.size))
    try:
        log._open_pass(report)
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    found = log.messages
    if found == 0 or (found < _MIN_FRAMES_FOR_SPARSE_FILE and log.valid_bytes < 0.01 * log.size):
        raise LogError(f"{path}: not a MAVLink telemetry log (no valid MAVLink frames found)")
    return log


__all__ = ["TlogStream", "open_tlog", "CHUNK_BYTES", "Piece"]
