"""qball-sitl's ArduCopter GCS failsafe (FS_GCS_ENABLE, FS_GCS_TIMEOUT, SYSID_MYGCS) and its RTL,
on a virtual clock: the timing alone, then the autopilot and the plant in lockstep."""

from __future__ import annotations

import math

import pytest

from qball_gcs.shared.events import EventLog
from sitl.plant.simulation import Simulation
from sitl.vehicle.ardupilot_rules import ArduCopterRules
from sitl.vehicle.autopilot import Readings, SimulatedAutopilot
from sitl.vehicle.gcs_failsafe import GcsFailsafe, GcsLink, response
from sitl.vehicle.mavconst import CMD_COMPONENT_ARM_DISARM, CMD_NAV_TAKEOFF
from sitl.vehicle.modes import FlightMode, Style
from sitl.vehicle.params import ParamTable
from sitl.vehicle.rtl import return_down_m
from sitl.vehicle.setpoints import PositionTarget

TICK_S = 0.01


def _params(**values) -> ParamTable:
    params = ParamTable(Style.ARDUPILOT)
    for name, value in values.items():
        params.set(name, value)
    return params


# --- the timing -------------------------------------------------------------------------------


def test_documented_defaults():
    params = ParamTable(Style.ARDUPILOT)
    assert params.get("FS_GCS_ENABLE") == 0 and params.get("FS_GCS_TIMEOUT") == 5.0
    assert params.get("SYSID_MYGCS") == 255 and params.get("RTL_ALT") == 1500
    assert "FS_GCS_ENABLE" not in ParamTable(Style.PX4)  # PX4 style: its offboard loss instead


def test_lost_after_the_timeout_and_restored_by_the_next_heartbeat():
    fs = GcsFailsafe(_params(FS_GCS_ENABLE=1))
    assert fs.check(100.0) is None  # never heard: never lost (ArduCopter: last_seen == 0)
    fs.heard(255, 10.0)
    assert fs.check(15.0) is None  # exactly the timeout: not yet
    assert fs.check(15.01) is GcsLink.LOST
    assert fs.check(20.0) is None  # once per loss
    fs.heard(255, 21.0)
    assert fs.check(21.0) is GcsLink.RESTORED
    assert fs.check(25.0) is None and fs.check(26.02) is GcsLink.LOST


def test_only_its_gcs_system_counts_whatever_the_component():
    fs = GcsFailsafe(_params(FS_GCS_ENABLE=1, FS_GCS_TIMEOUT=2.0))
    fs.heard(255, 0.0)  # a GCS (component 190) or a companion (191): the system is what counts
    fs.heard(1, 1.9)  # another vehicle, or a second ground station: not SYSID_MYGCS
    fs.heard(254, 1.9)
    assert fs.check(2.1) is GcsLink.LOST
    changed = GcsFailsafe(_params(FS_GCS_ENABLE=5, SYSID_MYGCS=254))
    changed.heard(255, 0.0)
    assert changed.check(10.0) is None and changed.action == "LAND"


def test_disabled_never_fires():
    fs = GcsFailsafe(_params())
    fs.heard(255, 0.0)
    assert fs.check(1000.0) is None and fs.action is None


@pytest.mark.parametrize("value, action", [(1, "RTL"), (2, "RTL"), (3, "RTL"), (4, "LAND"),
                                           (5, "LAND"), (6, "RTL"), (7, "BRAKE")])  # fmt: skip
def test_actions_as_arducopter_falls_back(value, action):
    assert GcsFailsafe(_params(FS_GCS_ENABLE=value)).action == action


@pytest.mark.parametrize(
    "options, state, expected",
    [
        (16, {"armed": False}, ("GCS Failsafe", "none")),
        (16, {"landed": True}, ("GCS Failsafe - Disarming", "DISARM")),
        (16, {}, ("GCS Failsafe", "RTL")),  # GUIDED, flying: the action
        (16, {"pilot_mode": True}, ("GCS Failsafe - Continuing Pilot Control", "none")),
        (0, {"pilot_mode": True}, ("GCS Failsafe", "RTL")),
        (16, {"landing": True}, ("GCS Failsafe", "RTL")),  # ArduCopter's default: even landing
        (24, {"landing": True}, ("GCS Failsafe - Continuing Landing", "LAND")),
    ],
)  # fmt: skip
def test_response_in_arducopters_order(options, state, expected):
    flags = {"armed": True, "landed": False, "landing": False, "pilot_mode": False, **state}
    assert response("RTL", options, **flags) == expected


def test_rtl_altitude_and_its_cone():
    params = _params()  # RTL_ALT 15 m, cone slope 3, at least 2.5 m of climb near home
    assert return_down_m(params, (1.5, 0.0, -0.3), (0.0, 0.0, 0.0)) == pytest.approx(-4.5)
    assert return_down_m(params, (0.2, 0.0, -0.3), (0.0, 0.0, 0.0)) == pytest.approx(-2.8)
    assert return_down_m(params, (100.0, 0.0, -0.3), (0.0, 0.0, 0.0)) == pytest.approx(-15.0)
    assert return_down_m(params, (100.0, 0.0, -20.0), (0.0, 0.0, 0.0)) == pytest.approx(-20.0)
    params.set("RTL_CONE_SLOPE", 0.0)
    assert return_down_m(params, (1.5, 0.0, -0.3), (0.0, 0.0, -1.0)) == pytest.approx(-16.0)


# --- the autopilot on a virtual clock ---------------------------------------------------------


