"""A tlog streamed window by window (io/logs/tlog_stream.py) reads as the whole file read at once,
and `qball-gcs replay` of a log of hundreds of MB stays within a fixed memory.

The in-memory reader (read_tlog: scan_frames, clean_times) is the reference: the streamed scan
must find the same frames with the same counts on damaged files whatever the window size, the
streaming clock must give clean_times' times to the bit, and a summary and the telemetry must
be the same. The large log is made in the test by repeating a shared log (tlog_repeat.py).
"""

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import SHARED_LOGS
from tlog_repeat import repeat_tlog

from qball_gcs.io.logs.logclock import StreamClock, clean_times
from qball_gcs.io.logs.mavframes import scan_frames
from qball_gcs.io.logs.tlog import read_tlog
from qball_gcs.io.logs.tlog_stream import _Totals, _windows, open_tlog
from qball_gcs.replay import pipeline as replay

TLOGS = sorted(SHARED_LOGS.glob("*.tlog")) if SHARED_LOGS.is_dir() else []
pytestmark = [
    pytest.mark.shared,
    pytest.mark.skipif(not TLOGS, reason=f"shared logs not found at {SHARED_LOGS}"),
]
SOURCE = SHARED_LOGS / "dronekit_flight.tlog"
PEAK_RSS_LIMIT_MB = 300.0
SMALL_WINDOW = 1 << 14  # bytes: many windows even in a small log


