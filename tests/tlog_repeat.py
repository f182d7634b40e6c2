"""A long tlog made from a short one: its records `copies` times over, time running on.

Each copy's record timestamps are moved on by the source's span plus a second, so the log clock
runs forward across the joins (a plain `cat` of copies would step back at each join, which the
clock would count as damage). Bytes between records (garbage) are copied as they are.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qball_gcs.io.logs.mavframes import TIMESTAMP_LEN
from qball_gcs.io.logs.tlog import read_tlog


def repeat_tlog(source: Path, out: Path, copies: int) -> int:
    """Write `out`; returns its size in bytes."""
    log = read_tlog(source)
    data = np.frombuffer(log.data, dtype=np.uint8).copy()
    t_us = log.frames.t_us
    span_us = int(t_us.max() - t_us.min()) + 1_000_000
    where = (log.frames.start - TIMESTAMP_LEN)[:, None] + np.arange(TIMESTAMP_LEN)
    with out.open("wb") as handle:
        for k in range(copies):
            stamps = (t_us + k * span_us).astype(">i8")
            data[where] = stamps.view(np.uint8).reshape(-1, TIMESTAMP_LEN)
            handle.write(data.tobytes())
    return out.stat().st_size
