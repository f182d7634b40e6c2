"""qball-sitl's ArduPilot style answers commands as a real ArduCopter 4.7 SITL did (probed with
the same MAVLink sequence; the expected values below are what ArduCopter sent)."""

from __future__ import annotations

import pytest
from lockstep_vehicle import LockstepVehicle

from sitl.vehicle.modes import FlightMode, Style

ACCEPTED, DENIED, UNSUPPORTED, FAILED = 0, 2, 3, 4
ARM, DISARM, SET_MODE, TAKEOFF, LAND = 400, 400, 176, 22, 21
GUIDED, LOITER, STABILIZE, RTL = 4, 5, 0, 6


def _flying(qball, altitude_m: float = 1.0) -> LockstepVehicle:
    v = LockstepVehicle(qball, Style.ARDUPILOT)
    assert v.command(SET_MODE, 1, GUIDED) == ACCEPTED
    assert v.command(ARM, 1) == ACCEPTED
    assert v.command(TAKEOFF, 0, 0, 0, 0, 0, 0, altitude_m) == ACCEPTED
    v.run(6.0)
    assert v.sim.sensors().position_ned_m[2] == pytest.approx(-altitude_m, abs=0.1)
    return v


def test_arming_waits_for_a_position_only_in_modes_that_need_one(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT, estimator_ready_s=20.0)
    v.run(2.0)
    assert v.command(ARM, 1) == ACCEPTED  # STABILIZE needs no position (armed at 7 s there)
    assert v.texts()[-1] == "Arming motors"
    t_s = v.sim.t_s
    # armed, it may not switch into a mode that needs one
    assert v.command(SET_MODE, 1, GUIDED) == FAILED
    assert v.texts(t_s) == ["Mode change to GUIDED failed: requires position"]
    assert v.command(SET_MODE, 1, 9) == ACCEPTED  # LAND needs none
    assert v.command(DISARM, 0) == ACCEPTED and v.texts()[-1] == "Disarming motors"
    assert v.command(SET_MODE, 1, GUIDED) == ACCEPTED  # disarmed: any mode
    t_s = v.sim.t_s
    assert v.command(ARM, 1) == FAILED
    assert v.texts(t_s) == ["Arm: Need Position Estimate"]
    v.run(20.0 - v.sim.t_s)
    assert v.command(ARM, 1) == ACCEPTED


def test_refusals_answer_failed_as_arducopter(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT)
    assert v.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0) == FAILED  # disarmed, in STABILIZE
    t_s = v.sim.t_s
    assert v.command(SET_MODE, 1, 99) == FAILED
    assert v.texts(t_s) == ["No such mode 99"]
    assert v.command(SET_MODE, 0, GUIDED) == DENIED  # no custom-mode bit
    assert v.command(512, 9999) == FAILED  # REQUEST_MESSAGE of nothing it has
    assert v.command(511, 9999, 1e6) == DENIED
    assert v.command(511, 230, 1e6) == DENIED  # ESTIMATOR_STATUS is PX4's
    assert v.command(511, 193, 1e6) == ACCEPTED  # EKF_STATUS_REPORT
    assert v.command(39999) == UNSUPPORTED
    assert v.command(SET_MODE, 1, GUIDED) == ACCEPTED and v.command(ARM, 1) == ACCEPTED
    assert v.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 0.0) == FAILED  # not upwards


def test_in_the_air_no_second_takeoff_and_no_disarm(qball):
    v = _flying(qball)
    t_s = v.sim.t_s
    assert v.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == FAILED  # "can't takeoff again"
    assert v.command(DISARM, 0) == FAILED
    assert v.texts(t_s) == [] and v.autopilot.armed
    v.run(2.0)
    assert v.sim.sensors().position_ned_m[2] == pytest.approx(-1.0, abs=0.05)  # stayed


@pytest.mark.parametrize("command, mode", [(20, FlightMode.RTL), (17, FlightMode.POSITION)])
def test_return_to_launch_and_loiter_commands(qball, command, mode):
    v = _flying(qball)
    assert v.command(command) == ACCEPTED
    assert v.autopilot.mode is mode
    disarmed = LockstepVehicle(qball, Style.ARDUPILOT)
    assert disarmed.command(command) == ACCEPTED and disarmed.autopilot.mode is mode
