"""With --speedup 20 the telemetry streams keep their rates in simulated time (time_boot_ms),
and SET_MESSAGE_INTERVAL changes them on simulated time too."""

from __future__ import annotations

import statistics

from integration.sitl_runner import sitl_process

LOCAL_POSITION_NED, SERVO_OUTPUT_RAW = 32, 36
CMD_SET_MESSAGE_INTERVAL, CMD_GET_MESSAGE_INTERVAL = 511, 510


def _spacings_ms(messages, kind: str) -> list[int]:
    stamps = [m.time_boot_ms for m in messages if m.get_type() == kind]
    return [b - a for a, b in zip(stamps, stamps[1:], strict=False)]


def _collect(client, wall_s: float) -> list:
    client.received.clear()
    client.poll(wall_s)
    return list(client.received)


def test_rates_hold_in_simulated_time_at_speedup_20(client):
    args = ["--speedup", "20", "--out", f"udpout:127.0.0.1:{client.port}"]
    with sitl_process(args):
        client.connect()
        client.poll(0.2)
        messages = _collect(client, 1.5)
        attitude = _spacings_ms(messages, "ATTITUDE")
        position = _spacings_ms(messages, "LOCAL_POSITION_NED")
        stamps = [m.time_boot_ms for m in messages if m.get_type() == "ATTITUDE"]
        sim_span_s = (stamps[-1] - stamps[0]) / 1000.0
        heartbeats = sum(m.get_type() == "HEARTBEAT" for m in messages)

        ack = client.command(CMD_SET_MESSAGE_INTERVAL, LOCAL_POSITION_NED, 40_000)
        assert ack.result == 0
        assert client.command(CMD_SET_MESSAGE_INTERVAL, SERVO_OUTPUT_RAW, -1).result == 0
        client.poll(0.2)
        assert client.command(CMD_GET_MESSAGE_INTERVAL, LOCAL_POSITION_NED).result == 0
        interval = client.wait_for("MESSAGE_INTERVAL", lambda m: m.message_id == 32)
        after = _collect(client, 1.0)
    assert len(attitude) > 200
    assert statistics.median(attitude) == 20 and statistics.median(position) == 20
    assert sum(s == 20 for s in attitude) >= 0.95 * len(attitude)  # the rest: lost datagrams
    assert abs(heartbeats - sim_span_s) <= 3  # 1 Hz of simulated time (a loaded host drops some)
    assert interval.interval_us == 40_000
    assert statistics.median(_spacings_ms(after, "LOCAL_POSITION_NED")) == 40
    assert not any(m.get_type() == "SERVO_OUTPUT_RAW" for m in after)
