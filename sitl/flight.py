"""A whole mission in lockstep, in this process: the flight state machine, the fault pipeline
and the simulated Qball-X4 on one virtual clock, no sockets, no threads.

The same FlightMachine (qball_gcs/flight/machine.py) and FaultPipeline (qball_gcs/core/fdd) as
`qball-gcs connect`; the same plant, onboard controller and sensors as `qball-sitl`. Telemetry
comes at the SITL's stream rates as the samples qball-gcs's codec decodes from qball-sitl's
MAVLink messages (`sitl.vehicle.samples`, the same values without the message objects; with
`mavlink_telemetry=True`, through the builders and the codec themselves). A flight is
deterministic for its seed, and runs many times faster than real time, so it suits tests and
fault campaigns.

`channel` puts a telemetry radio between them (sitl/channel.py): the telemetry and the
heartbeat are lost, delayed, reordered and duplicated on the way down, the setpoints on the way
up, each direction from its own seed. Mode changes and arming stay reliable: `connect` sends
them as acknowledged, retried commands. `style="ardupilot"` flies as in GUIDED: the take-off is
the vehicle's own climb (NAV_TAKEOFF), the heartbeat says ArduPilot.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from qball_gcs.config.mission import Mission, resolve_plan
from qball_gcs.config.vehicle import VehicleConfig
from qball_gcs.core.fault import fault_event
from qball_gcs.core.fdd.pipeline import FaultPipeline
from qball_gcs.core.reference import Trajectory
from qball_gcs.core.telemetry import AttitudeSample, VehicleStatusSample
from qball_gcs.flight import machine as fm
from qball_gcs.io.codec import TelemetryCodec
from qball_gcs.io.modes import VehicleMode
from sitl.channel import ChannelSpec, LossyChannel
from sitl.plant.faults import ScheduledFault
from sitl.plant.options import onboard_vehicle
from sitl.plant.sensors import SensorNoise, SensorReadings
from sitl.plant.simulation import Simulation
from sitl.vehicle import samples as direct
from sitl.vehicle import telemetry
from sitl.vehicle.geo import ORIGIN

TICK_S = 0.02  # the executor's poll period, vehicle time
# The stream rates `connect` asks qball-sitl for (io/vehicle.py) [Hz of vehicle time]
STREAM_HZ = {
    "local_position_ned": 50.0, "attitude": 50.0, "highres_imu": 50.0, "servo_output_raw": 50.0,
}  # fmt: skip
_STATUS_HZ = 1.0
_LIMIT_S = 3600.0  # a flight that has not finished in an hour of vehicle time is stuck
# Where the lockstep vehicle stands and has its home: qball-sitl's geodetic origin.
HOME = ORIGIN


@dataclass
class FlightResult:
    """How the flight ended, what it reported (as `connect --json-events` would) and its legs."""

    outcome: fm.Outcome
    reason: str
    events: list[dict] = field(default_factory=list)
    legs: list[fm.LegReport] = field(default_factory=list)
    t_end_s: float = 0.0

    def named(self, event: str) -> list[dict]:
        return [e for e in self.events if e["event"] == event]


class _LockstepVehicle:
    """The simulated vehicle as the machine sees it: actions in, ticks and samples out."""

    def __init__(
        self, sim: Simulation, config: VehicleConfig, rate_hz: float, *,
        channel: ChannelSpec | None = None, seed: int = 0, style: str = "px4",
        mavlink: bool = False,
    ):  # fmt: skip
        self.sim = sim
        self.style = style
        self.mavlink = mavlink  # build and decode every message, as over a link
        # one generator per direction, so the downlink's fate does not depend on the uplink's
        self.down = None if channel is None else LossyChannel(channel, seed=2 * seed + 1)
        self.up = None if channel is None else LossyChannel(channel, seed=2 * seed + 2)
        self.config = config
        self.rate_hz = rate_hz
        self.codec = TelemetryCodec()
        self.context = telemetry.TelemetryContext(sim.params, None, None)
        built = direct.DirectTelemetry(sim.params)
        self._direct = {name: getattr(built, name) for name in STREAM_HZ}  # the builder per stream
        self.trajectory: Trajectory | None = None
        self.t0_s = 0.0
        self.streaming = False
        self.paused = False
        self.mode: VehicleMode | None = None
        self.attitudes: list[AttitudeSample] = []
        self.position: SensorReadings | None = None  # readings of the last LOCAL_POSITION_NED
        self._next_s = dict.fromkeys([*STREAM_HZ, "status", "setpoint"], 0.0)
        self._periods = [(name, 1.0 / rate_hz) for name, rate_hz in STREAM_HZ.items()]

    def tick(self) -> fm.Tick:
        """The vehicle as the executor sees it live: pose from the latest LOCAL_POSITION_NED
        sent (the very sample the fault pipeline got), vehicle time now."""
        readings = self.position or self.sim.sensors()
        n, e, d = readings.position_ned_m  # Python floats already
        vn, ve, vd = readings.velocity_ned_m_s
        t_s = self.sim.t_s
        return fm.Tick(
            t_s=t_s, wall_s=t_s, pose=(n, -e, -d, 0.0), rate=(vn, -ve, -vd, 0.0),
            position_t_s=readings.t_s, armed=self.sim.armed, on_ground=self.sim.landed,
            offboard=self.mode is VehicleMode.OFFBOARD,
        )  # fmt: skip

    def samples(self) -> list:
        """Telemetry arriving now: built by the SITL's builders when due, through the channel
        if there is one, decoded by the GCS's codec."""
        t_s, sent = self.sim.t_s, []
        next_s, readings = self._next_s, None
        for name, period_s in self._periods:
            if t_s + 1e-9 >= next_s[name]:
                next_s[name] += period_s
                if readings is None:  # one set of readings for the streams due together
                    readings = self.sim.sensors()
                sent.append((name, readings, self._telemetry(name, readings)))
        if t_s + 1e-9 >= next_s["status"]:
            next_s["status"] += 1.0 / _STATUS_HZ
            status = VehicleStatusSample(t_s, self.sim.armed, self.style, "quadrotor", 0)
            sent.append(("status", None, status))
        if self.down is not None:
            for packet in sent:
                self.down.send(t_s, packet)
            sent = self.down.due(t_s)
        due = []
        for name, readings, message in sent:
            if name == "local_position_ned" and (
                self.position is None or readings.t_s > self.position.t_s
            ):  # the executor's pose: the newest position that arrived
                self.position = readings
            sample = self.codec.decode(message) if self.mavlink and name != "status" else message
            if sample is not None:
                due.append(sample)
                if isinstance(sample, AttitudeSample):
                    self.attitudes.append(sample)
        return due

    def quiet_until(self, t_s: float) -> bool:
        """Whether nothing is due up to t_s: no stream, status or setpoint (a margin of a
        microsecond over the due tests above), and no radio whose packets arrive any time."""
        if self.down is not None or self.up is not None:
            return False
        return t_s + 1e-6 < min(self._next_s.values())

    def _telemetry(self, name: str, readings):
        """The stream's MAVLink message (decoded on arrival), or straight its sample."""
        if self.mavlink:
            return getattr(telemetry, name)(self.context, readings)
        return self._direct[name](readings)

    def stream(self) -> None:
        """A setpoint at the mission's stream rate, as the streamer thread sends them."""
        if not self.streaming or self.paused or self.trajectory is None:
            return
        t_s = self.sim.t_s
        if t_s + 1e-9 < self._next_s["setpoint"]:
            return
        self._next_s["setpoint"] = t_s + 1.0 / self.rate_hz
        if self.mode is not VehicleMode.OFFBOARD or not self.sim.armed:
            return  # PX4 ignores setpoints outside OFFBOARD
        position, velocity, accel = self.trajectory.kinematics(t_s - self.t0_s)
        if self.up is None:
            self.sim.command_paper(position, velocity, accel)  # command_position's, unflipped
            return
        (x, y, z, psi), (vx, vy, vz, _), (ax, ay, az, _) = position, velocity, accel
        self.up.send(t_s, ((x, -y, -z), (vx, -vy, -vz), (ax, -ay, -az), -psi))  # NED, as sent

    def receive_setpoints(self) -> None:
        """Setpoints the uplink delivers now (the vehicle follows them only in OFFBOARD)."""
        if self.up is None:
            return
        for setpoint in self.up.due(self.sim.t_s):
            if self.mode is VehicleMode.OFFBOARD and self.sim.armed:
                self.sim.command_position(*setpoint)

    def perform(self, action: fm.Action, result: FlightResult) -> None:  # noqa: C901
        sim = self.sim
        match action:
            case fm.Stream(trajectory, t0_s):
                self.trajectory, self.t0_s = trajectory, t0_s
                self._next_s["setpoint"] = sim.t_s  # the streamer sends the new one at once
            case fm.StartStream():
                self.streaming = True
            case fm.PauseStream():
                self.paused = True
            case fm.ResumeStream():
                self.paused = False
            case fm.SetMode(mode, reason):
                self.mode = mode
                if mode is VehicleMode.LAND:
                    sim.command_land()
                _emit(result, sim.t_s, "mode", mode=mode.name, **({"reason": reason} if reason
                                                                   else {}))  # fmt: skip
            case fm.Arm():
                sim.arm()
                _emit(result, sim.t_s, "armed")
            case fm.Disarm():
                sim.disarm()
            case fm.TakeOff(altitude_m):
                if self.style != "ardupilot":
                    raise ValueError("TakeOff is ArduPilot's; this lockstep flight flies PX4")
                n, e, _ = (float(v) for v in self.sim.sensors().position_ned_m)
                sim.command_position((n, e, -altitude_m))  # GUIDED's own climb, above home
            case fm.Emit(event, fields):
                _emit(result, sim.t_s, event, **fields)
            case fm.LegDone(number, target, t0_s, settling_time_s):
                self._report_leg(result, number, target, t0_s, settling_time_s)
            case fm.Finish(outcome, reason):
                result.outcome, result.reason = outcome, reason

    def _report_leg(self, result, number, target, t0_s, settling_time_s) -> None:
        leg = result.legs[number - 1]
        pose = self.tick().pose
        leg.error_m = math.dist(pose[:3], target[:3])
        pitches = [abs(a.pitch_rad) for a in self.attitudes
                   if t0_s <= a.t_vehicle_s <= t0_s + settling_time_s]  # fmt: skip
        leg.peak_pitch_deg = math.degrees(max(pitches)) if pitches else None
        _emit(result, self.sim.t_s, "leg_done", leg=f"leg {number}", error_m=leg.error_m,
              peak_pitch_deg=leg.peak_pitch_deg)  # fmt: skip


