"""QGroundControl plan files: each item flown, each refusal naming the item, the resolution
against the vehicle's home (not the plan's), and `connect` refusing a bad plan before it
connects."""

import copy
import json
import subprocess
import sys

import pytest

from qball_gcs.config.mission import load_mission, resolve_plan
from qball_gcs.config.qgc_plan import PlanError, parse_plan
from qball_gcs.config.vehicle import ConfigError
from qball_gcs.core.geodesy import GeodeticPoint, geodetic_from_ned

HOME = GeodeticPoint(45.4972, -73.5790, 40.0)


def at(north_m: float, east_m: float, home: GeodeticPoint = HOME) -> tuple[float, float]:
    p = geodetic_from_ned(north_m, east_m, 0.0, home)
    return p.lat_deg, p.lon_deg


def item(command, frame=3, lat_lon=(0.0, 0.0), alt=0.3, p1=0.0, yaw=None, kind="SimpleItem"):
    return {"type": kind, "command": command, "frame": frame, "autoContinue": True,
            "params": [p1, 0, 0, yaw, lat_lon[0], lat_lon[1], alt]}  # fmt: skip


def plan(*items, home=(45.4972, -73.579, 40.0)) -> dict:
    return {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"items": list(items), "plannedHomePosition": list(home)}}  # fmt: skip


def route(data, home: GeodeticPoint = HOME):
    from qball_gcs.config.qgc_plan import resolve_route

    return resolve_route(parse_plan(data), home)


# --- each supported item ----------------------------------------------------------------------


def test_shipped_square_plan():
    mission, config = load_mission("square.plan")
    assert mission.qgc_plan is not None and config.vehicle.thrust_gain_n == 120.0
    assert mission.qgc_plan.warnings == (
        "item 2 (DO_CHANGE_SPEED) skipped: it does not change where the vehicle flies",
    )
    resolved, flown = resolve_plan(mission, HOME)
    assert resolved.altitude_m == pytest.approx(0.3)
    targets = [v for leg in resolved.legs for v in (leg.north_m, leg.east_m, leg.altitude_m)]
    expected = [1.5, 0.0, 0.3, 1.5, 1.5, 0.3, 0.0, 1.5, 0.5, 0.0, 0.0, 0.3]
    assert targets == pytest.approx(expected, abs=1e-3)  # item 5 is AMSL: 40.5 m = 0.5 m up
    assert [leg.label for leg in flown.legs][2] == "item 5 (NAV_WAYPOINT)"
    assert flown.plan_home_offset_m == pytest.approx(0.0, abs=1e-6)  # drawn at qball-sitl's home


@pytest.mark.parametrize("frame, alt, above_home_m", [(3, 2.0, 2.0), (6, 2.0, 2.0),
                                                      (0, 42.5, 2.5), (5, 41.0, 1.0)])  # fmt: skip
def test_takeoff_and_waypoint_in_each_frame(frame, alt, above_home_m):
    flown = route(plan(item(22, frame, at(0, 0), alt), item(16, frame, at(3.0, -4.0), alt)))
    assert flown.takeoff_altitude_m == pytest.approx(above_home_m)
    (leg,) = flown.legs
    assert (leg.north_m, leg.east_m, leg.altitude_m) == pytest.approx((3.0, -4.0, above_home_m),
                                                                      abs=1e-6)  # fmt: skip


def test_without_takeoff_the_first_waypoint_sets_the_climb():
    flown = route(plan(item(16, 3, at(0, 0), 1.2), item(16, 3, at(2, 0), 1.2)))
    assert flown.takeoff_altitude_m == pytest.approx(1.2)
    assert len(flown.legs) == 1  # the first waypoint is over the take-off point: no leg


def test_land_at_a_position_flies_there_first():
    flown = route(plan(item(22, alt=1.0), item(16, lat_lon=at(2, 0), alt=1.0),
                       item(21, lat_lon=at(2, 3), alt=0.0)))  # fmt: skip
    ends = [v for leg in flown.legs for v in (leg.north_m, leg.east_m)]
    assert ends == pytest.approx([2, 0, 2, 3], abs=1e-6)
    assert flown.legs[-1].altitude_m == pytest.approx(1.0)  # at the altitude it flew at


def test_land_without_a_position_lands_where_it_is():
    flown = route(plan(item(22, alt=1.0), item(16, lat_lon=at(2, 0), alt=1.0), item(21)))
    assert len(flown.legs) == 1


def test_return_to_launch_flies_home_at_the_current_altitude():
    flown = route(plan(item(22, alt=1.0), item(16, lat_lon=at(2, 2), alt=1.5), item(20, 2)))
    assert (flown.legs[-1].north_m, flown.legs[-1].east_m, flown.legs[-1].altitude_m) == (
        0.0, 0.0, 1.5)  # fmt: skip
    assert flown.legs[-1].label == "item 3 (NAV_RETURN_TO_LAUNCH)"


def test_waypoint_yaw_is_kept():
    flown = route(plan(item(22, alt=1.0), item(16, lat_lon=at(2, 0), alt=1.0, yaw=90.0)))
    assert flown.legs[0].yaw_deg == 90.0


def test_an_empty_yaw_keeps_the_heading_flown_before():
    """QGC's empty yaw (null) means "keep the heading", not north: no turn back to 0."""
    flown = route(plan(item(22, alt=1.0), item(16, lat_lon=at(2, 0), alt=1.0, yaw=90.0),
                       item(16, lat_lon=at(2, 2), alt=1.0)))  # fmt: skip
    assert [leg.yaw_deg for leg in flown.legs] == [90.0, 90.0]


