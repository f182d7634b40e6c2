"""`qball-gcs demo`: start the included SITL on a free loopback port, fly one of the paper's
experiments through the same flight executor as `connect`, show progress, plot, summarise.

Scenarios: `fig1a` (the 1.5 m leg under a 10 deg pitch limit) and `fig2` (the same leg with rotor
2 losing 40 % at 31.5 s: detection, hold, identification, re-plan; the plot adds 1 - w_i).

The SITL runs in its own process group, so a Ctrl-C reaches only this process: the executor then
commands its exit action (land) and the SITL is stopped afterwards, whatever happened.
Exit codes as for `connect`: 0 complete, 2 bad input or no vehicle, 3 infeasible, 4 link lost,
130 interrupted.
"""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from qball_gcs.cli.connect import fly_session, open_session_log
from qball_gcs.errors import EXIT_OK, UserError
from qball_gcs.shared.arguments import positive_float

_STATUS_PERIOD_S = 0.25


@dataclass(frozen=True)
class Scenario:
    mission: str
    speedup: float
    config: str | None = None  # the SITL's vehicle preset, when not the mission's
    fault: tuple[int, float, float] | None = None  # rotor, loss w, simulated time [s]

    @property
    def sitl_args(self) -> tuple[str, ...]:
        args = ("--config", self.config) if self.config else ()
        if self.fault:
            rotor, w, t_s = self.fault
            args += ("--fault", f"{rotor}:{w:g}@{t_s:g}")
        return args


SCENARIOS = {
    "fig1a": Scenario("fig1a", 5.0),
    "fig2": Scenario("fig2", 2.0, "paper_fig1", (2, 0.4, 31.5)),
}
_SITL_STOP_TIMEOUT_S = 5.0


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "demo",
        help="fly the paper's Fig 1(a) leg on the included SITL and plot it",
        description="Start qball-sitl on a free loopback UDP port, fly a mission (Fig 1(a) by "
        "default) with streamed flatness setpoints, plot desired vs measured and print a summary.",
    )
    parser.add_argument(
        "--scenario", choices=sorted(SCENARIOS), default="fig1a", help="which experiment (fig1a)"
    )
    parser.add_argument(
        "--mission", metavar="FILE", help="fly this mission (TOML or QGC .plan) instead"
    )
    parser.add_argument(
        "--speedup", type=positive_float, help="SITL speed-up (default 5; 2 for fig2, whose fault "
        "diagnosis must keep up with the telemetry)",
    )  # fmt: skip
    parser.add_argument("--style", choices=["px4", "ardupilot"], default="px4")
    parser.add_argument(
        "--plot", type=Path, metavar="OUT", help="PNG to write (default demo_SCENARIO.png)"
    )
    parser.add_argument("--log-dir", type=Path, help="also write the session tlog there")
    parser.add_argument("--json-events", action="store_true", help="events as JSON lines")
    parser.add_argument(
        "--timeout", type=positive_float, default=60.0, metavar="S",
        help="wait this long for the SITL [s]",
    )
    parser.set_defaults(run=run)


def free_udp_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]


class SitlProcess:
    """`qball-sitl` as a child process sending to one loopback port; always stopped by stop()."""

    def __init__(self, port: int, speedup: float, style: str, extra: tuple[str, ...] = ()):
        self._stderr = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 (closed in stop)
        command = [
            sys.executable, "-m", "sitl.cli", "--speedup", f"{speedup:g}", "--style", style,
            "--out", f"udpout:127.0.0.1:{port}", *extra,
        ]  # fmt: skip
        self.proc = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=self._stderr, start_new_session=True
        )

    def failure(self) -> str | None:
        """Why the SITL exited already, or None while it runs."""
        if self.proc.poll() is None:
            return None
        self._stderr.seek(0)
        lines = [line.strip() for line in self._stderr.read().splitlines() if line.strip()]
        return f"qball-sitl exited ({self.proc.returncode}): {lines[-1] if lines else 'no output'}"

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=_SITL_STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._stderr.close()


