"""qball-sitl's ArduPilot style on the link as a real ArduCopter 4.7 SITL showed itself: heartbeat
flags and state, EKF flags, AUTOPILOT_VERSION (the expected values are ArduCopter's)."""

from __future__ import annotations

import pytest
from lockstep_vehicle import LockstepVehicle
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.vehicle.modes import Style

GUIDED, STABILIZE, LAND = 4, 0, 9
STANDBY, ACTIVE, CRITICAL = 3, 4, 5


def _heartbeat(v: LockstepVehicle) -> tuple[int, int, int]:
    v.run(1.0)
    beat = v.latest("HEARTBEAT")
    return beat.custom_mode, beat.base_mode, beat.system_status


def test_heartbeat_flags_and_state_through_a_flight(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT, FS_GCS_ENABLE=1)
    assert _heartbeat(v) == (STABILIZE, 81, STANDBY)  # custom, stabilize, manual input
    v.command(176, 1, GUIDED)
    assert _heartbeat(v) == (GUIDED, 89, STANDBY)  # + GUIDED_ENABLED, armed or not
    v.command(400, 1)
    assert _heartbeat(v) == (GUIDED, 217, STANDBY)  # + SAFETY_ARMED; on the ground
    v.command(22, 0, 0, 0, 0, 0, 0, 1.0)
    v.run(5.0)
    assert _heartbeat(v) == (GUIDED, 217, ACTIVE)
    for _ in range(3):  # a ground station heard, then lost: the GCS failsafe
        v.heartbeat()
        v.run(1.0)
    v.run(5.0)
    assert v.named("failsafe")[0]["reason"] == "gcs"
    assert _heartbeat(v)[2] == CRITICAL
    v.heartbeat()
    assert _heartbeat(v)[2] == ACTIVE


def test_ekf_flags_before_and_after_the_estimate(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT, estimator_ready_s=5.0)
    assert v.command(511, mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT, 1e6) == 0
    v.run(3.0)
    assert v.latest("EKF_STATUS_REPORT").flags == 0x0A7  # constant-position mode
    v.run(3.0)
    assert v.latest("EKF_STATUS_REPORT").flags == 0x33F  # horizontal position (rel, abs)


@pytest.mark.parametrize(
    "style, encoding",
    [(Style.ARDUPILOT, 0), (Style.PX4, mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)],
)
def test_autopilot_version_capabilities(qball, style, encoding):
    v = LockstepVehicle(qball, style)
    assert v.command(512, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    version = v.latest("AUTOPILOT_VERSION")
    both = (mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)  # fmt: skip
    assert version.capabilities & both == encoding  # ArduCopter 4.7 sets neither
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert version.uid >> 16 == 0x51424C4C5834  # "QBLLX4": qball-gcs knows qball-sitl by it


@pytest.mark.parametrize("style, at_once", [(Style.ARDUPILOT, True), (Style.PX4, False)])
def test_a_mode_change_is_told_at_once_as_arducopter_does(qball, style, at_once):
    v = LockstepVehicle(qball, style)
    v.run(0.3)  # between two of the 1 Hz heartbeats
    t_s = v.sim.t_s
    number = 9 if style is Style.ARDUPILOT else 4  # LAND; PX4's AUTO (.LOITER)
    assert v.command(176, 1, number, 3) == 0
    told = v.sent("HEARTBEAT", since_s=t_s)
    assert bool(told) is at_once
    if at_once:
        assert told[0].custom_mode == 9