def test_positions_are_absolute_the_vehicles_home_decides():
    # The vehicle's home is 20 m east of the plan's: the waypoint stays where it is on the map.
    vehicle_home = geodetic_from_ned(0.0, 20.0, -1.0, HOME)
    flown = route(plan(item(22, alt=1.0), item(16, lat_lon=at(5, 0), alt=1.0)), vehicle_home)
    assert flown.plan_home_offset_m == pytest.approx(20.0, abs=1e-3)
    assert (flown.legs[0].north_m, flown.legs[0].east_m) == pytest.approx((5.0, -20.0), abs=1e-3)


# --- refusals: one message naming the item ----------------------------------------------------


@pytest.mark.parametrize(
    "items, message",
    [
        ([item(22), {"type": "ComplexItem", "complexItemType": "survey"}],
         "item 2 (ComplexItem survey): cannot be flown"),
        ([item(22), item(19, p1=10.0)], "item 2 (NAV_LOITER_TIME): qball-gcs cannot fly it"),
        ([item(22), item(177, 2)], "item 2 (DO_JUMP): qball-gcs cannot fly it"),
        ([item(22), item(112, 2)], "item 2 (CONDITION_DELAY): qball-gcs cannot fly it"),
        ([item(22), item(4242, 2)], "item 2 (MAV_CMD 4242): qball-gcs cannot fly it"),
        ([item(22), item(16, 10, at(1, 1))], "item 2 (NAV_WAYPOINT): frame GLOBAL_TERRAIN_ALT"),
        ([item(22), item(16, 1, at(1, 1))], "item 2 (NAV_WAYPOINT): frame LOCAL_NED"),
        ([item(22), item(16, 3, (455000000.0, -735790000.0))], "item 2 (NAV_WAYPOINT): latitude"),
        ([item(22), item(16, 3, at(1, 1), alt=None)], "item 2 (NAV_WAYPOINT): no altitude"),
        ([item(16, 3, at(1, 1)), item(22)], "item 2 (NAV_TAKEOFF): a takeoff must be the first"),
        ([item(22), item(21), item(16, 3, at(1, 1))],
         "item 3 (NAV_WAYPOINT): nothing can follow item 2 (NAV_LAND)"),
        ([item(178, 2)], "no takeoff or waypoint to fly"),
    ],
)  # fmt: skip
def test_refusals_name_the_item(items, message):
    with pytest.raises(PlanError) as caught:
        parse_plan(plan(*items))
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("document, message", [
    ({"fileType": "Fence"}, 'no "fileType": "Plan"'),
    ({"fileType": "Plan", "mission": {}}, 'no "mission" with "items"'),
    ({"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "command": 16}]}},
     "item 1: command and frame must be integers"),
])  # fmt: skip
def test_not_a_plan(document, message):
    with pytest.raises(PlanError, match=message):
        parse_plan(document)


def test_a_plan_for_another_field_is_refused():
    far = geodetic_from_ned(150.0, 0.0, 0.0, HOME)
    data = plan(item(22, alt=1.0), item(16, lat_lon=at(2, 0), alt=1.0),
                home=(far.lat_deg, far.lon_deg, 40.0))  # fmt: skip
    with pytest.raises(PlanError, match="150 m from the vehicle's home .* another field"):
        route(data)


def test_an_amsl_altitude_below_home_is_refused():
    data = plan(item(22, alt=1.0), item(16, 0, at(2, 0), alt=39.0))
    with pytest.raises(PlanError, match=r"item 2 \(NAV_WAYPOINT\): 39 m AMSL with home at 40 m"):
        route(data)


def test_an_altitude_above_the_missions_ceiling_is_refused(tmp_path):
    path = tmp_path / "high.plan"
    path.write_text(json.dumps(plan(item(22, alt=150.0), item(16, lat_lon=at(2, 0), alt=150.0))))
    mission, _ = load_mission(path)
    with pytest.raises(PlanError, match="altitude_m"):
        resolve_plan(mission, HOME)


def test_a_toml_mission_can_fly_a_plan_with_its_own_limits(tmp_path):
    (tmp_path / "route.plan").write_text(
        json.dumps(plan(item(22, alt=0.5), item(16, lat_lon=at(1, 0), alt=0.5)))
    )
    (tmp_path / "m.toml").write_text('plan = "route.plan"\n[limits]\ntheta_max_deg = 5.0\n')
    mission, _ = load_mission(tmp_path / "m.toml")
    resolved, _ = resolve_plan(mission, HOME)
    assert resolved.limits.theta_max_deg == 5.0 and resolved.legs[0].north_m == pytest.approx(1)
    (tmp_path / "both.toml").write_text('plan = "route.plan"\n[[legs]]\nnorth_m = 1\n')
    with pytest.raises(ConfigError, match="not both"):
        load_mission(tmp_path / "both.toml")


def test_bad_plan_file_is_a_config_error(tmp_path):
    path = tmp_path / "broken.plan"
    path.write_text("{ not json")
    with pytest.raises(ConfigError, match="broken.plan: not a QGroundControl plan"):
        load_mission(path)


def test_connect_refuses_an_unflyable_plan_before_connecting(tmp_path):
    data = copy.deepcopy(plan(item(22), item(16, lat_lon=at(1, 0)), item(18, 3, at(1, 0))))
    path = tmp_path / "loiter.plan"
    path.write_text(json.dumps(data))
    result = subprocess.run(
        [sys.executable, "-m", "qball_gcs", "connect", "udp:127.0.0.1:9", "--mission", str(path),
         "--no-log"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert "loiter.plan: item 3 (NAV_LOITER_TURNS): qball-gcs cannot fly it" in lines[0]
