"""The flight state machine on its own: a perfect simulated vehicle (it is where the streamed
trajectory says) answers its actions, on a virtual clock, with no threads and no sockets."""

from __future__ import annotations

import pytest

from qball_gcs.config.mission import Mission
from qball_gcs.core.fault import FaultDetected, FaultIdentified
from qball_gcs.flight import machine as fm
from qball_gcs.io.modes import VehicleMode

DT_S = 0.02


class PerfectVehicle:
    """Obeys every action at once; its pose is the streamed reference (or the ground)."""

    def __init__(self, machine: fm.FlightMachine, ground_z_m: float = 0.0):
        self.machine = machine
        self.t_s = 0.0
        self.trajectory, self.t0_s = None, 0.0
        self.streaming = False
        self.armed = False
        self.mode = None
        self.climb_to_m = None
        self.z_floor = ground_z_m
        self.link_alive = True
        self.actions: list = []
        self.events: list[str] = []

    def pose(self):
        if self.mode is VehicleMode.LAND:
            return (*self.landing_from[:2], self.z_floor, 0.0)
        if self.climb_to_m is not None:
            return (0.0, 0.0, self.climb_to_m, 0.0)
        if self.trajectory is None:
            return (0.0, 0.0, self.z_floor, 0.0)
        return self.trajectory.at(self.t_s - self.t0_s).position

    def tick(self) -> fm.Tick:
        pose = self.pose()
        return fm.Tick(
            t_s=self.t_s, wall_s=self.t_s, pose=(*pose[:3], 0.0), rate=(0.0, 0.0, 0.0, 0.0),
            position_t_s=self.t_s, link_alive=self.link_alive, armed=self.armed,
            on_ground=pose[2] <= self.z_floor + 1e-9, offboard=self.mode is VehicleMode.OFFBOARD,
        )  # fmt: skip

    def perform(self, actions) -> None:
        for action in actions:
            self.actions.append(action)
            match action:
                case fm.Stream(trajectory, t0_s):
                    self.trajectory, self.t0_s = trajectory, t0_s
                    self.climb_to_m = None
                case fm.SetMode(mode):
                    if mode is VehicleMode.LAND:
                        self.landing_from = self.pose()
                    self.mode = mode
                case fm.Arm():
                    self.armed = True
                case fm.Disarm():
                    self.armed = False
                case fm.TakeOff(altitude_m):
                    self.climb_to_m = altitude_m
                case fm.Emit(event):
                    self.events.append(event)
                case fm.LegDone():
                    self.events.append("leg_done")

    def start(self) -> None:
        if self.machine.phase is fm.Phase.PREFLIGHT:
            self.perform(self.machine.start(self.tick()))

    def fly_until(self, phase: fm.Phase) -> None:
        """Start the machine and tick until it is in `phase`."""
        self.start()
        while self.machine.phase is not phase:
            self.step()

    def step(self) -> None:
        self.t_s += DT_S
        self.perform(self.machine.on_tick(self.tick()))

    def fly(self, until_s: float = 120.0, faults=()) -> fm.Finish:
        """Run to the end; faults: (t_s, event) pairs handed over when their time comes."""
        pending = sorted(faults, key=lambda f: f[0])
        self.start()
        while not self.machine.finished and self.t_s < until_s:
            self.t_s = round(self.t_s + DT_S, 9)
            while pending and pending[0][0] <= self.t_s and self.machine.accepts_faults:
                self.perform(self.machine.on_fault(pending.pop(0)[1], self.tick()))
            self.perform(self.machine.on_tick(self.tick()))
        finishes = [a for a in self.actions if isinstance(a, fm.Finish)]
        assert len(finishes) == 1, "the machine finishes exactly once"
        return finishes[0]


def mission(**fields) -> Mission:
    base = {"legs": [{"north_m": -1.5}], "limits": {"theta_max_deg": 10.0}, "settle_s": 1.0}
    return Mission.model_validate({**base, **fields})


