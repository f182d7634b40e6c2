"""Damaged tlogs, made in tmp_path from a known log: the reader counts what it skipped, keeps
every record it can, and never trusts a timestamp its neighbours contradict."""

import random

import numpy as np
import pytest
from conftest import SHARED_LOGS

from qball_gcs.io.logs.logfile import LogError
from qball_gcs.io.logs.tlog import read_tlog

REAL_LOG = SHARED_LOGS / "gridlines_kresge_01.tlog"


@pytest.fixture(params=["synthetic", pytest.param("real", marks=pytest.mark.shared)])
def base(request, synthetic_flight):
    """(bytes, its clean reading, list of (record_start, record_end)) of a clean log."""
    path = synthetic_flight.path
    if request.param == "real":
        if not REAL_LOG.exists():
            pytest.skip(f"{REAL_LOG.name} not in the shared logs")
        path = REAL_LOG
    log = read_tlog(path)
    starts = (log.frames.start - 8).tolist()
    ends = (log.frames.start + log.frames.length).tolist()
    return log.data, log, list(zip(starts, ends, strict=True))


def write(tmp_path, data, name="damaged.tlog"):
    path = tmp_path / name
    path.write_bytes(bytes(data))
    return path


def set_time(data: bytearray, record_start: int, t_us: int) -> None:
    data[record_start : record_start + 8] = (t_us % (1 << 64)).to_bytes(8, "big")


def test_truncated_at_odd_bytes(tmp_path, base):
    data, clean, records = base
    rng = random.Random(7)
    cuts = [records[3][1] + 5, records[len(records) // 2][0] + 8 + 3, len(data) - 1, len(data) - 3]
    cuts += [rng.randrange(records[2][1], len(data)) | 1 for _ in range(6)]
    for cut in cuts:
        complete = sum(1 for _, end in records if end <= cut)
        log = read_tlog(write(tmp_path, data[:cut]))
        assert log.messages == complete, cut
        leftover = cut - max(end for _, end in records if end <= cut)
        assert log.counts.truncated == (1 if leftover else 0)
        assert log.counts.garbage_runs == 0


def test_truncated_inside_the_first_record_is_not_a_log(tmp_path, base):
    data, _, records = base
    for cut in (1, 7, 8, 9, records[0][1] - 1):
        with pytest.raises(LogError, match="not a MAVLink telemetry log"):
            read_tlog(write(tmp_path, data[:cut]))


def test_random_bytes_spliced_between_records(tmp_path, base):
    data, clean, records = base
    rng = random.Random(11)
    boundaries = sorted(rng.sample([start for start, _ in records[1:]], 20))
    out, last, inserted = bytearray(), 0, 0
    for at in boundaries:
        blob = rng.randbytes(rng.randrange(1, 200))
        out += data[last:at] + blob
        inserted += len(blob)
        last = at
    out += data[last:]
    log = read_tlog(write(tmp_path, out))
    assert log.messages == clean.messages
    assert log.stream_counts() == clean.stream_counts()
    assert log.counts.garbage_runs == 20
    assert log.counts.garbage_bytes == inserted
    assert log.clock.rejected == log.clock.absurd == 0
    np.testing.assert_array_equal(log.clock.t_s, clean.clock.t_s)


def test_flipped_payload_byte_is_one_bad_crc(tmp_path, base):
    data, clean, records = base
    damaged = bytearray(data)
    start, end = records[len(records) // 3]
    damaged[end - 3] ^= 0x5A  # the last payload byte (a CRC follows it)
    log = read_tlog(write(tmp_path, damaged))
    assert log.messages == clean.messages - 1
    assert log.counts.bad_crc == 1 and log.counts.garbage_runs == 0


def test_flipped_length_byte_loses_only_that_record(tmp_path, base):
    data, clean, records = base
    for index in (5, len(records) // 2, len(records) - 2):
        damaged = bytearray(data)
        start, _ = records[index]
        damaged[start + 9] ^= 0x24  # payload length in the MAVLink header
        log = read_tlog(write(tmp_path, damaged))
        assert log.messages == clean.messages - 1, index
        assert log.counts.bad_packets >= 1


def test_random_flips_never_lose_more_than_a_few_records_each(tmp_path, base):
    data, clean, records = base
    rng = random.Random(3)
    for trial in range(5):
        damaged = bytearray(data)
        for _ in range(30):
            damaged[rng.randrange(len(damaged))] ^= 1 << rng.randrange(8)
        log = read_tlog(write(tmp_path, damaged, f"flips{trial}.tlog"))
        assert clean.messages - 3 * 30 <= log.messages <= clean.messages
        assert log.counts.bad_packets + log.clock.rejected + log.clock.absurd >= 1


def test_absurd_timestamps_are_counted_and_replaced(tmp_path, base):
    data, clean, records = base
    damaged = bytearray(data)
    picks = [records[i][0] for i in (0, 10, len(records) // 2, len(records) - 1)]
    for start, value in zip(
        picks, (0, -1, 631_152_000_000_000, 7_258_118_400_000_000), strict=True
    ):
        set_time(damaged, start, value)  # 0, all ones, 1990, 2200
    log = read_tlog(write(tmp_path, damaged))
    assert log.messages == clean.messages
    assert log.clock.absurd == 4 and log.clock.rejected == 0
    assert log.clock.duration_s == pytest.approx(clean.clock.duration_s, abs=0.5)


@pytest.mark.parametrize(
    "where, shift_s",
    [
        ("first", 365 * 86400.0),
        ("first", -365 * 86400.0),
        ("middle", -3600.0),
        ("middle", 10 * 365 * 86400.0),
        ("last", 3600.0),
        ("last", -365 * 86400.0),
    ],
)
def test_one_timestamp_off_is_rejected(tmp_path, base, where, shift_s):
    data, clean, records = base
    index = {"first": 0, "middle": len(records) // 2, "last": len(records) - 1}[where]
    damaged = bytearray(data)
    start = records[index][0]
    set_time(damaged, start, int(clean.frames.t_us[index] + shift_s * 1e6))
    log = read_tlog(write(tmp_path, damaged))
    assert log.clock.rejected == 1 and not log.clock.trusted[index]
    assert log.clock.duration_s == pytest.approx(clean.clock.duration_s, abs=0.5)
    assert np.all(np.diff(log.clock.t_s) >= 0)


def test_recording_clock_stepping_back_keeps_going(tmp_path, base):
    data, clean, records = base
    damaged = bytearray(data)
    cut = len(records) // 2
    for i in range(cut, len(records)):
        set_time(damaged, records[i][0], int(clean.frames.t_us[i] - 3600e6))
    log = read_tlog(write(tmp_path, damaged))
    assert log.clock.backwards == 1
    # Up to 3 records each side of the step are out of order with their 5-record medians.
    assert log.clock.rejected <= 6
    assert log.clock.duration_s == pytest.approx(clean.clock.duration_s, abs=1.0)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "empty file"),
        (b"time,roll\n0.0,0.1\n" * 50, "not a MAVLink telemetry log"),
        (bytes(4096), "not a MAVLink telemetry log"),
        (random.Random(5).randbytes(65536), "not a MAVLink telemetry log"),
    ],
    ids=["empty", "text", "zeros", "random"],
)
def test_not_a_tlog(tmp_path, content, message):
    with pytest.raises(LogError, match=message):
        read_tlog(write(tmp_path, content))


def test_missing_path_and_directory(tmp_path):
    with pytest.raises(LogError, match="no such file"):
        read_tlog(tmp_path / "nope.tlog")
    with pytest.raises(LogError, match="is a directory"):
        read_tlog(tmp_path)
