"""`qball-gcs connect URL`: fly a mission over MAVLink, logging the session as it goes.

Exit codes: 0 mission complete, 2 bad input or no vehicle, 3 mission infeasible (refused before
arming), 4 link lost, 5 landed after a rotor fault left no flyable plan, 6 the vehicle left
OFFBOARD / GUIDED (a pilot took over), 130 / 143 interrupted by Ctrl-C / SIGTERM (after the exit
action).

`--forward URL` (repeatable) routes the session to an operator's ground station (io/router.py);
the events a pilot must know go to it as STATUSTEXT (flight/status_texts.py) and the rotor-loss
estimate as NAMED_VALUE_FLOAT (io/operator.py).
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

from qball_gcs.config.mission import load_mission
from qball_gcs.errors import (
    EXIT_FAULT_LANDED,
    EXIT_INFEASIBLE,
    EXIT_LINK_LOST,
    EXIT_OK,
    EXIT_OVERRIDDEN,
    UserError,
)
from qball_gcs.flight.executor import (
    FaultLanded,
    FlightExecutor,
    Interrupted,
    LinkLost,
    MissionRefused,
    PilotOverride,
)
from qball_gcs.flight.fault_supervisor import FaultSupervisor
from qball_gcs.flight.status_texts import status_text
from qball_gcs.io.link import Link, LinkError, LinkUrl, parse_url
from qball_gcs.io.logs.tlog import TlogWriter
from qball_gcs.io.modes import VehicleMode
from qball_gcs.io.operator import OperatorFeed
from qball_gcs.io.router import Router
from qball_gcs.io.vehicle import Vehicle, VehicleError
from qball_gcs.shared.arguments import positive_float
from qball_gcs.shared.events import EventLog


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "connect",
        help="fly a mission over MAVLink (PX4 OFFBOARD, ArduPilot GUIDED or qball-sitl)",
        description="Connect to a vehicle, plan each leg of a mission in closed form and stream "
        "its setpoints. URL as in pymavlink / MAVProxy: udp:HOST:PORT (listen), udpout:, tcp:, "
        "tcpin:, /dev/ttyUSB0,57600.",
    )
    parser.add_argument("url", help="link URL, e.g. udp:127.0.0.1:14550")
    parser.add_argument(
        "--forward", action="append", default=[], metavar="URL",
        help="also route the vehicle's traffic to and from this link (repeatable), e.g. "
        "udpout:127.0.0.1:14550 for a ground station listening there",
    )  # fmt: skip
    parser.add_argument(
        "--mission", default="fig1a", metavar="FILE",
        help="mission TOML file or name (fig1a), or a QGroundControl .plan file",
    )  # fmt: skip
    parser.add_argument("--json-events", action="store_true", help="one JSON object per line")
    parser.add_argument(
        "--log-dir", type=Path, default=Path("logs"), help="where the session tlog goes (logs/)"
    )
    parser.add_argument("--no-log", action="store_true", help="write no session log")
    parser.add_argument(
        "--timeout", type=positive_float, default=15.0, metavar="S",
        help="wait this long for a heartbeat [s]",
    )  # fmt: skip
    parser.add_argument(
        "--ready-timeout", type=positive_float, default=120.0, metavar="S",
        help="wait this long for the vehicle's position estimate (GPS fix, EKF) before arming [s]",
    )  # fmt: skip
    parser.add_argument(
        "--on-exit",
        choices=["land", "hold"],
        default="land",
        help="what to command on Ctrl-C / SIGTERM while flying (default land)",
    )
    parser.add_argument(
        "--backend",
        choices=["pymavlink", "mavsdk"],
        default="pymavlink",
        help="mavsdk: fly through MAVSDK's offboard plugin (PX4-style vehicles)",
    )
    parser.set_defaults(run=run)


def open_session_log(
    log_dir: Path, enabled: bool, *, tlog: bool = True
) -> tuple[TlogWriter | None, Path | None]:
    """(tlog writer, events file path) for a new session, or (None, None) when disabled."""
    if not enabled:
        return None, None
    try:
        log_dir.mkdir(parents=True, exist_ok=True)
        stem = log_dir / time.strftime("session-%Y%m%d-%H%M%S")
        writer = TlogWriter(stem.with_suffix(".tlog")) if tlog else None
        return writer, stem.with_suffix(".events.jsonl")
    except OSError as exc:
        raise LinkError(f"{log_dir}: cannot write the session log: {exc.strerror or exc}") from None


def _raise_interrupted(signum, _frame):
    raise Interrupted(signal.Signals(signum).name)


def run(args) -> int:
    url = _parsed(args.url)
    forward_urls = [_parsed(text) for text in args.forward]
    mission, config = load_mission(args.mission)
    if args.backend == "mavsdk":
        if forward_urls:
            raise UserError("--forward needs the pymavlink backend (MAVSDK owns its link)")
        return fly_with_mavsdk(url, mission, config, args)
    router = _opened_router(forward_urls, url)
    tlog, events_path = open_session_log(args.log_dir, not args.no_log)
    events = EventLog(json_lines=args.json_events, file=events_path)
    tap = (lambda message, _outgoing: tlog.write_message(message)) if tlog else None
    opened: list[Link] = []
    reached: list[Vehicle] = []
    operators: list[OperatorFeed] = []

    def open_vehicle() -> Vehicle:
        mirror = router.broadcast if router.forwards else None
        opened.append(Link(url, tap=tap, mirror=mirror))
        router.start(opened[0].relay)
        operators.append(OperatorFeed(opened[0]))
        events.subscribe(lambda record: _tell(operators[0], record))
        reached.append(Vehicle.connect(opened[0], args.timeout, companion=bool(router.forwards)))
        return reached[0]

    def stats() -> dict:
        link = opened[0].stats if opened else None
        counts = {"bad_packets": link.bad_packets if link else 0}
        if router.forwards:
            counts.update(router.stats(), relayed=link.relayed if link else 0)
        return counts

    try:
        code, _ = fly_session(
            open_vehicle, mission, config, events, url=url, on_exit=VehicleMode(args.on_exit),
            log=tlog.path if tlog else None, ready_timeout_s=args.ready_timeout, stats=stats,
            operator=lambda: operators[0] if operators else None,
        )  # fmt: skip
        return code
    finally:
        router.close()
        for link in opened:
            link.close()
        if tlog is not None:
            if reached:
                tlog.close()
            else:  # only our own heartbeats went out: no session to keep
                tlog.discard()
        events.close()


def fly_session(
    open_vehicle, mission, config, events: EventLog, *, url,
    on_exit: VehicleMode = VehicleMode.LAND, log: Path | None = None, make_streamer=None,
    stats=dict, ready_timeout_s: float = 120.0, operator=lambda: None,
) -> tuple[int, FlightExecutor | None]:  # fmt: skip
    """Connect (open_vehicle() -> a Vehicle-like object), fly; (exit code, the executor if it ran).

    Shared by both backends: the events, exit codes and clean-up are the same whichever library
    talks to the vehicle. make_streamer(vehicle, params, mission) supplies a SetpointStreamer;
    operator() an OperatorFeed (or None) that streams the fault estimate to the operator.
    """
    previous = signal.signal(signal.SIGTERM, _raise_interrupted)
    vehicle = executor = supervisor = feed = None
    try:
        vehicle = open_vehicle()
        events.attach_clock(vehicle.clock)
        events.emit("connected", url=str(url), vehicle=vehicle.identity.name,
                    system_id=vehicle.identity.system_id,
                    log=str(log) if log else None)  # fmt: skip
        streamer = make_streamer(vehicle, config.vehicle, mission) if make_streamer else None
        if mission.faults.enabled:
            supervisor = FaultSupervisor(
                config.vehicle, config.fdd, events, clock=vehicle.clock,
                max_speedup=mission.faults.max_speedup,
            )  # fmt: skip
            vehicle.add_listener(supervisor.on_sample)
            supervisor.start()
            feed = operator()
            if feed is not None:
                feed.follow(supervisor.latest_estimate)
        executor = FlightExecutor(vehicle, mission, config, events, on_exit=on_exit,
                                streamer=streamer, faults=supervisor,
                                ready_timeout_s=ready_timeout_s)  # fmt: skip
        legs = executor.run()
        if supervisor is not None:
            supervisor.stop()  # its last events (fdd_stopped on landing) come before the summary
        events.emit("mission_complete", legs=[
            {"settling_time_s": leg.settling_time_s, "binding": leg.binding,
             "error_m": leg.error_m, "peak_pitch_deg": leg.peak_pitch_deg}
            for leg in legs
        ], **stats())  # fmt: skip
        return EXIT_OK, executor
    except MissionRefused as exc:
        _report(events, f"mission refused: {exc}", "refused")
        return EXIT_INFEASIBLE, executor
    except LinkLost as exc:
        _report(events, f"link lost: {exc}", "link_lost")
        return EXIT_LINK_LOST, executor
    except FaultLanded as exc:
        _report(events, f"landed after a rotor fault: {exc}", "fault_landed")
        return EXIT_FAULT_LANDED, executor
    except PilotOverride as exc:
        _report(events, str(exc), "pilot_override")
        return EXIT_OVERRIDDEN, executor
    except (LinkError, VehicleError) as exc:
        raise UserError(str(exc)) from None
    except (Interrupted, KeyboardInterrupt) as exc:
        name = str(exc) or "SIGINT"
        events.emit("error", message=f"interrupted ({name})")
        return (143 if name == "SIGTERM" else 130), executor
    finally:
        signal.signal(signal.SIGTERM, previous)
        if feed is not None:
            feed.stop()
        if supervisor is not None:
            supervisor.stop()
        if vehicle is not None:
            vehicle.close()


def fly_with_mavsdk(url: LinkUrl, mission, config, args) -> int:
    """`connect --backend mavsdk`: the exit codes and events of the pymavlink backend."""
    from qball_gcs.io.mavsdk_backend import MavsdkStreamer, MavsdkVehicle  # mavsdk loads slowly

    _, events_path = open_session_log(args.log_dir, not args.no_log, tlog=False)
    events = EventLog(json_lines=args.json_events, file=events_path)
    streamers: list[MavsdkStreamer] = []

    def make_streamer(vehicle, params, m):
        streamers.append(MavsdkStreamer(vehicle, params, m.setpoint, m.stream_rate_hz))
        return streamers[0]

    def stats() -> dict:
        if not streamers:
            return {}
        return {"setpoints_sent": streamers[0].sent - streamers[0].skipped,
                "setpoints_skipped": streamers[0].skipped}  # fmt: skip

    try:
        code, _ = fly_session(
            lambda: MavsdkVehicle.connect(url, args.timeout), mission, config, events, url=url,
            on_exit=VehicleMode(args.on_exit), make_streamer=make_streamer, stats=stats,
            ready_timeout_s=args.ready_timeout,
        )  # fmt: skip
        return code
    finally:
        events.close()


def _report(events: EventLog, message: str, outcome: str) -> None:
    """An outcome that ends the session: an error event, and one line on stderr for people."""
    events.emit("error", message=message, outcome=outcome)
    print(f"qball-gcs: error: {message}", file=sys.stderr, flush=True)


def _tell(operator: OperatorFeed, record: dict) -> None:
    """EventLog listener: the events a pilot must know, as STATUSTEXT to the operator's GCS."""
    said = status_text(record)
    if said is not None:
        operator.say(*said)


def _opened_router(urls: list[LinkUrl], vehicle_url: LinkUrl) -> Router:
    try:
        return Router.open(urls, vehicle_url)
    except LinkError as exc:
        raise UserError(str(exc)) from None


def _parsed(text: str):
    try:
        return parse_url(text)
    except LinkError as exc:
        raise UserError(str(exc)) from None
