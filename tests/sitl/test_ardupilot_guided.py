"""GUIDED as a real ArduCopter 4.7 SITL flew it: a target it cannot use stops the vehicle (0.5 m/s
to 0.04 m/s within 1.5 s there), entering GUIDED holds where the vehicle is, and on the ground no
target flies it (armed in GUIDED with nothing to do, it disarmed after 10.9 s)."""

from __future__ import annotations

import math

import pytest
from lockstep_vehicle import LockstepVehicle

from sitl.vehicle.autopilot import FORCE_MAGIC
from sitl.vehicle.modes import FlightMode, Style

POSITION, VELOCITY, POSITION_AND_ACCEL = 0x0DF8, 0x0DC7, 0x0E38
GUIDED, LAND, RTL = 4, 9, 6


def _flying(qball, style=Style.ARDUPILOT) -> LockstepVehicle:
    v = LockstepVehicle(qball, style)
    if style is Style.ARDUPILOT:
        assert v.command(176, 1, GUIDED) == 0 and v.command(400, 1) == 0
        assert v.command(22, 0, 0, 0, 0, 0, 0, 1.0) == 0
        v.run(6.0)
        return v
    for step in range(140):  # PX4 OFFBOARD: setpoints streaming, before the switch too
        v.target(POSITION, pos=(0.0, 0.0, -1.0))
        v.run(0.05)
        if step == 20:
            assert v.command(400, 1) == 0 and v.command(176, 1, 6, 0) == 0
    return v


def _east_m_s(v: LockstepVehicle) -> float:
    return v.sim.sensors().velocity_ned_m_s[1]


@pytest.mark.parametrize("style, stops", [(Style.ARDUPILOT, True), (Style.PX4, False)])
def test_a_target_it_cannot_use_stops_guided_not_offboard(qball, style, stops):
    v = _flying(qball, style)
    for _ in range(20):
        v.target(VELOCITY, vel=(0.0, 0.5, 0.0))
        v.run(0.1)
    assert _east_m_s(v) == pytest.approx(0.5, abs=0.05)
    v.target(POSITION_AND_ACCEL, pos=(0.0, 0.0, -1.0))  # ArduCopter rejects pos + acc
    for _ in range(15):  # PX4 rejects it too, and keeps flying the last velocity (streamed)
        if style is Style.PX4:
            v.target(VELOCITY, vel=(0.0, 0.5, 0.0))
        v.run(0.1)
    assert (abs(_east_m_s(v)) < 0.1) is stops


def test_entering_guided_holds_where_it_is_not_at_an_old_target(qball):
    v = _flying(qball)
    v.target(POSITION, pos=(2.0, 0.0, -1.0))
    v.run(6.0)
    assert v.command(176, 1, RTL) == 0
    for _ in range(40):  # it climbs, then flies home
        v.run(1.0)
        here = v.sim.sensors().position_ned_m
        if math.dist(here[:2], (2.0, 0.0)) > 1.0:
            break
    assert math.dist(here[:2], (2.0, 0.0)) > 1.0
    assert v.command(176, 1, GUIDED) == 0
    v.run(5.0)
    assert math.dist(v.sim.sensors().position_ned_m, here) < 0.3


@pytest.mark.parametrize("how", ["landed", "forced_disarm"])
def test_on_the_ground_an_old_target_does_not_fly_it_and_it_disarms(qball, how):
    v = _flying(qball)
    v.target(POSITION, pos=(0.0, 0.0, -1.5))  # a target above: the one left over
    v.run(3.0)
    if how == "landed":
        assert v.command(176, 1, LAND) == 0
        v.run(8.0)
        assert v.command(176, 1, GUIDED) == 0
    else:
        assert v.command(400, 0, FORCE_MAGIC) == 0  # still in GUIDED with its target
        v.run(5.0)
    assert v.sim.landed and not v.autopilot.armed and v.autopilot.mode is FlightMode.OFFBOARD
    t_s = v.sim.t_s
    assert v.command(400, 1) == 0
    v.run(9.5)
    assert v.sim.landed and v.autopilot.armed  # not lifted by the old target
    v.run(1.0)
    assert not v.autopilot.armed and v.named("armed")[-1]["reason"] == "auto_disarm"
    assert v.texts(t_s) == ["Arming motors", "Disarming motors"]  # after DISARM_DELAY, 10 s