def test_a_mission_flies_take_off_leg_and_landing(qball):
    machine = fm.FlightMachine(mission(), qball)
    vehicle = PerfectVehicle(machine)
    finish = vehicle.fly()
    assert finish.outcome is fm.Outcome.COMPLETE
    assert vehicle.events == ["preflight", "leg_started", "leg_started", "leg_done", "landed"]
    kinds = [type(a).__name__ for a in vehicle.actions]
    assert kinds.index("StartStream") < kinds.index("SetMode") < kinds.index("Arm")
    switch = next(a for a in vehicle.actions if isinstance(a, fm.SetMode))
    assert switch.mode is VehicleMode.OFFBOARD
    leg = machine.legs[0]
    assert leg.settling_time_s == pytest.approx(5.4605, abs=1e-3) and leg.binding == "pitch"
    assert leg.started_at_s == pytest.approx(fm.SPOOL_S + machine._plans[0].settling_time_s
                                             + 1.0, abs=2 * DT_S)  # fmt: skip
    assert not machine.airborne and not vehicle.armed


class LaggingVehicle(PerfectVehicle):
    """Flies the reference 0.5 m off in north: never within hold_tolerance_m of a target."""

    def pose(self):
        x, y, z, psi = super().pose()
        return (x + 0.5, y, z, psi) if z > self.z_floor else (x, y, z, psi)


def test_a_leg_that_does_not_settle_is_done_once_then_the_next_starts(qball):
    machine = fm.FlightMachine(mission(legs=[{"north_m": -1.5}, {"north_m": 0.0}]), qball)
    vehicle = LaggingVehicle(machine)
    finish = vehicle.fly(until_s=240.0)
    assert finish.outcome is fm.Outcome.COMPLETE
    assert vehicle.events.count("leg_done") == 2  # not once a tick while it waits to settle
    assert vehicle.events.count("leg_started") == 3  # take-off and two legs


def test_a_mission_out_of_limits_is_refused_before_arming(qball):
    machine = fm.FlightMachine(mission(limits={"theta_max_deg": 10.0, "u_max": 0.02}), qball)
    vehicle = PerfectVehicle(machine)
    finish = vehicle.fly()
    assert finish.outcome is fm.Outcome.REFUSED and "take-off" in finish.reason
    assert not any(isinstance(a, fm.Arm) for a in vehicle.actions)


def test_ardupilot_takes_off_by_itself_then_streams(qball):
    machine = fm.FlightMachine(mission(), qball, ardupilot=True)
    vehicle = PerfectVehicle(machine)
    assert vehicle.fly().outcome is fm.Outcome.COMPLETE
    kinds = [type(a).__name__ for a in vehicle.actions]
    assert kinds[kinds.index("Arm") + 1: kinds.index("Arm") + 3] == ["PauseStream", "TakeOff"]
    assert "ResumeStream" in kinds[kinds.index("TakeOff"):]
    assert vehicle.events.count("leg_started") == 1  # the autopilot flew the take-off


def test_link_loss_pauses_then_replans_from_where_the_vehicle_is(qball):
    machine = fm.FlightMachine(mission(), qball)
    vehicle = PerfectVehicle(machine)
    vehicle.fly_until(fm.Phase.LEG)
    leg_start = vehicle.t_s
    while vehicle.t_s < leg_start + 2.0:
        vehicle.step()
    vehicle.link_alive = False
    vehicle.perform(machine.on_tick(vehicle.tick()))
    assert machine.phase is fm.Phase.LINK_LOST and isinstance(vehicle.actions[-2], fm.PauseStream)
    vehicle.link_alive = True
    vehicle.step()
    assert vehicle.events[-2:] == ["link_restored", "replanned"]
    assert isinstance(vehicle.actions[-1], fm.Emit) and machine.phase is fm.Phase.LEG
    assert vehicle.fly().outcome is fm.Outcome.COMPLETE


def test_a_link_that_stays_lost_ends_the_flight(qball):
    machine = fm.FlightMachine(mission(link_wait_s=3.0), qball)
    vehicle = PerfectVehicle(machine)
    vehicle.fly_until(fm.Phase.LEG)
    vehicle.link_alive = False
    finish = vehicle.fly()
    assert finish.outcome is fm.Outcome.LINK_LOST and "3 s" in finish.reason