class ProgressDisplay:
    """Events and a live status line on stderr; plain lines only when stderr is not a TTY."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.live = bool(getattr(self.stream, "isatty", lambda: False)())
        self._lock = threading.Lock()
        self._status = ""

    def write(self, text: str) -> None:  # EventLog's stream
        with self._lock:
            if self.live and self._status:
                self.stream.write("\r\033[K")
            self.stream.write(text)
            if self.live and self._status and text.endswith("\n"):
                self.stream.write(self._status)
            self.stream.flush()

    def flush(self) -> None:
        self.stream.flush()

    def status(self, line: str) -> None:
        if not self.live:
            return
        with self._lock:
            self._status = line
            self.stream.write("\r\033[K" + line)
            self.stream.flush()

    def clear(self) -> None:
        with self._lock:
            if self.live and self._status:
                self.stream.write("\r\033[K")
                self.stream.flush()
            self._status = ""


def status_line(vehicle, events) -> str:
    """leg, vehicle time, position (NED) and pitch, from the latest samples."""
    import math

    from qball_gcs.core.telemetry import AttitudeSample

    legs = [e["leg"] for e in events.history if e["event"] == "leg_started"]
    position, attitude = vehicle.position(), vehicle.latest(AttitudeSample)
    parts = [legs[-1] if legs else "ground", f"t {vehicle.clock.now():7.2f} s"]
    if position is not None:
        parts.append(
            f"N {position.north_m:+.2f} E {position.east_m:+.2f} h {-position.down_m:.2f} m"
        )
    if attitude is not None:
        parts.append(f"pitch {math.degrees(attitude.pitch_rad):+5.1f} deg")
    return " | ".join(parts)


def run(args) -> int:
    scenario = SCENARIOS[args.scenario]
    args.speedup = scenario.speedup if args.speedup is None else args.speedup
    args.plot = args.plot or Path(f"demo_{args.scenario}.png")
    if not 0 < args.speedup <= 50:
        raise UserError(f"--speedup {args.speedup:g}: must be in (0, 50]")
    from qball_gcs.config.mission import load_mission

    mission, config = load_mission(args.mission or scenario.mission)
    _check_writable(args.plot)  # before flying, not after
    display = ProgressDisplay()
    try:
        return _fly(args, mission, config, display)
    finally:
        display.clear()


def _check_writable(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        existed = path.exists()
        with path.open("ab"):
            pass
        if not existed:
            path.unlink()
    except OSError as exc:
        raise UserError(f"--plot {path}: cannot write: {exc.strerror or exc}") from None


def _fly(args, mission, config, display: ProgressDisplay) -> int:
    from qball_gcs.io.link import Link, parse_url
    from qball_gcs.shared.events import EventLog

    tlog, events_path = open_session_log(args.log_dir, args.log_dir is not None)
    events = EventLog(json_lines=args.json_events, stream=display, file=events_path)
    tap = (lambda message, _outgoing: tlog.write_message(message)) if tlog else None
    port = free_udp_port()
    url = parse_url(f"udpin:127.0.0.1:{port}")
    link = Link(url, tap=tap)  # listening before the SITL sends its first packet
    sitl = SitlProcess(port, args.speedup, args.style, SCENARIOS[args.scenario].sitl_args)
    stop_status = threading.Event()

    def open_vehicle():
        vehicle = _connect(link, sitl, args.timeout)
        threading.Thread(
            target=_show_status, args=(display, vehicle, events, stop_status), daemon=True
        ).start()
        return vehicle

    try:
        code, executor = fly_session(
            open_vehicle, mission, config, events, url=url, log=tlog.path if tlog else None
        )
        stop_status.set()
        display.clear()
        if code == EXIT_OK:
            mission = executor.mission  # a QGC plan's, resolved against the vehicle's home
            plot_path = _plot(executor, mission, config, args.plot, SCENARIOS[args.scenario],
                              events.history)
            print(summary(executor.legs, mission, plot_path, events.history))
        return code
    finally:
        stop_status.set()
        link.close()
        sitl.stop()
        if tlog is not None:
            tlog.close()
        events.close()


def _connect(link, sitl: SitlProcess, timeout_s: float):
    """Wait for the SITL's first heartbeat (it loads its plant first); fail fast if it dies."""
    from qball_gcs.io.vehicle import Vehicle, VehicleError

    deadline = time.monotonic() + timeout_s
    while True:
        failure = sitl.failure()
        if failure:
            raise VehicleError(failure)
        try:
            return Vehicle.connect(link, min(2.0, max(deadline - time.monotonic(), 0.1)))
        except VehicleError:
            if time.monotonic() >= deadline:
                raise


def _show_status(display, vehicle, events, stop: threading.Event) -> None:
    while not stop.wait(_STATUS_PERIOD_S):
        with contextlib.suppress(Exception):  # a status line must never stop the flight
            display.status(status_line(vehicle, events))


