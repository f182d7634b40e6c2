"""`qball-sitl`: run a simulated Qball-X4 that MAVLink ground stations and companions can fly.

By default it sends to udp 127.0.0.1:14550 (ground station) and 127.0.0.1:14540 (offboard API)
and answers whoever talks back, as PX4 SITL does. `--out` replaces the defaults; an
`udpin:HOST:PORT` URL makes it listen instead (it answers the last peer heard).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from qball_gcs.config.vehicle import ConfigError, load_vehicle_config
from qball_gcs.shared.arguments import OneLineParser, positive_float
from qball_gcs.shared.events import EventLog
from sitl.plant import options as plant_options
from sitl.plant.faults import FaultSchedule, FaultSpecError
from sitl.plant.options import PlantOptionError
from sitl.vehicle.link import (
    LinkUrlError,
    SigningKeyError,
    UdpLink,
    load_signing_key,
    parse_link_url,
)
from sitl.vehicle.modes import Style
from sitl.vehicle.params import ParamError
from sitl.vehicle.server import SitlOptions, SitlServer

DEFAULT_OUTS = ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540")


class UsageError(Exception):
    """Something the user asked for that cannot be done; one line for stderr."""


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="qball-sitl",
        description="Simulated Qball-X4 speaking MAVLink like PX4 or ArduPilot.",
        epilog="Faults: ROTOR:W@T_S, e.g. 2:0.4@31.5 (rotor 2 loses 40 % at 31.5 s simulated). "
        "Over MAVLink: MAV_CMD_INJECT_FAILURE unit 101 (needs SYS_FAILURE_EN=1), type 1 off, "
        "0 ok, 5 partial with param4 = loss w; or parameters SIM_ENGINE_FAIL (rotor bitmask) "
        "and SIM_ENGINE_MUL (thrust multiplier).",
    )
    parser.add_argument("--config", default="qball_x4", help="vehicle preset or TOML file")
    parser.add_argument(
        "--style", choices=[s.value for s in Style], default=Style.PX4.value,
        help="autopilot to behave as: PX4 (OFFBOARD; streams its telemetry unasked) or ArduCopter "
        "(GUIDED; only HEARTBEAT until asked with REQUEST_DATA_STREAM or SET_MESSAGE_INTERVAL)",
    )  # fmt: skip
    parser.add_argument(
        "--speedup", type=positive_float, default=1.0, help="simulated s per wall s"
    )
    parser.add_argument(
        "--out", action="append", metavar="URL",
        help="udpout:HOST:PORT or udpin:HOST:PORT, repeatable (default: udpout to "
        + " and ".join(u.removeprefix("udpout:") for u in DEFAULT_OUTS) + ")",
    )  # fmt: skip
    parser.add_argument(
        "--fault", action="append", default=[], metavar="ROTOR:W@T_S",
        help="rotor ROTOR (1..4) loses W (0..1] of its thrust at T_S simulated seconds; repeatable",
    )  # fmt: skip
    parser.add_argument(
        "--estimator-delay", type=float, default=0.0, metavar="S",
        help="the position estimate becomes valid S simulated seconds after start, as a real "
        "vehicle's GPS / EKF: until then arming is refused (PX4: temporarily rejected, "
        "'Preflight Fail'; ArduPilot, in the modes that need a position such as GUIDED: failed, "
        "'Arm: Need Position Estimate'), the estimator flags say why and, ArduPilot style, no "
        "position is sent",
    )  # fmt: skip
    parser.add_argument(
        "--home-ned", type=_ned_triple, default=(0.0, 0.0, 0.0), metavar="N,E,D",
        help="where home (the vehicle at power-on) sits in the local NED frame [m]: "
        "real autopilots' local origin is rarely home (PX4: z = +1.98 m seen)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="sensor noise seed")
    parser.add_argument(
        "--physics-hz", type=positive_float, default=1000.0, help="physics steps per simulated s"
    )
    parser.add_argument("--sysid", type=int, default=1, help="MAVLink system id")
    parser.add_argument(
        "--signing-key", metavar="HEX|FILE",
        help="require MAVLink 2 signing with this key (64 hex digits, or a file; default: none)",
    )  # fmt: skip
    parser.add_argument(
        "--param", action="append", default=[], type=_param_pair, metavar="NAME=VALUE",
        help="set a vehicle parameter at start, as a GCS's PARAM_SET would (e.g. FS_GCS_ENABLE=1); "
        "repeatable",
    )  # fmt: skip
    parser.add_argument("--json-events", action="store_true", help="JSON lines on stdout")
    plant_options.add_arguments(parser)
    return parser


def _ned_triple(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(part) for part in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(abs(v) <= 1000.0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected N,E,D in metres, e.g. 1.0,-2.0,1.5")
    return values


def _param_pair(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = None
    if not sep or not name.strip() or number is None:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE, e.g. FS_GCS_ENABLE=1")
    return name.strip().upper(), number


def _check(args) -> None:
    if not 0.0 <= args.estimator_delay <= 3600.0:
        raise UsageError(f"--estimator-delay {args.estimator_delay}: must be in 0..3600 s")
    if not (args.speedup > 0 and args.speedup <= 1000):
        raise UsageError(f"--speedup {args.speedup}: must be in (0, 1000]")
    if not 1 <= args.sysid <= 255:
        raise UsageError(f"--sysid {args.sysid}: must be 1..255")
    if not 100 <= args.physics_hz <= 20000:
        raise UsageError(f"--physics-hz {args.physics_hz}: must be in 100..20000")


def _open_links(urls, sysid: int, key: bytes | None) -> list[UdpLink]:
    links = []
    try:
        for index, url in enumerate(urls):
            links.append(UdpLink(url, sysid, 1, key, link_id=index))
    except OSError as exc:
        for link in links:
            link.close()
        raise UsageError(f"{urls[len(links)]}: cannot open: {exc.strerror or exc}") from None
    return links


def make_server(args, events: EventLog) -> SitlServer:
    """Everything the command line asks for, validated, as a ready-to-run server."""
    _check(args)
    try:
        config = load_vehicle_config(args.config)
        plant = plant_options.plant_from_args(config.plant, args)
        vehicle = plant_options.onboard_vehicle(config.vehicle, plant)
        faults = FaultSchedule.parse(args.fault)
        urls = [parse_link_url(text) for text in (args.out or DEFAULT_OUTS)]
        key = load_signing_key(args.signing_key) if args.signing_key else None
    except (ConfigError, FaultSpecError, LinkUrlError, SigningKeyError, PlantOptionError) as exc:
        raise UsageError(str(exc)) from None
    from sitl.plant.simulation import (
        Simulation,  # numba and scipy: only once the arguments are good
    )

    # Load (or compile) the plant's numba kernel now, so heartbeats never stall behind it.
    try:
        Simulation(vehicle, physics_hz=args.physics_hz, plant=plant).advance(1 / args.physics_hz)
    except ValueError as exc:  # a plant the physics rate cannot carry (vibration band)
        raise UsageError(str(exc)) from None
    links = _open_links(urls, args.sysid, key)
    sim = Simulation(vehicle, physics_hz=args.physics_hz, seed=args.seed, plant=plant)
    options = SitlOptions(
        Style(args.style), args.speedup, args.physics_hz, args.sysid,
        estimator_ready_s=args.estimator_delay, home_ned_m=args.home_ned,
        params=tuple(args.param),
    )  # fmt: skip
    try:
        return SitlServer(sim, vehicle, links, options, events, faults)
    except ParamError as exc:
        for link in links:
            link.close()
        raise UsageError(f"--param: {exc}") from None


def _describe(server: SitlServer) -> list[dict]:
    return [
        {"url": str(link.url), "local_port": link.local_address[1], "signed": link.signed}
        for link in server.links
    ]


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    events = EventLog(json_lines=True, quiet=not args.json_events)
    stop = threading.Event()

    def request_stop(_signum, _frame):
        stop.set()

    # Before the (slow) set-up, so that an early Ctrl-C ends cleanly too.
    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    try:
        server = make_server(args, events)
    except UsageError as exc:
        print(f"qball-sitl: {exc}", file=sys.stderr)
        return 2
    links = _describe(server)
    events.emit_at("started", 0.0, style=args.style, speedup=args.speedup, links=links)
    where = ", ".join(f"{item['url']} (from port {item['local_port']})" for item in links)
    print(f"qball-sitl: {args.style} style, speed-up {args.speedup:g}x, {where}", file=sys.stderr)
    try:
        stats = server.run(stop)
    finally:
        server.close()
    events.emit_at("stopped", server.sim.t_s, **stats.as_dict())
    print(
        f"qball-sitl: stopped at t={server.sim.t_s:.3f} s; messages {stats.received}, "
        f"malformed {stats.malformed}, unknown {stats.unknown}, "
        f"unsigned rejected {stats.unsigned_rejected}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