def _emit(result: FlightResult, t_s: float, event: str, **fields) -> None:
    result.events.append({"event": event, "t_vehicle_s": round(t_s, 4), **fields})


def fly_mission(
    mission: Mission,
    config: VehicleConfig,
    *,
    plant: VehicleConfig | None = None,
    faults: Iterable[ScheduledFault] = (),
    seed: int = 0,
    noise: SensorNoise | None = None,
    pipeline: FaultPipeline | None = None,
    channel: ChannelSpec | None = None,
    style: str = "px4",
    mavlink_telemetry: bool = False,
) -> FlightResult:
    """Fly `mission` from the ground at the origin to landing; `config` is what qball-gcs plans
    and diagnoses with, `plant` what is simulated (the same unless given: a model mismatch;
    its `[plant]` table, if any, picks the physics and the wind, as for qball-sitl).
    `pipeline` is the fault pipeline to diagnose with (default: a new one for `config`), given
    by a caller that reads it afterwards (its estimates, its monitor). A QGroundControl plan
    mission is resolved against the vehicle's home (HOME), as `connect` does with HOME_POSITION
    (config.qgc_plan.PlanError when it cannot be). `channel`: a lossy radio link both ways
    (module doc), seeded from `seed`; `style`: "px4" or "ardupilot". `mavlink_telemetry`
    builds and decodes every telemetry message as over a link: slower, the same samples."""
    if style not in ("px4", "ardupilot"):
        raise ValueError(f"style must be px4 or ardupilot, not {style!r}")
    if mission.plan is not None and mission.qgc_plan is not None:
        mission, _ = resolve_plan(mission, HOME)
    plant = plant or config
    onboard = onboard_vehicle(plant.vehicle, plant.plant)  # a [plant] table: its own physics
    sim = Simulation(onboard, seed=seed, noise=noise, plant=plant.plant)
    sim.schedule_faults(faults)
    vehicle = _LockstepVehicle(sim, plant, mission.stream_rate_hz, channel=channel, seed=seed,
                               style=style, mavlink=mavlink_telemetry)  # fmt: skip
    diagnosis = mission.faults.enabled
    machine = fm.FlightMachine(
        mission, config.vehicle, diagnosis=diagnosis, ardupilot=style == "ardupilot"
    )
    if diagnosis and pipeline is None:
        pipeline = FaultPipeline(config.vehicle, settings=config.fdd)
    pipeline = pipeline if diagnosis else None
    result = FlightResult(fm.Outcome.TIMED_OUT, "did not finish", legs=machine.legs)
    waiting: list = []  # fault events the machine does not take yet (it queues them, as live)
    _perform(vehicle, machine.start(vehicle.tick()), result)
    substeps = _substeps(TICK_S)
    while not machine.finished and sim.t_s < _LIMIT_S:
        # Substeps at which nothing is due are simulated with the one before, in one advance()
        # call: the plant takes the same steps, the vehicle does nothing at them.
        pending: list[float] = []
        for step_s in substeps:
            if pending and not vehicle.quiet_until(sim.t_s + sum(pending)):
                sim.advance(*pending)
                pending = []
            if not pending:
                _exchange(vehicle, pipeline, result, waiting)
            pending.append(step_s)
        sim.advance(*pending)
        tick = vehicle.tick()
        while waiting and machine.accepts_faults:
            _perform(vehicle, machine.on_fault(waiting.pop(0), tick), result)
        _perform(vehicle, machine.on_tick(tick), result)
    result.t_end_s = sim.t_s
    return result


def _exchange(vehicle: _LockstepVehicle, pipeline: FaultPipeline | None, result: FlightResult,
              waiting: list) -> None:  # fmt: skip
    """What passes between the GCS and the vehicle now: a setpoint up, telemetry down into the
    fault pipeline, its events reported and the fault events kept for the machine."""
    vehicle.stream()
    vehicle.receive_setpoints()
    for sample in vehicle.samples():
        for record in pipeline.feed(sample) if pipeline else ():
            fields = {k: v for k, v in record.items() if k not in ("event", "t_vehicle_s")}
            _emit(result, record.get("t_vehicle_s") or vehicle.sim.t_s, record["event"], **fields)
            typed = fault_event(record)
            if typed is not None:
                waiting.append(typed)


def _substeps(tick_s: float) -> list[float]:
    """A tick in 10 ms steps (the SITL loop's own), so 50 Hz streams fall on their times."""
    n = max(1, round(tick_s / 0.01))
    return [tick_s / n] * n


def _perform(vehicle: _LockstepVehicle, actions: list[fm.Action], result: FlightResult) -> None:
    for action in actions:
        vehicle.perform(action, result)


__all__ = ["FlightResult", "fly_mission"]
