"""STATUSTEXT chunking and NAMED_VALUE_FLOAT for the operator's GCS, read back by pymavlink's
own parser (an independent decoder) from the bytes a link would send."""

from __future__ import annotations

import os

import numpy as np

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from qball_gcs.core.ukf_values import Estimate  # noqa: E402
from qball_gcs.io.operator import (  # noqa: E402
    MAX_TEXT_BYTES,
    TEXT_BYTES,
    NamedValueStream,
    StatusTexts,
    text_chunks,
)


class WireLink:
    """A link that packs what is sent, as Link does, and parses it back."""

    def __init__(self):
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=191)
        self.mav.robust_parsing = True
        self._reader = mavlink.MAVLink(None)
        self.received = []

    def send(self, message):
        frame = message.pack(self.mav)
        self.received += self._reader.parse_buffer(frame) or []


def test_a_short_line_is_one_message():
    assert text_chunks("QB landed", 7) == [(0, 0, b"QB landed")]
    exact = "x" * TEXT_BYTES
    assert text_chunks(exact, 7) == [(0, 0, exact.encode())]


def test_a_long_line_is_chunked_and_ends_with_a_short_chunk():
    text = "y" * (2 * TEXT_BYTES)  # a multiple of 50: an empty chunk must end it
    chunks = text_chunks(text, 9)
    assert [(i, s, len(t)) for i, s, t in chunks] == [(9, 0, 50), (9, 1, 50), (9, 2, 0)]
    chunks = text_chunks("z" * 120, 3)
    assert b"".join(t for _, _, t in chunks) == b"z" * 120
    assert [len(t) for _, _, t in chunks] == [50, 50, 20]


def test_a_very_long_line_is_cut_and_non_ascii_replaced():
    chunks = text_chunks("é" + "w" * 1000, 1)
    data = b"".join(t for _, _, t in chunks)
    assert len(data) == MAX_TEXT_BYTES and data.startswith(b"?w") and data.endswith(b"...")


def test_status_texts_on_the_wire():
    link = WireLink()
    texts = StatusTexts(link)
    texts.say(2, "QB rotor 2 fault detected")
    texts.say(5, "QB " + "r" * 60)
    first, *long_line = link.received
    assert (first.severity, first.text, first.id) == (2, "QB rotor 2 fault detected", 0)
    assert [m.chunk_seq for m in long_line] == [0, 1]
    assert len({m.id for m in long_line}) == 1 and long_line[0].id != 0
    assert "".join(m.text for m in long_line) == "QB " + "r" * 60


def test_named_values_each_estimate_once_with_its_vehicle_time():
    link = WireLink()
    estimate = Estimate(
        t_s=31.5561, state=np.zeros(16), loss=np.array([0.0, 0.4, 0.01, -0.02]),
        loss_sigma=np.array([0.01, 0.02, 0.03, 0.04]),
    )  # fmt: skip
    current = [None]
    stream = NamedValueStream(link, lambda: current[0])
    assert not stream.send_newest()  # diagnosis not running: nothing
    current[0] = estimate
    assert stream.send_newest()
    assert not stream.send_newest()  # the same estimate is not sent twice
    values = {m.name: m.value for m in link.received}
    assert list(values) == ["w1", "w1_sd", "w2", "w2_sd", "w3", "w3_sd", "w4", "w4_sd"]
    assert values["w2"] == np.float32(0.4) and values["w4_sd"] == np.float32(0.04)
    assert {m.time_boot_ms for m in link.received} == {31556}
    assert all(len(name) <= 10 for name in values)
