"""Every recorded tlog in the shared folder, read by our scanner and by pymavlink's own reader.

pymavlink (mavutil + recv_match, non-blocking) is the independent oracle: the same frames, in the
same order, with the same contents, and the same number of CRC failures (its BAD_DATA).
"""

import os
from collections import Counter

import pytest
from conftest import SHARED_LOGS

from qball_gcs.io.logs.mavdecode import FrameDecoder
from qball_gcs.io.logs.mavframes import crc_extra_table, scan_frames_reference
from qball_gcs.io.logs.tlog import read_tlog

TLOGS = sorted(SHARED_LOGS.glob("*.tlog")) if SHARED_LOGS.is_dir() else []
pytestmark = [
    pytest.mark.shared,
    pytest.mark.skipif(not TLOGS, reason=f"shared logs not found at {SHARED_LOGS}"),
]


def pymavlink_messages(path):
    """All messages pymavlink reads from a tlog, BAD_DATA included, with its timestamps."""
    os.environ["MAVLINK20"] = "1"  # needed by pymavlink to decode ids above 255
    from pymavlink import mavutil

    connection = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    messages = []
    while (message := connection.recv_match(blocking=False)) is not None:
        messages.append(message)
    connection.close()
    return messages


@pytest.fixture(scope="module", params=TLOGS, ids=lambda p: p.name)
def both(request):
    return read_tlog(request.param), pymavlink_messages(request.param)


def test_same_frames_in_the_same_order_as_pymavlink(both):
    ours, theirs = both
    good = [m for m in theirs if m.get_type() != "BAD_DATA"]
    assert ours.messages == len(good)
    frames = [
        bytes(ours.data[s : s + n])
        for s, n in zip(ours.frames.start.tolist(), ours.frames.length.tolist(), strict=True)
    ]
    assert frames == [bytes(m.get_msgbuf()) for m in good]


def test_bad_packets_match_pymavlink_bad_data(both):
    ours, theirs = both
    bad = sum(1 for m in theirs if m.get_type() == "BAD_DATA")
    assert ours.counts.bad_crc == bad
    assert ours.counts.garbage_runs == 0 and ours.counts.unknown_id == 0


def test_stream_counts_match_pymavlink(both):
    ours, theirs = both
    expected = Counter(m.get_type() for m in theirs if m.get_type() != "BAD_DATA")
    assert ours.stream_counts() == dict(expected)


def test_decoded_messages_and_times_equal_pymavlink(both):
    ours, theirs = both
    good = [m for m in theirs if m.get_type() != "BAD_DATA"]
    names = set(ours.stream_counts())
    decoded = list(ours.iter_messages(names))
    assert len(decoded) == len(good)
    for (t_s, mine), ref in zip(decoded, good, strict=True):
        assert mine.get_type() == ref.get_type()
        assert repr(mine.to_dict()) == repr(ref.to_dict())  # repr: NaN fields compare equal
        assert mine.get_srcSystem() == ref.get_srcSystem()
        assert mine.get_seq() == ref.get_seq()
        assert t_s == pytest.approx(ref._timestamp, abs=1e-6)


def test_clean_logs_have_trusted_clocks(both):
    ours, theirs = both
    assert ours.clock.absurd == ours.clock.rejected == ours.clock.backwards == 0
    assert ours.clock.duration_s == pytest.approx(theirs[-1]._timestamp - theirs[0]._timestamp)


def test_dronekit_log_counts_as_documented():
    path = SHARED_LOGS / "dronekit_flight.tlog"
    if not path.exists():
        pytest.skip("dronekit_flight.tlog not in the shared logs")
    log = read_tlog(path)
    # The shared README: 76,791 messages of which 1,314 fail CRC (message 142, old definition).
    assert log.messages + log.counts.bad_crc == 76_791
    assert log.counts.bad_crc == 1_314
    assert log.counts.truncated == 1  # the file ends 19 bytes into a record


def test_decoder_equals_pymavlink_decode_on_every_type():
    from pymavlink.dialects.v20 import ardupilotmega

    reference = ardupilotmega.MAVLink(None)
    decoder = FrameDecoder()
    for path in TLOGS:
        log = read_tlog(path)
        seen = set()
        for start, length, msg_id in zip(
            log.frames.start.tolist(),
            log.frames.length.tolist(),
            log.frames.msg_id.tolist(),
            strict=True,
        ):
            if msg_id in seen:
                continue
            seen.add(msg_id)
            frame = log.data[start : start + length]
            mine, ref = decoder.decode(frame), reference.decode(bytearray(frame))
            assert repr(mine.to_dict()) == repr(ref.to_dict())
            assert mine._header.__dict__ == ref._header.__dict__
            assert mine._payload == ref._payload and mine._crc == ref._crc


def test_compiled_scan_equals_the_pure_python_reference(both):
    ours, _ = both
    reference = scan_frames_reference(ours.data, crc_extra_table())
    for field in ("start", "length", "msg_id", "sysid", "compid", "t_us"):
        assert (getattr(reference, field) == getattr(ours.frames, field)).all(), field
    assert reference.counts == ours.counts
