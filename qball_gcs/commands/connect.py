"""`qball-gcs connect URL`: fly a mission over MAVLink, logging the session as it goes.

Exit codes: 0 mission complete, 2 bad input or no vehicle, 3 mission infeasible (refused before
arming), 4 link lost, 130 / 143 interrupted by Ctrl-C / SIGTERM (after the exit action).
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

from qball_gcs.events import EventLog
from qball_gcs.io.link import Link, LinkError, parse_url
from qball_gcs.io.modes import Mode
from qball_gcs.io.tlog import TlogWriter
from qball_gcs.io.vehicle import Vehicle, VehicleError
from qball_gcs.mission import load_mission
from qball_gcs.service import Interrupted, LinkLost, MissionRefused, MissionRunner

EXIT_OK, EXIT_USAGE, EXIT_INFEASIBLE, EXIT_LINK_LOST = 0, 2, 3, 4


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
        "--mission", default="fig1a", metavar="FILE", help="mission TOML file or name (fig1a)"
    )
    parser.add_argument("--json-events", action="store_true", help="one JSON object per line")
    parser.add_argument(
        "--log-dir", type=Path, default=Path("logs"), help="where the session tlog goes (logs/)"
    )
    parser.add_argument("--no-log", action="store_true", help="write no session log")
    parser.add_argument(
        "--timeout", type=float, default=15.0, metavar="S", help="wait this long for a heartbeat"
    )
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


def open_session_log(log_dir: Path, enabled: bool) -> tuple[TlogWriter | None, Path | None]:
    if not enabled:
        return None, None
    try:
        log_dir.mkdir(parents=True, exist_ok=True)
        stem = log_dir / time.strftime("session-%Y%m%d-%H%M%S")
        return TlogWriter(stem.with_suffix(".tlog")), stem.with_suffix(".events.jsonl")
    except OSError as exc:
        raise LinkError(f"{log_dir}: cannot write the session log: {exc.strerror or exc}") from None


def _raise_interrupted(signum, _frame):
    raise Interrupted(signal.Signals(signum).name)


def run(args) -> int:
    from qball_gcs.cli import UserError

    url = _parsed(args.url)
    mission, config = load_mission(args.mission)
    if args.backend == "mavsdk":
        from qball_gcs.io.mavsdk_backend import fly_with_mavsdk

        return fly_with_mavsdk(url, mission, config, args)
    tlog, events_path = open_session_log(args.log_dir, not args.no_log)
    events = EventLog(json_lines=args.json_events, file=events_path)
    tap = (lambda message, _outgoing: tlog.write_message(message)) if tlog else None
    previous = signal.signal(signal.SIGTERM, _raise_interrupted)
    link = vehicle = None
    try:
        link = Link(url, tap=tap)
        vehicle = Vehicle.connect(link, args.timeout)
        events.attach_clock(vehicle.clock)
        events.emit("connected", url=str(url), vehicle=vehicle.identity.name,
                    system_id=vehicle.identity.system_id,
                    log=str(tlog.path) if tlog else None)  # fmt: skip
        runner = MissionRunner(vehicle, mission, config, events, on_exit=Mode(args.on_exit))
        legs = runner.run()
        events.emit("mission_complete", legs=[
            {"settling_time_s": leg.settling_time_s, "binding": leg.binding, "error_m": leg.error_m}
            for leg in legs
        ], bad_packets=link.bad_packets)  # fmt: skip
        return EXIT_OK
    except MissionRefused as exc:
        events.emit("error", message=str(exc))
        return EXIT_INFEASIBLE
    except LinkLost as exc:
        events.emit("error", message=str(exc))
        return EXIT_LINK_LOST
    except (LinkError, VehicleError) as exc:
        raise UserError(str(exc)) from None
    except (Interrupted, KeyboardInterrupt) as exc:
        name = str(exc) or "SIGINT"
        events.emit("error", message=f"interrupted ({name})")
        return 143 if name == "SIGTERM" else 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        if vehicle is not None:
            vehicle.close()
        if link is not None:
            link.close()
        if tlog is not None:
            tlog.close()
        events.close()


def _parsed(text: str):
    from qball_gcs.cli import UserError

    try:
        return parse_url(text)
    except LinkError as exc:
        raise UserError(str(exc)) from None
