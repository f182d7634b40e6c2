"""The take-off phase: on the ground, climbing to a target, airborne; alone, then as the vehicle
lives it (the MAV_LANDED_STATE it reports follows it)."""

from __future__ import annotations

import pytest
from lockstep_vehicle import LockstepVehicle

from sitl.vehicle.modes import FlightMode, Style
from sitl.vehicle.takeoff import REACHED_M, Takeoff, TakeoffPhase


def test_phase_follows_the_ground_unless_climbing():
    takeoff = Takeoff()
    assert takeoff.on_ground and takeoff.target_down_m is None
    takeoff.begin(-1.0)
    takeoff.observe(landed=True)  # still on its skids: a climb stays a climb
    assert takeoff.climbing and not takeoff.on_ground
    assert takeoff.reached(-0.5) is None
    assert takeoff.reached(-1.0 + REACHED_M * 0.9) == -1.0
    assert takeoff.phase is TakeoffPhase.AIRBORNE and takeoff.target_down_m is None
    takeoff.observe(landed=True)
    assert takeoff.on_ground
    takeoff.observe(landed=False)  # lifted by offboard setpoints: no climb phase
    assert takeoff.phase is TakeoffPhase.AIRBORNE


@pytest.mark.parametrize("landed, phase", [(True, TakeoffPhase.ON_GROUND),
                                           (False, TakeoffPhase.AIRBORNE)])  # fmt: skip
def test_an_ended_climb_settles_on_the_ground_or_in_the_air(landed, phase):
    takeoff = Takeoff()
    takeoff.begin(-2.0)
    takeoff.end(landed)
    assert takeoff.phase is phase and takeoff.target_down_m is None
    takeoff.end(not landed)  # not climbing: nothing to end
    assert takeoff.phase is phase


def test_guided_takeoff_as_the_vehicle_reports_it(qball):
    v = LockstepVehicle(qball, Style.ARDUPILOT)
    assert v.command(176, 1, 4) == 0 and v.command(400, 1) == 0
    states = [v.autopilot.landed_state()]
    assert v.command(22, 0, 0, 0, 0, 0, 0, 1.0) == 0
    assert v.autopilot.takeoff.climbing
    for _ in range(80):
        v.run(0.1)
        state = v.autopilot.landed_state()
        if not states or states[-1] != state:
            states.append(state)
    assert states == [1, 3, 2]  # on the ground, taking off, in the air (as ArduCopter 4.7)
    assert v.autopilot.takeoff.phase is TakeoffPhase.AIRBORNE
    assert v.sim.sensors().position_ned_m[2] == pytest.approx(-1.0, abs=0.05)
    assert v.autopilot.mode is FlightMode.OFFBOARD  # GUIDED holds the take-off point
