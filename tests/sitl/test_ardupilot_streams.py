"""Which messages qball-sitl's ArduPilot style sends unasked and on request, as a real ArduCopter
4.7 SITL did: only HEARTBEAT (and HOME_POSITION when home is set) until asked; REQUEST_DATA_STREAM
groups and SET_MESSAGE_INTERVAL start the rest. PX4 style streams its set unasked, as before."""

from __future__ import annotations

import pytest
from lockstep_vehicle import LockstepVehicle
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.vehicle.geo import ORIGIN_ALT_M
from sitl.vehicle.modes import Style

ALL, EXTRA1, POSITION = 0, 10, 6
# What REQUEST_DATA_STREAM(all) brings of what ArduCopter sent (its others qball-sitl lacks).
ALL_STREAMS = {"ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "SERVO_OUTPUT_RAW",
               "RAW_IMU", "SYS_STATUS", "GPS_RAW_INT", "EKF_STATUS_REPORT", "VFR_HUD"}  # fmt: skip


def _streams(v: LockstepVehicle, stream_id: int, hz: float, start: int = 1) -> None:
    v.send(mavlink.MAVLink_request_data_stream_message(1, 1, stream_id, int(hz), start))
    v.run(0.5)  # the new rate settles (the first slot is due at once)


def test_only_heartbeat_until_asked(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT)
    assert [m.get_type() for m in v.sent()] == ["HEARTBEAT", "HOME_POSITION"]  # home set at boot
    assert v.rates_hz(4.0) == {"HEARTBEAT": 1.0}


def test_request_data_stream_starts_and_stops_groups(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT)
    _streams(v, ALL, 10)
    rates = v.rates_hz(4.0)
    assert set(rates) == ALL_STREAMS | {"HEARTBEAT"}
    assert all(rates[kind] == pytest.approx(10.0) for kind in ALL_STREAMS)
    _streams(v, ALL, 10, start=0)
    assert v.rates_hz(3.0) == {"HEARTBEAT": 1.0}
    _streams(v, EXTRA1, 4)
    assert v.rates_hz(4.0) == {"HEARTBEAT": 1.0, "ATTITUDE": 4.0}
    _streams(v, POSITION, 200)  # above 50 Hz: 50 Hz
    rates = v.rates_hz(2.0)
    assert rates["LOCAL_POSITION_NED"] == rates["GLOBAL_POSITION_INT"] == pytest.approx(50.0)
    _streams(v, POSITION, 0)  # a rate of 0 stops it too
    assert "LOCAL_POSITION_NED" not in v.rates_hz(2.0)


def test_the_later_of_a_stream_rate_and_a_message_interval_wins(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT)
    _streams(v, ALL, 4)
    assert v.command(511, mavlink.MAVLINK_MSG_ID_ATTITUDE, 20000) == 0
    v.run(0.5)
    rates = v.rates_hz(2.0)
    assert rates["ATTITUDE"] == pytest.approx(50.0) and rates["VFR_HUD"] == pytest.approx(4.0)
    for name in ("EXTENDED_SYS_STATE", "HIGHRES_IMU", "HOME_POSITION"):  # in no group
        assert v.command(511, getattr(mavlink, f"MAVLINK_MSG_ID_{name}"), 1e6) == 0
    _streams(v, EXTRA1, 2)
    rates = v.rates_hz(4.0)
    assert rates["ATTITUDE"] == pytest.approx(2.0)
    assert rates["EXTENDED_SYS_STATE"] == rates["HIGHRES_IMU"] == rates["HOME_POSITION"] == 1.0


def test_positions_only_once_the_estimate_is_there_and_home_when_set(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT, estimator_ready_s=5.0)
    v.run(1.0)
    assert v.rates_hz(2.0) == {"HEARTBEAT": 1.0}  # no EKF or GPS report unasked either
    _streams(v, POSITION, 10)
    assert v.sent("LOCAL_POSITION_NED") == [] and v.sent("GLOBAL_POSITION_INT") == []
    v.run(6.0 - v.sim.t_s)
    assert v.rates_hz(1.0)["LOCAL_POSITION_NED"] == pytest.approx(10.0)
    homes = len(v.sent("HOME_POSITION"))
    assert v.command(176, 1, 4) == 0 and v.command(400, 1) == 0
    v.run(0.5)
    assert len(v.sent("HOME_POSITION")) == homes + 1  # arming sets home again, and says so


def test_raw_imu_and_vfr_hud_at_rest(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT)
    _streams(v, ALL, 10)
    imu, hud = v.latest("RAW_IMU"), v.latest("VFR_HUD")
    # ArduCopter at rest: zacc -1001 mG, gyros 0, id 0; its VFR_HUD: AMSL altitude, throttle 0
    assert imu.zacc == pytest.approx(-1000 * qball.gravity_m_s2 / 9.80665, abs=15)
    assert abs(imu.xacc) < 15 and abs(imu.xgyro) < 20 and imu.id == 0
    assert hud.alt == pytest.approx(ORIGIN_ALT_M, abs=0.05) and hud.throttle == 0
    assert hud.groundspeed < 0.05 and 0 <= hud.heading < 360


def test_px4_style_streams_unasked_and_ignores_data_stream_requests(qball):
    v = LockstepVehicle(qball, Style.PX4)
    expected = {
        "HEARTBEAT": 1.0, "SYS_STATUS": 2.0, "EXTENDED_SYS_STATE": 2.0, "LOCAL_POSITION_NED": 50.0,
        "ATTITUDE": 50.0, "HIGHRES_IMU": 50.0, "SERVO_OUTPUT_RAW": 20.0,
        "GLOBAL_POSITION_INT": 5.0, "HOME_POSITION": 0.2,
    }  # fmt: skip
    assert v.rates_hz(10.0) == pytest.approx(expected)
    _streams(v, ALL, 0, start=0)
    assert v.rates_hz(10.0) == pytest.approx(expected)