class Vehicle:
    """The autopilot and the plant in lockstep; a ground station heard every `gcs_every_s`."""

    def __init__(self, qball, gcs_until_s: float = math.inf, **params):
        self.sim = Simulation(qball, seed=0)
        self.log: list[dict] = []
        events = EventLog(quiet=True)
        events.subscribe(self.log.append)
        table = _params(**params)
        self.ap = SimulatedAutopilot(self.sim, qball, ArduCopterRules(table), table, events)
        self.texts: list[str] = []
        self.gcs_until_s = gcs_until_s
        self._next_heartbeat_s = 0.0
        self.step(0.0)

    def step(self, duration_s: float) -> None:
        for _ in range(max(1, round(duration_s / TICK_S))):
            if self.sim.t_s >= self._next_heartbeat_s and self.sim.t_s < self.gcs_until_s:
                self.ap.heard_from_gcs(255)
                self._next_heartbeat_s += 1.0
            self.sim.advance(TICK_S)
            r = self.sim.sensors()
            self.ap.update(Readings(*(tuple(float(v) for v in x) for x in (
                r.position_ned_m, r.velocity_ned_m_s, r.attitude_rpy_rad))), TICK_S)  # fmt: skip
            self.texts += [text for _, text in self.ap.statustexts]
            self.ap.statustexts.clear()

    def fly_guided_to(self, target_ned) -> None:
        assert self.ap.request_mode(FlightMode.OFFBOARD) == 0  # GUIDED
        assert self.ap.command(CMD_COMPONENT_ARM_DISARM, (1.0, 0, 0, 0, 0, 0, 0)) == 0
        assert self.ap.command(CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, -target_ned[2])) == 0
        self.step(4.0)
        self.ap.position_target(PositionTarget(target_ned, None, None, 0.0))
        self.step(5.0)

    def named(self, kind: str) -> list[dict]:
        return [e for e in self.log if e["event"] == kind]


def test_guided_flight_loses_its_gcs_returns_home_and_lands(qball):
    v = Vehicle(qball, FS_GCS_ENABLE=1)
    v.fly_guided_to((1.5, 0.0, -0.3))
    assert math.dist(v.sim.sensors().position_ned_m, (1.5, 0.0, -0.3)) < 0.05
    v.gcs_until_s = v.sim.t_s  # the companion is killed: its heartbeats stop here
    last_heartbeat_s = math.floor(v.sim.t_s - 1e-9)
    v.step(7.0)
    (failsafe,) = v.named("failsafe")
    assert failsafe["reason"] == "gcs" and failsafe["action"] == "RTL"
    assert 5.0 < failsafe["t_s"] - last_heartbeat_s <= 5.0 + 2 * TICK_S
    assert "GCS Failsafe" in v.texts and v.ap.mode is FlightMode.RTL
    peak_up_m = 0.0
    while v.ap.armed and v.sim.t_s < 120.0:
        v.step(0.5)
        peak_up_m = max(peak_up_m, -v.sim.sensors().position_ned_m[2])
    assert not v.ap.armed and v.sim.landed
    assert peak_up_m == pytest.approx(4.5, abs=0.3)  # the cone: 3 x 1.5 m from home
    north, east, _ = v.sim.sensors().position_ned_m
    assert math.hypot(north, east) < 0.15  # home
    assert v.named("armed")[-1]["reason"] == "landed"


def test_heartbeats_back_clear_it_and_the_mode_stays(qball):
    v = Vehicle(qball, FS_GCS_ENABLE=5)  # Land
    v.fly_guided_to((0.0, 1.0, -0.5))
    v.gcs_until_s = v.sim.t_s
    v.step(6.5)
    assert v.ap.mode is FlightMode.LAND and v.named("failsafe")[0]["action"] == "LAND"
    v.gcs_until_s, v._next_heartbeat_s = math.inf, v.sim.t_s
    v.step(0.5)
    assert "GCS Failsafe Cleared" in v.texts and v.ap.mode is FlightMode.LAND


def test_landed_it_disarms_and_disarmed_it_only_says_so(qball):
    v = Vehicle(qball, FS_GCS_ENABLE=1)
    v.ap.request_mode(FlightMode.OFFBOARD)
    v.ap.command(CMD_COMPONENT_ARM_DISARM, (1.0, 0, 0, 0, 0, 0, 0))
    v.gcs_until_s = v.sim.t_s
    v.step(7.0)
    assert "GCS Failsafe - Disarming" in v.texts and not v.ap.armed
    quiet = Vehicle(qball, FS_GCS_ENABLE=1)
    quiet.gcs_until_s = 0.5
    quiet.step(7.0)
    assert quiet.texts == ["GCS Failsafe"] and quiet.named("failsafe")[0]["action"] == "none"


def test_in_loiter_the_pilot_keeps_it_by_default(qball):
    v = Vehicle(qball, FS_GCS_ENABLE=1)  # FS_OPTIONS 16, ArduCopter's default
    v.fly_guided_to((1.0, 0.0, -0.5))
    assert v.ap.request_mode(FlightMode.POSITION) == 0  # LOITER
    v.gcs_until_s = v.sim.t_s
    v.step(7.0)
    assert "GCS Failsafe - Continuing Pilot Control" in v.texts
    assert v.ap.mode is FlightMode.POSITION and v.named("failsafe")[0]["action"] == "none"


def test_without_heartbeats_ever_nothing_happens(qball):
    # A companion that never sent a heartbeat (or not as SYSID_MYGCS): the failsafe never arms.
    v = Vehicle(qball, gcs_until_s=-1.0, FS_GCS_ENABLE=1)
    v.fly_guided_to((1.0, 0.0, -0.3))
    v.step(10.0)
    assert v.named("failsafe") == [] and v.ap.mode is FlightMode.OFFBOARD
