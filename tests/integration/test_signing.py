"""With a signing key the vehicle ignores (and counts) unsigned or wrongly signed commands,
obeys signed ones, and signs what it sends."""

from __future__ import annotations

import hashlib
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from integration.sitl_runner import running_sitl

KEY = hashlib.sha256(b"qball test passphrase").digest()  # MAVProxy's key derivation


def _enable_signing(client, key: bytes) -> None:
    client.mav.signing.secret_key = key
    client.mav.signing.sign_outgoing = True
    client.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)


def test_unsigned_arm_refused_signed_arm_accepted(qball, client):
    with running_sitl(qball, [client.port], speedup=4.0, key=KEY) as server:
        client.connect()
        with pytest.raises(TimeoutError):
            client.command(400, 1.0, timeout_s=1.0, attempts=1)
        assert not server.autopilot.armed
        unsigned = server.stats().unsigned_rejected
        assert unsigned >= 2  # the heartbeat and the arm command

        _enable_signing(client, hashlib.sha256(b"wrong passphrase").digest())
        with pytest.raises(TimeoutError):
            client.command(400, 1.0, timeout_s=1.0, attempts=1)
        assert not server.autopilot.armed
        assert server.stats().unsigned_rejected > unsigned

        _enable_signing(client, KEY)
        ack = client.command(400, 1.0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert server.autopilot.armed
        heartbeat = client.wait_for("HEARTBEAT")
        assert heartbeat._signed  # verified against KEY by the client's parser