def _plot(executor, mission, config, path: Path, scenario: Scenario, history) -> Path:
    from qball_gcs.plots.figures import (
        FigureLimits,
        effectiveness_panels,
        leg_window,
        plot_flight,
    )

    first, record = executor.legs[0], executor.record
    end_s = max((s.t_vehicle_s for s in record.positions[-1:]), default=first.started_at_s)
    markers = figure_markers(history, scenario.fault)
    panels = ()
    trace = executor.faults.pipeline.estimates() if executor.faults is not None else None
    if trace is not None and len(trace.t_vehicle_s) and scenario.fault:
        alarm = next((e for e in history if e["event"] == "fault_detected"), None)
        isolated = None if alarm is None else (alarm["rotor"], alarm["t_vehicle_s"])
        panels = effectiveness_panels(trace, end_s=record.landing_at_s, isolated=isolated)
    return plot_flight(
        record, config.vehicle, path, title=figure_title(mission, executor.legs, history),
        window_s=leg_window(first.started_at_s, record.landing_at_s, end_s),
        limits=FigureLimits(mission.limits.theta_max_deg, mission.limits.u_max),
        markers=markers, peak_note=peak_note(first), extra_panels=panels,
        losses=[(e["t_vehicle_s"], tuple(e["loss"])) for e in history
                if e["event"] == "replanned" and e.get("loss")],
    )  # fmt: skip


def figure_title(mission, legs, history) -> str:
    """What was flown and what limited it; after a fault, the re-planned leg too."""
    first = legs[0]
    count = f"{len(mission.legs)} leg{'s' if len(mission.legs) != 1 else ''}"
    title = (
        f"{mission.name}: {count} at {mission.altitude_m:g} m above home, "
        f"t_s = {first.settling_time_s:.2f} s ({first.binding or 'no limit'} binds)"
    )
    replanned = [e for e in history if e["event"] == "replanned" and "healthy_settling_time_s" in e]
    if replanned:
        last = replanned[-1]
        title += (
            f"\nafter the fault: re-planned t_s = {last['settling_time_s']:.2f} s "
            f"({last.get('binding') or 'no limit'} binds; healthy would be "
            f"{last['healthy_settling_time_s']:.2f} s)"
        )
    return title


def peak_note(leg) -> str:
    """The plan's peak pitch against the flown one (a controller overshoots a little)."""
    planned = leg.planned_peak_pitch_deg
    flown = leg.peak_pitch_deg
    if planned is None or flown is None:
        return ""
    return f"peak |pitch|: planned {planned:.2f} deg, flown {flown:.2f} deg"


def figure_markers(history, fault: tuple[int, float, float] | None) -> list:
    """Fault injected (when the scenario knows it), detected, identified, re-planned."""
    from qball_gcs.plots.figures import Marker

    markers = []
    if fault is not None:
        rotor, w, t_s = fault
        markers.append(Marker(t_s, f"rotor {rotor} loses {w:.0%}", "black"))
    styles = {
        "fault_detected": ("detected rotor {rotor}", "tab:red"),
        "fault_identified": ("w{rotor} = {w:.2f}", "tab:purple"),
        "replanned": ("re-planned", "tab:green"),
    }
    for record in history:
        style = styles.get(record["event"])
        if style is not None and record.get("t_vehicle_s") is not None:
            fields = {k: v for k, v in record.items() if k in ("rotor", "w")}
            markers.append(Marker(record["t_vehicle_s"], style[0].format(**fields), style[1]))
    return markers


def summary(legs, mission, plot_path: Path, history=()) -> str:
    lines = [f"{mission.name}: mission complete"]
    for record in history:
        if record["event"] in ("fault_detected", "fault_identified", "decision", "replanned"):
            details = {k: v for k, v in record.items() if k not in ("event", "t_s")}
            lines.append(f"  {record['event']}: {details}")
    for number, leg in enumerate(legs, 1):
        peak = f"{leg.peak_pitch_deg:.2f} deg" if leg.peak_pitch_deg is not None else "n/a"
        error = f"{leg.error_m * 100:.1f} cm" if leg.error_m is not None else "n/a"
        lines.append(
            f"  leg {number}: settling time {leg.settling_time_s:.2f} s, binding "
            f"{leg.binding or 'none'}, peak measured pitch {peak}, final error {error}"
        )
    lines.append(f"  plot: {plot_path}")
    return "\n".join(lines)
