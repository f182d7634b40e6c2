"""The flight logic as one state machine: inputs in, actions out, no I/O, no clock, no threads.

Phases: preflight, spool (setpoints stream before the mode switch), take-off, climb (ArduPilot's
own take-off), hover, leg, link lost, landing, done. Inputs are `Tick`s (the vehicle's state on
its own clock) and typed fault events; outputs are `Action`s that the executor (executor.py)
carries out: stream this trajectory, set a mode, arm, take off, land, report an event, finish.
Positions are in the paper's frame (x north, y west, z up, m; yaw rad, counter-clockwise) with
the autopilot's local origin. Mission targets are relative to home (HOME_POSITION, re-read after
arming and for every leg, or the take-off point of a vehicle that sends none): the local origin
need not be home (PX4 SIH: home at z = +1.98 m in one run).

The fault response follows core/replan.py (paper III.C-E): hold on a slow temporary trajectory
when a rotor alarms, re-plan the rest of the leg once its loss is identified and the minimum hold
has passed, or return home or land when the damaged vehicle cannot fly the leg.
"""

from __future__ import annotations

import math
from enum import StrEnum

from qball_gcs.config.mission import Mission, OnLinkReturn
from qball_gcs.core import frames
from qball_gcs.core.fault import FaultDetected, FaultIdentified
from qball_gcs.core.params import VehicleParams
from qball_gcs.core.planner import Plan, plan_leg
from qball_gcs.core.reference import Trajectory
from qball_gcs.core.replan import (
    Decision,
    DecisionAction,
    FaultResponse,
    HoldAction,
    ReplanSettings,
    decide,
)
from qball_gcs.core.replan import Phase as FaultPhase
from qball_gcs.core.settling import PlanMode
from qball_gcs.flight.actions import (
    Action,
    Arm,
    Disarm,
    Emit,
    Finish,
    LegDone,
    LegReport,
    Outcome,
    PauseStream,
    Pose,
    ResumeStream,
    SetMode,
    StartStream,
    Stream,
    TakeOff,
    Tick,
)
from qball_gcs.flight.targets import from_home, mission_targets, takeoff_target
from qball_gcs.io.modes import VehicleMode

AT_REST: Pose = (0.0, 0.0, 0.0, 0.0)
SPOOL_S = 1.0  # vehicle seconds of setpoints before the mode switch (PX4's rule)
CLIMB_TOLERANCE_M = 0.05  # ArduPilot's take-off is done within this of the altitude
CLIMB_TIMEOUT_S = 30.0  # vehicle seconds for ArduPilot's take-off
LAND_SPEED_M_S = 0.2  # slowest descent an autopilot's land mode is expected to manage
LAND_MARGIN_S = 20.0
HOME_WAIT_S = 2.0  # vehicle s after arming for the HOME_POSITION the arming set (PX4 moves it)
REENGAGE_S = 5.0  # vehicle s after a link returns in which a late failsafe is taken back


class Phase(StrEnum):
    PREFLIGHT = "preflight"
    SPOOL = "spool"
    ARMING = "arming"  # armed on the ground, waiting for the home the arming set
    TAKEOFF = "takeoff"
    CLIMB = "climb"
    HOVER = "hover"
    LEG = "leg"
    LINK_LOST = "link_lost"
    LANDING = "landing"
    DONE = "done"


