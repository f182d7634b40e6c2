"""Link URLs: pymavlink and MAVProxy spellings parse, MAVSDK ones come out, mistakes are named."""

import pytest

from qball_gcs.io.link import LinkError, LinkUrl, parse_url, to_mavsdk, to_pymavlink


@pytest.mark.parametrize(
    "text, parsed, pymavlink, mavsdk",
    [
        ("udp:127.0.0.1:14550", LinkUrl("udpin", "127.0.0.1", 14550), "udpin:127.0.0.1:14550",
         "udpin://127.0.0.1:14550"),
        ("udpin:0.0.0.0:14540", LinkUrl("udpin", "0.0.0.0", 14540), "udpin:0.0.0.0:14540",
         "udpin://0.0.0.0:14540"),
        ("udpout:10.0.0.2:14550", LinkUrl("udpout", "10.0.0.2", 14550), "udpout:10.0.0.2:14550",
         "udpout://10.0.0.2:14550"),
        ("tcp:127.0.0.1:5760", LinkUrl("tcp", "127.0.0.1", 5760), "tcp:127.0.0.1:5760",
         "tcpout://127.0.0.1:5760"),
        ("tcpin:0.0.0.0:5760", LinkUrl("tcpin", "0.0.0.0", 5760), "tcpin:0.0.0.0:5760",
         "tcpin://0.0.0.0:5760"),
        ("udp://127.0.0.1:14550", LinkUrl("udpin", "127.0.0.1", 14550), "udpin:127.0.0.1:14550",
         "udpin://127.0.0.1:14550"),
        ("/dev/ttyUSB0,57600", LinkUrl("serial", device="/dev/ttyUSB0", baud=57600),
         "/dev/ttyUSB0", "serial:///dev/ttyUSB0:57600"),
        ("serial:/dev/ttyACM0:921600", LinkUrl("serial", device="/dev/ttyACM0", baud=921600),
         "/dev/ttyACM0", "serial:///dev/ttyACM0:921600"),
    ],
)  # fmt: skip
def test_spellings(text, parsed, pymavlink, mavsdk):
    url = parse_url(text)
    assert url == parsed
    assert to_pymavlink(url) == pymavlink
    assert to_mavsdk(url) == mavsdk


@pytest.mark.parametrize(
    "text, words",
    [
        ("bogus:1", "unknown link"),
        ("udp:127.0.0.1", "HOST:PORT"),
        ("udp:127.0.0.1:port", "not a whole number"),
        ("udp:127.0.0.1:70000", "out of range"),
        ("udpout:0.0.0.0:14550", "other end"),
        ("/dev/ttyUSB0,fast", "baud rate"),
        ("", "unknown link"),
    ],
)
def test_mistakes_are_named(text, words):
    with pytest.raises(LinkError, match=words):
        parse_url(text)
