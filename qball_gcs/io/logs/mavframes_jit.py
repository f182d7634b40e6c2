"""The tlog frame scan compiled with numba: the same algorithm as `mavframes._Scanner`, line for
line, so that a summary scan is bound by memory speed rather than by the Python interpreter
(about 20 times faster here, and steady on a loaded machine). Tests hold it to the Python one.

Status codes of a record: OK (valid), CRC (complete, known id, checksum wrong), UNKNOWN (id not
in the dialect), BAD (no magic or undefined header flags), SHORT (runs past the end of the file).
"""

from __future__ import annotations

import numpy as np

from qball_gcs.shared.compiled import compiled

OK, CRC, UNKNOWN, BAD, SHORT = 0, 1, 2, 3, 4
BAD_CRC, UNKNOWN_ID, TRUNCATED, GARBAGE_RUNS, GARBAGE_BYTES = range(5)  # counters indices


@compiled
def _crc_accumulate(buf, start, stop, crc):
    """MAVLink's X.25 (CRC-16/MCRF4XX) over buf[start:stop], continuing from crc."""
    for i in range(start, stop):
        tmp = (np.int64(buf[i]) ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


@compiled
def _crc_byte(value, crc):
    tmp = (np.int64(value) ^ (crc & 0xFF)) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


@compiled
def _frame_at(buf, n, pos, extras):
    """(end, status) of a record starting at pos (8-byte timestamp, then the frame)."""
    m = pos + 8
    if m + 8 > n:
        return 0, SHORT
    magic = buf[m]
    plen = np.int64(buf[m + 1])
    if magic == 0xFE:
        msg_id = np.int64(buf[m + 5])
        crc_at = m + 6 + plen
        end = crc_at + 2
    elif magic == 0xFD:
        if m + 10 > n:
            return 0, SHORT
        incompat = buf[m + 2]
        if incompat & 0xFE:
            return 0, BAD
        msg_id = np.int64(buf[m + 7]) | (np.int64(buf[m + 8]) << 8) | (np.int64(buf[m + 9]) << 16)
        crc_at = m + 10 + plen
        end = crc_at + 2 + (13 if incompat else 0)
    else:
        return 0, BAD
    if end > n:
        return end, SHORT
    if msg_id >= extras.size or extras[msg_id] < 0:
        return end, UNKNOWN
    crc = _crc_byte(extras[msg_id], _crc_accumulate(buf, m + 1, crc_at, 0xFFFF))
    if crc != (np.int64(buf[crc_at]) | (np.int64(buf[crc_at + 1]) << 8)):
        return end, CRC
    return end, OK


@compiled
def _aligned(buf, n, end, extras):
    """A record starts at end: valid, or damaged-but-aligned up to 3 times in a row."""
    for _ in range(4):
        if end == n:
            return True
        following, status = _frame_at(buf, n, end, extras)
        if status == OK:
            return True
        if status != CRC and status != UNKNOWN:
            return False
        end = following
    return False


@compiled
def _resync(buf, n, pos, looked_like_record, extras, counters):
    """The next record start after a bad one at `pos`, the skipped bytes counted: a window that
    is the whole rest of the buffer."""
    return _resync_window(buf, n, pos + 9, pos, looked_like_record, extras, counters, n, True)[0]


@compiled
def scan_chunk(buf, extras, pos, stop, out, count, counters):
    """Scan records beginning before `stop`; returns (next position, frames found so far).

    out: int64 array (6, capacity), one column per valid frame: start, end, msg_id, sysid,
    compid, raw timestamp [us].
    """
    n = buf.size
    while pos < n and pos < stop:
        end, status = _frame_at(buf, n, pos, extras)
        if status == OK:
            _store(buf, pos, end, out, count)
            count += 1
            pos = end
        elif (status == CRC or status == UNKNOWN) and _aligned(buf, n, end, extras):  # noqa: SIM109
            counters[BAD_CRC if status == CRC else UNKNOWN_ID] += 1
            pos = end
        else:
            pos = _resync(buf, n, pos, status != BAD, extras, counters)
    return pos, count


@compiled
def _resync_window(buf, n, search, garbage_from, looked, extras, counters, stop, final):
    """`_resync` within one window of the file: (next record start, garbage still running).

    search: the first magic position to try (a record 8 bytes before it); garbage_from: where the
    skipped bytes began, relative to buf (negative when they began in an earlier window). Not
    final: only records starting before `stop` are judged (they lie whole in buf); reaching it,
    the garbage run goes on in the next window, which resumes at `stop`.
    """
    limit = n if final else stop + 8
    while search < limit:
        byte = buf[search]
        if byte == 0xFE or byte == 0xFD:
            _, status = _frame_at(buf, n, search - 8, extras)
            if status == OK:
                counters[GARBAGE_RUNS] += 1
                counters[GARBAGE_BYTES] += search - 8 - garbage_from
                return search - 8, False
        search += 1
    if not final:
        return search - 8, True
    if looked:
        counters[TRUNCATED] += 1
    else:
        counters[GARBAGE_RUNS] += 1
        counters[GARBAGE_BYTES] += n - garbage_from
    return n, False


@compiled
def scan_window(buf, extras, stop, final, out, counters, pending):
    """`scan_chunk` over one window of a file read piece by piece; returns (next position in
    buf, frames found). Records starting before `stop` are scanned (all of them when final, buf
    then reaching the end of the file); a window must reach far enough past `stop` for a record
    and the few after it that `_aligned` looks at. pending: int64[3], a garbage run carried from
    window to window: active, its start relative to buf, whether it looked like a record.
    """
    n = buf.size
    pos = 0
    count = 0
    if pending[0]:
        pos, still = _resync_window(buf, n, 8, pending[1], pending[2], extras, counters, stop,
                                    final)  # fmt: skip
        if still:
            return pos, count
        pending[0] = 0
    while pos < n and (final or pos < stop):
        end, status = _frame_at(buf, n, pos, extras)
        if status == OK:
            _store(buf, pos, end, out, count)
            count += 1
            pos = end
        elif (status == CRC or status == UNKNOWN) and _aligned(buf, n, end, extras):  # noqa: SIM109
            counters[BAD_CRC if status == CRC else UNKNOWN_ID] += 1
            pos = end
        else:
            looked = status != BAD
            following, still = _resync_window(buf, n, pos + 9, pos, looked, extras, counters,
                                              stop, final)  # fmt: skip
            if still:
                pending[0], pending[1], pending[2] = 1, pos, looked
                return following, count
            pos = following
    return pos, count


@compiled
def _store(buf, pos, end, out, count):
    """One valid record's column of `out` (see scan_chunk)."""
    m = pos + 8
    out[0, count] = m
    out[1, count] = end
    if buf[m] == 0xFE:
        out[2, count] = buf[m + 5]
        out[3, count] = buf[m + 3]
        out[4, count] = buf[m + 4]
    else:
        out[2, count] = (
            np.int64(buf[m + 7]) | (np.int64(buf[m + 8]) << 8) | (np.int64(buf[m + 9]) << 16)
        )
        out[3, count] = buf[m + 5]
        out[4, count] = buf[m + 6]
    stamp = np.int64(0)
    for i in range(8):
        stamp = (stamp << 8) | np.int64(buf[pos + i])
    out[5, count] = stamp