class FlightMachine:
    """The mission's logic. Call `start` with the first tick, then `on_tick` and `on_fault`;
    each returns the actions to carry out, in order. `finished` once a Finish was returned."""

    def __init__(
        self, mission: Mission, vehicle: VehicleParams, *, ardupilot: bool = False,
        diagnosis: bool = False,
    ):  # fmt: skip
        self.mission = mission
        self.params = vehicle
        self.ardupilot = ardupilot
        self.targets = mission_targets(mission)
        self.phase = Phase.PREFLIGHT
        self.airborne = False
        self.finished = False
        self.legs: list[LegReport] = []
        self.home: Pose | None = None  # where the vehicle was at start, at the mission altitude
        self._trajectory: Trajectory | None = None  # what is being streamed, from _t0_s
        self._t0_s = 0.0
        self._end_s = math.inf  # when the current phase's wait is over (vehicle time)
        self._target: Pose | None = None  # what the current wait flies to (None: no faults)
        self._leg_index = -1
        self._plans: list[Plan] = []
        self._next_after_spool = Phase.TAKEOFF
        self._resume: tuple[Phase, float] | None = None  # phase and end to go back to
        self._lost_wall_s = 0.0
        self._lost_position_t_s = 0.0
        self._landing_outcome: tuple[Outcome, str] = (Outcome.COMPLETE, "")
        self._deadline_wall_s = math.inf  # climb and landing: wall time, the vehicle may be silent
        self._climb_target: Pose | None = None
        self._faults = _FaultState(self) if diagnosis else None
        self._takeoff_point: Pose | None = None  # where it armed: home when none is sent
        self._home_updates_at_arm = 0
        self._settle_until_s: float | None = None
        self._reengage_until_s = -math.inf
        self._handlers = {  # on_tick's, per phase (built once: on_tick runs at every poll)
            Phase.SPOOL: self._spool,
            Phase.ARMING: self._arming,
            Phase.CLIMB: self._climb,
            Phase.LINK_LOST: self._link_lost,
            Phase.LANDING: self._landing,
        }

    # --- planning ---------------------------------------------------------------------------

    def plan(self, start: Pose, target: Pose, start_rate: Pose = AT_REST) -> Plan:
        climbing = abs(target[2] - start[2]) > 1e-9 or abs(target[3] - start[3]) > 1e-9
        limits, mode = self.mission.limits, self.mission.plan_mode
        if climbing:  # z and yaw legs need the exact planner and a rotor limit
            limits, mode = limits.with_rotor_limit(self.params.pwm_saturation), PlanMode.EXACT
        return plan_leg(self.params, limits, start, target, start_rate=start_rate, mode=mode)

    def home_now(self, tick: Tick) -> Pose:
        """Home as the vehicle last sent it, else where it armed (or stands, before)."""
        if tick.home is not None:
            return tick.home
        return self._takeoff_point or tick.pose

    def preflight(self, start: Pose, home: Pose | None = None) -> list[Plan] | str:
        """Every leg planned from rest at the previous waypoint, or why one cannot be flown.
        `start` is where the vehicle stands, `home` what the mission is relative to."""
        home = start if home is None else home
        waypoints = [takeoff_target(start, home, self.mission.altitude_m)]
        waypoints += [from_home(target, home) for target in self.targets]
        plans = [self.plan(start, waypoints[0])]
        plans += [self.plan(a, b) for a, b in zip(waypoints, waypoints[1:], strict=False)]
        for number, plan in enumerate(plans):
            if not plan.feasible:
                what = "take-off" if number == 0 else f"leg {number}"
                return f"{what} cannot be flown within the limits: {plan.reason}"
        return plans

    # --- inputs -----------------------------------------------------------------------------

    def start(self, tick: Tick) -> list[Action]:
        """Plan the mission from where the vehicle is (home), then stream before the switch."""
        if self.phase is not Phase.PREFLIGHT:
            raise RuntimeError("FlightMachine.start: the flight has already started")
        start, home = tick.pose, self.home_now(tick)
        plans = self.preflight(start, home)
        if isinstance(plans, str):
            return self._finish(Outcome.REFUSED, plans)
        self._plans = plans
        self.home = plans[0].trajectory.target
        if self._faults is not None:
            self._faults.begin(self.home)
        home_ned = list(frames.ned_from_paper(*home[:3]))
        actions: list[Action] = [
            Emit("preflight", {"legs": len(plans), "home_ned_m": home_ned,
                               "settling_times_s": [p.settling_time_s for p in plans]}),
        ]  # fmt: skip
        actions += self._stream(Trajectory.hold(start), tick.t_s)
        actions.append(StartStream())
        self._enter(Phase.SPOOL, tick.t_s + SPOOL_S)
        self._next_after_spool = Phase.TAKEOFF
        return actions

    @property
    def accepts_faults(self) -> bool:
        """Fault events are acted on while flying to a target; the executor keeps the others
        queued until then (during a link loss, for instance)."""
        flying = self.phase in (Phase.TAKEOFF, Phase.HOVER, Phase.LEG)
        return self._faults is not None and flying and self._target is not None

    def on_fault(self, event: FaultDetected | FaultIdentified, tick: Tick) -> list[Action]:
        if not self.accepts_faults:
            return []
        return self._faults.on_event(event, tick)

    def on_tick(self, tick: Tick) -> list[Action]:
        if self.finished:
            return []
        return self._handlers.get(self.phase, self._waiting)(tick)

    # --- phases -----------------------------------------------------------------------------

    def _spool(self, tick: Tick) -> list[Action]:
        if tick.t_s < self._end_s:
            return []
        actions: list[Action] = [SetMode(VehicleMode.OFFBOARD)]
        if self._next_after_spool is not Phase.TAKEOFF:  # back after a link loss
            phase, end = self._resume or (Phase.HOVER, tick.t_s)
            self._resume = None
            self._enter(phase, end)
            return actions
        self.airborne = True
        self._home_updates_at_arm = tick.home_updates
        self._enter(Phase.ARMING, tick.t_s + HOME_WAIT_S)
        actions.append(Arm())
        if tick.home is None:  # no home to wait for: take off at once
            actions += self._arming(tick)
        return actions

    def _arming(self, tick: Tick) -> list[Action]:
        """Armed: take off once the home the arming set has come (PX4 moves home to the vehicle
        when it arms; the first HOME_POSITION after may have left before), or after a while."""
        fresh = tick.home_updates >= self._home_updates_at_arm + 2
        if not (fresh or tick.home is None or tick.t_s >= self._end_s):
            return []
        start = tick.pose
        self._takeoff_point = start
        home = self.home_now(tick)
        target = takeoff_target(start, home, self.mission.altitude_m)
        plan = self.plan(start, target)
        if not plan.feasible:
            return self._finish(Outcome.REFUSED, f"take-off became infeasible: {plan.reason}")
        self._plans[0] = plan
        self.home = target
        if self._faults is not None:
            self._faults.begin(target)
        actions: list[Action] = []
        if self.ardupilot:
            actions += [PauseStream(), TakeOff(self.mission.altitude_m)]  # above home
            self._target = None
            self._enter(Phase.CLIMB, math.inf)
            self._deadline_wall_s = tick.wall_deadline(CLIMB_TIMEOUT_S, 10.0)
            self._climb_target = target
            return actions
        actions += self._follow(self._plans[0], "takeoff", tick.t_s)
        self._target = target
        self._enter(Phase.TAKEOFF, tick.t_s + self._plans[0].settling_time_s
                    + self.mission.settle_s)  # fmt: skip
        return actions

    def _climb(self, tick: Tick) -> list[Action]:
        if abs(tick.pose[2] - self._climb_target[2]) < CLIMB_TOLERANCE_M:
            target = self._climb_target
            actions = self._stream(Trajectory.hold(target), tick.t_s) + [ResumeStream()]
            self._target = target
            self._enter(Phase.TAKEOFF, tick.t_s + self.mission.settle_s)
            return actions
        if tick.wall_s > self._deadline_wall_s:
            return self._finish(Outcome.TIMED_OUT, "timed out waiting for the take-off altitude")
        return []

    def _waiting(self, tick: Tick) -> list[Action]:
        """Take-off, hover and legs: watch the link and the fault response until the end."""
        if not tick.link_alive:
            return self._lose_link(tick)
        if self.airborne and not tick.armed:  # its own failsafe landed it (PX4: -> Land)
            self.airborne = False
            why = "the vehicle landed and disarmed itself (its failsafe)"
            return [Emit("error", {"message": "the vehicle disarmed in flight"}),
                    *self._finish(Outcome.LINK_LOST, why)]  # fmt: skip
        if not tick.offboard:
            reengage = self._reengage(tick)
            if reengage:
                return reengage
            # a pilot or a failsafe switched modes: do not fight it
            return [PauseStream(), Emit("pilot_override", {"phase": self.phase.value}),
                    *self._finish(Outcome.OVERRIDDEN, "the vehicle left OFFBOARD / GUIDED: "
                                  "a pilot or its failsafe has it; no more setpoints")]  # fmt: skip
        actions: list[Action] = []
        if self._faults is not None and self._target is not None:
            actions += self._faults.on_tick(tick)
            if self.finished or self.phase is Phase.LANDING:
                return actions
        if tick.t_s < self._end_s:
            return actions
        return actions + self._phase_over(tick)

    def _phase_over(self, tick: Tick) -> list[Action]:
        if self.phase is Phase.TAKEOFF:
            target = self._plans[0].trajectory.target
            actions = self._stream(Trajectory.hold(target), tick.t_s)
            self._enter(Phase.HOVER, max(self.mission.first_leg_at_s, tick.t_s))
            return actions
        actions: list[Action] = []
        if self.phase is Phase.LEG:
            actions += self._end_leg(tick)
            # hover at the target while it settles: the leg is over, and said so once
            self._enter(Phase.HOVER, tick.t_s)
        returning = self._faults is not None and self._faults.returning_home
        if returning or self._leg_index + 1 >= len(self.targets):
            return actions + self._land(tick, Outcome.COMPLETE, "")
        if not self._settled(tick):
            return actions
        return actions + self._start_leg(tick)

    def _settled(self, tick: Tick) -> bool:
        """A leg planned from rest must start at rest, not from wherever the autopilot's take-off
        transient left it (PX4: 0.3-0.6 m): within hold_tolerance_m of the hold point and nearly
        still, or hold_max_s after the leg was due."""
        if self._settle_until_s is None:
            self._settle_until_s = tick.t_s + self.mission.hold_max_s
        tolerance = self.mission.hold_tolerance_m
        error = math.dist(tick.pose[:3], self._reference(tick.t_s).position[:3])
        still = math.hypot(*tick.rate[:3]) < 2.0 * tolerance  # [m/s]
        if (error < tolerance and still) or tick.t_s >= self._settle_until_s:
            self._settle_until_s = None
            return True
        return False

    def _reengage(self, tick: Tick) -> list[Action]:
        """The vehicle's offboard-loss failsafe may show a heartbeat after the link is back
        (PX4: Hold or Land once COM_OF_LOSS_T ran out): take OFFBOARD back once, only then;
        any other mode change is a pilot's or a failsafe's to keep (pilot_override)."""
        if tick.t_s > self._reengage_until_s or tick.offboard or tick.on_ground:
            return []
        self._reengage_until_s = -math.inf
        return [SetMode(VehicleMode.OFFBOARD, "failsafe after link loss")]

    def _start_leg(self, tick: Tick) -> list[Action]:
        self._leg_index += 1
        target = from_home(self.targets[self._leg_index], self.home_now(tick))
        reference = self._reference(tick.t_s)
        start_error_m = math.dist(tick.pose[:3], reference.position[:3])
        plan = self.plan(reference.position, target, reference.velocity)
        if not plan.feasible:  # preflight passed, so the start must have moved: stop here
            return self._finish(
                Outcome.REFUSED, f"leg to {target[:3]} became infeasible: {plan.reason}"
            )
        number = len(self.legs) + 1
        actions = self._follow(plan, f"leg {number}", tick.t_s, start_error_m=start_error_m)
        self.legs.append(
            LegReport(target, plan.settling_time_s,
                      plan.binding.limit if plan.binding else None, started_at_s=tick.t_s,
                      planned_peak_pitch_deg=plan.peaks.pitch_deg)
        )  # fmt: skip
        self._target = target
        self._enter(Phase.LEG, tick.t_s + plan.settling_time_s + self.mission.settle_s)
        return actions

    def _end_leg(self, tick: Tick) -> list[Action]:
        report = self.legs[-1]
        if self._faults is not None and self._faults.returning_home:
            report.target = self._trajectory.target
        actions = self._stream(Trajectory.hold(report.target), tick.t_s)
        return actions + [
            LegDone(len(self.legs), report.target, report.started_at_s, report.settling_time_s)
        ]

    def _land(self, tick: Tick, outcome: Outcome, reason: str) -> list[Action]:
        self._reengage_until_s = -math.inf  # our own mode change: not to be taken back
        self._landing_outcome = (outcome, reason)
        self._target = None
        fall_s = max(tick.pose[2], self.mission.altitude_m) / LAND_SPEED_M_S
        self._enter(Phase.LANDING, math.inf)
        self._deadline_wall_s = tick.wall_deadline(fall_s + LAND_MARGIN_S, 5.0)
        return [SetMode(VehicleMode.LAND), PauseStream()]

    def _decide_to_land(
        self, tick: Tick, outcome: Outcome, reason: str, said: str | None = None
    ) -> list[Action]:
        """Say `decision: land` (with `said`, or the reason), then land."""
        decision = Emit("decision", {"decision": "land", "reason": said or reason})
        return [decision, *self._land(tick, outcome, reason)]

    def _landing(self, tick: Tick) -> list[Action]:
        if tick.armed and not tick.on_ground:
            if tick.wall_s > self._deadline_wall_s:
                return self._finish(Outcome.TIMED_OUT, "timed out waiting for landing")
            return []
        actions: list[Action] = [Disarm()] if tick.armed else []
        self.airborne = False
        actions.append(Emit("landed"))
        return actions + self._finish(*self._landing_outcome)

    # --- the link -----------------------------------------------------------------------------

    def _lose_link(self, tick: Tick) -> list[Action]:
        self._resume = (self.phase, self._end_s)
        self._lost_wall_s = tick.wall_s
        self._lost_position_t_s = tick.position_t_s
        self.phase = Phase.LINK_LOST
        return [PauseStream(), Emit("link_lost")]

    def _link_lost(self, tick: Tick) -> list[Action]:
        if not (tick.link_alive and tick.position_t_s > self._lost_position_t_s):
            if tick.wall_s - self._lost_wall_s > self.mission.link_wait_s:
                return [
                    Emit("error", {"message": "link not back: the vehicle's failsafe has it"}),
                    *self._finish(Outcome.LINK_LOST,
                                  f"no heartbeat for {self.mission.link_wait_s:g} s"),
                ]  # fmt: skip
            return []
        # Re-plan from where the vehicle is now, not from the last sample before the loss.
        actions: list[Action] = [Emit("link_restored")]
        target = self._target
        if self.mission.on_link_return is OnLinkReturn.LAND or target is None:
            reason = "landed after the link returned (on_link_return = land)"
            return actions + self._land(tick, Outcome.LINK_LOST, reason)
        pose = (*tick.pose[:3], target[3])
        plan = self.plan(pose, target, tick.rate)
        if not plan.feasible:
            reason = f"re-plan after link loss infeasible: {plan.reason}"
            return actions + self._decide_to_land(tick, Outcome.LINK_LOST, reason, plan.reason)
        actions += self._stream(plan.trajectory, tick.t_s) + [ResumeStream()]
        actions.append(Emit("replanned", {
            "settling_time_s": plan.settling_time_s,
            "binding": plan.binding.limit if plan.binding else None, "reason": "link restored",
        }))  # fmt: skip
        phase, _ = self._resume
        self._resume = (phase, tick.t_s + plan.settling_time_s + self.mission.settle_s)
        self._reengage_until_s = tick.t_s + REENGAGE_S
        if tick.offboard:
            self._enter(*self._resume)
            self._resume = None
        else:  # the vehicle's failsafe took it out of OFFBOARD: stream a while, then switch
            self._next_after_spool = phase
            self._enter(Phase.SPOOL, tick.t_s + SPOOL_S)
        return actions

    # --- helpers ------------------------------------------------------------------------------

    def _enter(self, phase: Phase, end_s: float) -> None:
        self.phase, self._end_s = phase, end_s

    def _stream(self, trajectory: Trajectory, t0_s: float) -> list[Action]:
        self._trajectory, self._t0_s = trajectory, t0_s
        return [Stream(trajectory, t0_s)]

    def _follow(self, plan: Plan, name: str, t_s: float, **extra) -> list[Action]:
        return self._stream(plan.trajectory, t_s) + [Emit("leg_started", {
            "leg": name, "settling_time_s": plan.settling_time_s,
            "binding": plan.binding.limit if plan.binding else None,
            "binding_at_s": plan.binding.at_s if plan.binding else None, **extra,
        })]  # fmt: skip

    def _reference(self, t_s: float):
        return self._trajectory.at(t_s - self._t0_s)

    def _finish(self, outcome: Outcome, reason: str) -> list[Action]:
        self.finished = True
        self.phase = Phase.DONE
        return [Finish(outcome, reason)]


