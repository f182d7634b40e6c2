"""The shipped QGroundControl plan flown in lockstep (sitl.fly_mission): resolved against the
simulated vehicle's geodetic home, as `connect` does with HOME_POSITION, and flown to the end."""

from __future__ import annotations

import math

import pytest

from qball_gcs.config.mission import load_mission, resolve_plan
from qball_gcs.flight.machine import Outcome
from sitl import fly_mission
from sitl.flight import HOME
from sitl.vehicle.geo import geodetic_e7_mm


def test_square_plan_flies_to_its_waypoints():
    mission, config = load_mission("square.plan")
    result = fly_mission(mission, config, seed=2)  # resolved against the lockstep home
    _, route = resolve_plan(mission, HOME)
    assert result.outcome is Outcome.COMPLETE, result.reason
    assert len(result.legs) == 4
    for leg in result.legs:
        assert leg.error_m < 0.01
    # Each target back through the simulator's GLOBAL_POSITION_INT conversion (the inverse of
    # the one that resolved the plan): it returns to the plan's latitude and longitude to
    # millimetres. The tangent plane itself is checked against ECEF in tests/core/test_geodesy.py.
    plan_items = {item.label: item for item in mission.qgc_plan.items}
    for leg in route.legs:
        lat_e7, lon_e7, alt_mm = geodetic_e7_mm(leg.north_m, leg.east_m, -leg.altitude_m)
        lat, lon = plan_items[leg.label].position
        north_err_m = (lat_e7 * 1e-7 - lat) * math.pi / 180 * 6.37e6
        east_err_m = (lon_e7 * 1e-7 - lon) * math.pi / 180 * 6.37e6 * math.cos(math.radians(lat))
        assert math.hypot(north_err_m, east_err_m) < 0.02
    assert result.named("landed")
    assert result.legs[2].settling_time_s == pytest.approx(5.46, abs=0.05)  # climbs 0.2 m too