def _damaged(clean: bytes, rng) -> bytes:
    data = bytearray(clean)
    for _ in range(int(rng.integers(1, 25))):
        kind, at = rng.integers(0, 4), int(rng.integers(0, len(data)))
        if kind == 0:  # a garbage run, often longer than a window
            data[at:at] = (
                rng.integers(0, 256, int(rng.integers(1, 40_000))).astype(np.uint8).tobytes()
            )
        elif kind == 1:
            data[at] ^= 1 << int(rng.integers(0, 8))
        elif kind == 2:
            del data[at : at + int(rng.integers(1, 500))]
        else:  # magic bytes that start no record
            data[at:at] = bytes([0xFE, 0xFD]) * int(rng.integers(1, 3000))
    return bytes(data[: int(rng.integers(len(data) // 2, len(data) + 1))])


def test_windows_find_the_frames_of_the_whole_file_scan(tmp_path):
    rng = np.random.default_rng(7)
    clean = (SHARED_LOGS / "gridlines_kresge_01.tlog").read_bytes()
    path = tmp_path / "damaged.tlog"
    for _ in range(12):
        data = _damaged(clean, rng)
        path.write_bytes(data)
        whole = scan_frames(data)
        for window in (SMALL_WINDOW, 20_011, 1 << 20):
            totals = _Totals()
            pieces = list(_windows(path, "ardupilotmega", window, totals, None))
            for name in ("start", "length", "msg_id", "sysid", "compid", "t_us"):
                got = np.concatenate([getattr(p, name) for p in pieces])
                np.testing.assert_array_equal(got, getattr(whole, name), err_msg=name)
            assert totals.counts() == whole.counts


def test_stream_clock_gives_clean_times_to_the_bit():
    rng = np.random.default_rng(1)
    base = read_tlog(SOURCE).frames.t_us
    cases = [base, base[:2], base[:15], np.zeros(100, np.int64)]
    for trial in range(12):  # absurd, far-off and zero stamps, at the ends too
        damaged = base[:20_000].copy()
        at = rng.integers(0, len(damaged), 20)
        damaged[at] = rng.choice([0, -5, 2**62, base[0] - 10**12, base[0] + 10**12], 20)
        if trial % 3 == 0:
            damaged[:50] = 0
        if trial % 4 == 0:
            damaged[-3:] = 0
        cases.append(damaged)
    cases.append(np.concatenate([np.zeros(3000, np.int64), base[:3000]]))
    for t_us in cases:
        reference = clean_times(t_us)
        for head in (30, 500):
            clock, settled, i = StreamClock(head_records=head), [], 0
            while i < len(t_us):
                step = int(rng.integers(0, 300))
                settled.append(clock.push(t_us[i : i + step]))
                i += step
            settled.append(clock.finish())
            np.testing.assert_array_equal(np.concatenate(settled), reference.t_s)
            counters = (clock.absurd, clock.rejected, clock.backwards)
            assert counters == (reference.absurd, reference.rejected, reference.backwards)


@pytest.mark.parametrize("path", TLOGS, ids=lambda p: p.name)
def test_streamed_summary_and_telemetry_equal_the_in_memory_ones(path):
    whole, streamed = read_tlog(path), open_tlog(path, chunk_bytes=SMALL_WINDOW)
    vehicle = replay.tlog_vehicle(whole)
    assert replay.tlog_vehicle(streamed) == vehicle
    for window in ((None, None), (10.0, 60.0)):
        assert replay._stream_summary(streamed, *window, vehicle) == replay._tlog_summary(
            whole, *window, vehicle
        )
    ours = [(t, repr(s)) for t, s in replay.iter_telemetry(streamed, 5.0, None)]
    theirs = [(t, repr(s)) for t, s in replay.iter_telemetry(whole, 5.0, None)]
    assert ours == theirs and ours


def _replay_peak(path) -> tuple[dict, float]:
    """`qball-gcs replay --json` in a fresh process whose only child it is: (summary, peak MB)."""
    probe = (
        "import resource, subprocess, sys\n"
        "done = subprocess.run([sys.executable, '-m', 'qball_gcs', 'replay', sys.argv[1],"
        " '--json'], capture_output=True, text=True)\n"
        "peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024\n"
        "print(done.returncode, peak, done.stderr.strip()[-300:], sep='\\n', file=sys.stderr)\n"
        "print(done.stdout)\n"
    )  # fmt: skip
    done = subprocess.run([sys.executable, "-c", probe, str(path)], capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    code, peak, *why = done.stderr.splitlines()
    assert code == "0", why
    return json.loads(done.stdout), float(peak)


def test_replay_of_a_log_of_hundreds_of_mb_stays_bounded(tmp_path):
    copies = 110  # 2.7 MB each: 300 MB, three million frames a hundred
    big = tmp_path / "day.tlog"
    size = repeat_tlog(SOURCE, big, copies)
    assert size > 250e6
    summary, peak_mb = _replay_peak(big)
    assert peak_mb <= PEAK_RSS_LIMIT_MB, f"peak RSS {peak_mb:.0f} MB for a {size / 1e6:.0f} MB log"
    # The result is that of the old, in-memory way on the same content: one copy and three read
    # whole give what each copy and each join between copies add (the shared log ends inside a
    # record, which a join turns into a garbage run), and each join adds a span of time.
    one, three = _in_memory_summary(SOURCE), _in_memory_summary(tmp_path / "three.tlog", copies=3)

    def scaled(first, third):
        return first + (copies - 1) * (third - first) // 2

    assert summary["messages"] == scaled(one["messages"], three["messages"])
    assert summary["bad_packets"] == scaled(one["bad_packets"], three["bad_packets"])
    for key in ("streams", "skipped"):
        assert summary[key] == {k: scaled(one[key][k], v) for k, v in three[key].items()}, key
    t_us = read_tlog(SOURCE).frames.t_us
    span_s = (int(t_us.max() - t_us.min()) + 1_000_000) * 1e-6  # as repeat_tlog moves copies on
    expected_s = three["duration_s"] + (copies - 3) * span_s
    assert summary["duration_s"] == pytest.approx(expected_s, abs=2e-3)
    assert summary["timestamps"] == three["timestamps"]
    for key in ("format", "autopilot", "vehicle_type", "system_id", "missing", "events"):
        assert summary[key] == three[key], key


def _in_memory_summary(path, copies=None) -> dict:
    """The summary as replay made it before streaming: read_tlog, the whole file in memory."""
    if copies is not None:
        repeat_tlog(SOURCE, path, copies)
    log = read_tlog(path)
    summary = replay._tlog_summary(log, None, None, replay.tlog_vehicle(log))
    summary["missing"] = replay.missing_for_fdd(
        summary["streams"], replay.mav_codec.SOURCES, summary["autopilot"]
    ) + [replay.VEHICLE_PARAMETERS]
    summary["events"] = []
    return summary