class _FaultState:
    """The fault response inside a flight: hold, wait for the identification and the minimum
    hold, then re-plan, return or land. Part of FlightMachine; pure like it."""

    def __init__(self, machine: FlightMachine):
        self.machine = machine
        settings = machine.mission.faults
        self.settings = settings
        self.replan = ReplanSettings(
            hold_settling_s=settings.hold_settling_s,
            on_infeasible=Decision(settings.on_infeasible.value),
            mode=machine.mission.plan_mode, max_settling_s=settings.max_settling_s,
        )  # fmt: skip
        # Re-planning is about rotor limits: without a u_max of its own the mission gets the
        # motors' saturation, as for the take-off.
        self.limits = machine.mission.limits.with_rotor_limit(machine.params.pwm_saturation)
        self.response: FaultResponse | None = None
        self.returning_home = False
        self._held_since_s: float | None = None
        self._pending: DecisionAction | None = None  # a decision waiting for min_hold_s

    def begin(self, home: Pose) -> None:
        self.response = FaultResponse(self.machine.params, self.limits, self.replan, home=home)

    def _measured(self, tick: Tick) -> tuple[Pose, Pose]:
        """Measured pose with the target's heading, and rate."""
        return (*tick.pose[:3], self.machine._target[3]), tick.rate

    def on_event(self, event, tick: Tick) -> list[Action]:
        pose, rate = self._measured(tick)
        action = self.response.on_event(event, pose, rate, self.machine._target)
        if isinstance(action, HoldAction):
            return self._hold(action, tick)
        if action is not None and action.plan is None:  # land: at once, no minimum hold
            return self.machine._decide_to_land(tick, Outcome.FAULT_LANDED, action.reason)
        if action is not None:
            self._pending = action
        return self.on_tick(tick)

    def on_tick(self, tick: Tick) -> list[Action]:
        if self._held_since_s is None:
            return []
        held_s = tick.t_s - self._held_since_s
        if tick.on_ground and self.response.phase is not FaultPhase.NOMINAL:
            # It came down (a rotor lost outright): waiting to identify the loss helps nobody.
            reason = f"the vehicle came down after the fault on rotor {self.response.rotor}"
            return self.machine._decide_to_land(tick, Outcome.FAULT_LANDED, reason)
        if self._pending is not None and held_s >= self.settings.min_hold_s:
            identified, self._pending = self._pending, None
            return self._decide(identified, tick)
        timeout_s = self.settings.identify_timeout_s
        if self.response.phase is FaultPhase.HOLDING and held_s > timeout_s:
            reason = f"fault not identified within {timeout_s:g} s"
            return self.machine._decide_to_land(tick, Outcome.FAULT_LANDED, reason)
        return []

    def _hold(self, action: HoldAction, tick: Tick) -> list[Action]:
        machine = self.machine
        self._held_since_s = tick.t_s
        machine._end_s = tick.t_s + action.trajectory.settling_time_s
        return machine._stream(action.trajectory, tick.t_s) + [
            Emit("hold_started", {"rotor": action.rotor,
                                  "settling_time_s": action.trajectory.settling_time_s})
        ]  # fmt: skip

    def _decide(self, identified: DecisionAction, tick: Tick) -> list[Action]:
        """Decide from where the vehicle is now (it has held since the identification)."""
        machine = self.machine
        pose, rate = self._measured(tick)
        action = decide(
            machine.params, self.limits, pose, rate, machine._target, identified.loss,
            self.replan, home=self.response.home, t_vehicle_s=tick.t_s,
        )  # fmt: skip
        actions: list[Action] = [
            Emit("decision", {"decision": action.decision.value, "reason": action.reason})
        ]
        if action.decision is Decision.LAND:
            return actions + machine._land(tick, Outcome.FAULT_LANDED, action.reason)
        goal = action.plan.trajectory.target
        healthy = plan_leg(
            machine.params, self.limits, pose, goal, start_rate=rate, mode=self.replan.mode
        )
        actions = actions + machine._stream(action.plan.trajectory, tick.t_s)
        actions.append(Emit("replanned", {
            "settling_time_s": action.plan.settling_time_s,
            "binding": action.plan.binding.limit if action.plan.binding else None,
            "healthy_settling_time_s": healthy.settling_time_s if healthy.feasible else None,
            "loss": list(action.loss), "reason": f"fault: {action.decision.value}",
        }))  # fmt: skip
        self.returning_home = action.decision is Decision.RETURN
        machine._end_s = tick.t_s + action.plan.settling_time_s + machine.mission.settle_s
        return actions