def test_a_fault_holds_then_replans_once_identified(qball):
    machine = fm.FlightMachine(mission(faults={"min_hold_s": 0.5}), qball, diagnosis=True)
    vehicle = PerfectVehicle(machine)
    fault_at = 9.0  # during the leg
    finish = vehicle.fly(faults=[(fault_at, FaultDetected(2, fault_at)),
                                 (fault_at + 0.3, FaultIdentified(2, 0.2, 0.01, fault_at + 0.3))])
    assert finish.outcome is fm.Outcome.COMPLETE
    assert vehicle.events[vehicle.events.index("hold_started"):][:3] == [
        "hold_started", "decision", "replanned"]  # fmt: skip
    hold = next(a for a in vehicle.actions
                if isinstance(a, fm.Stream) and a.trajectory.settling_time_s == 900.0)
    assert hold.t0_s == pytest.approx(fault_at, abs=DT_S)
    replanned = [a for a in vehicle.actions if isinstance(a, fm.Stream)][-2]
    assert replanned.t0_s >= fault_at + 0.5  # held at least min_hold_s


def test_alarms_on_two_rotors_land_at_once(qball):
    machine = fm.FlightMachine(mission(), qball, diagnosis=True)
    vehicle = PerfectVehicle(machine)
    finish = vehicle.fly(faults=[(9.0, FaultDetected(2, 9.0)), (9.1, FaultDetected(3, 9.1))])
    assert finish.outcome is fm.Outcome.FAULT_LANDED and "rotors 2 and 3" in finish.reason
    assert vehicle.events[-2:] == ["decision", "landed"]


def test_a_fault_never_identified_lands(qball):
    machine = fm.FlightMachine(mission(faults={"identify_timeout_s": 2.0}), qball, diagnosis=True)
    vehicle = PerfectVehicle(machine)
    finish = vehicle.fly(faults=[(9.0, FaultDetected(1, 9.0))])
    assert finish.outcome is fm.Outcome.FAULT_LANDED
    assert "not identified within 2 s" in finish.reason


def test_faults_wait_while_the_link_is_lost(qball):
    machine = fm.FlightMachine(mission(), qball, diagnosis=True)
    machine.phase = fm.Phase.LINK_LOST
    assert not machine.accepts_faults
    assert machine.on_fault(FaultDetected(1, 0.0), PerfectVehicle(machine).tick()) == []


def test_a_mode_switch_by_pilot_or_failsafe_ends_the_streaming(qball):
    machine = fm.FlightMachine(mission(), qball)
    vehicle = PerfectVehicle(machine)
    vehicle.fly_until(fm.Phase.LEG)
    vehicle.mode = VehicleMode.HOLD  # the operator's ground station, or the vehicle's failsafe
    vehicle.step()
    assert isinstance(vehicle.actions[-3], fm.PauseStream)
    assert vehicle.events[-1] == "pilot_override"
    finish = vehicle.actions[-1]
    assert finish.outcome is fm.Outcome.OVERRIDDEN and machine.finished
    lands = [a for a in vehicle.actions if isinstance(a, fm.SetMode) and a.mode is VehicleMode.LAND]
    assert lands == []


def test_a_vehicle_that_came_down_after_a_fault_lands_at_once(qball):
    machine = fm.FlightMachine(mission(), qball, diagnosis=True)
    vehicle = PerfectVehicle(machine)
    vehicle.fly_until(fm.Phase.LEG)
    vehicle.perform(machine.on_fault(FaultDetected(2, vehicle.t_s), vehicle.tick()))
    assert vehicle.events[-1] == "hold_started"
    vehicle.z_floor = 10.0  # the ground is now above it: on the ground, as after a crash
    vehicle.step()
    assert vehicle.events[-1] == "decision" and machine.phase is fm.Phase.LANDING
    finish = vehicle.fly()
    assert finish.outcome is fm.Outcome.FAULT_LANDED and "came down" in finish.reason
