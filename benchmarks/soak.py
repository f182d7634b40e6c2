"""Soak: `qball-gcs connect` flies hours of simulated legs against `qball-sitl`; does its RSS grow?

    python benchmarks/soak.py                         # 2 h simulated at 8x (15 min wall)
    python benchmarks/soak.py --sim-hours 0.3 --speedup 3   # diagnosis on (it stands aside > 3x)
    python benchmarks/soak.py --source ../other-checkout    # the same soak on another version

Both programs run as installed, over UDP on loopback: `qball-sitl --speedup N` sends to a free
port and `connect` listens there, flying one mission of many legs (1.5 m north, back, east, back,
... at 0.3 m, written to a temporary folder) and writing its session tlog as usual. The connect
process's RSS (/proc/PID/status VmRSS) is sampled every `--every` wall seconds beside the
vehicle time its events carry. Reported: RSS when the first leg starts (start-up done: imports,
compiled model, every leg planned), at the end and at most; the growth from the first leg to the
end; and the slope of a straight line through RSS against vehicle time, in MB per flight hour,
over the whole flight and after its first 10 minutes (by then the flight record's bounded
series have filled their budgets, a few MB). ArduPilot style by default: its GUIDED mode has no
offboard-loss failsafe, so a setpoint made late by a loaded machine does not end the soak.
`--source DIR` puts DIR first on PYTHONPATH of both processes (the same soak on a checkout of
another version, e.g. before a change).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

LEG_PATTERN = ((-1.5, 0.0), (0.0, 0.0), (0.0, 1.5), (0.0, 0.0))  # (north_m, east_m) from home
WARM_UP_S = 600.0  # vehicle seconds after the first leg: the records' budgets are full by then
LEG_S = 8.4  # one leg's simulated time, as flown (5.5 s settling, settle_s): sizes the mission


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def write_mission(path: Path, legs: int) -> None:
    lines = ['name = "soak"', 'vehicle = "qball_x4"', "altitude_m = 0.3", "settle_s = 3.0",
             "stream_rate_hz = 50", "", "[limits]", "theta_max_deg = 10.0", "phi_max_deg = 10.0",
             "u_max = 0.05", ""]  # fmt: skip
    for k in range(legs):
        north, east = LEG_PATTERN[k % len(LEG_PATTERN)]
        lines += ["[[legs]]", f"north_m = {north}", f"east_m = {east}", ""]
    path.write_text("\n".join(lines))


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


class Events:
    """Reads connect's JSON events: the latest vehicle time, legs started and done, the end."""

    def __init__(self, stream):
        self.t_vehicle_s: float | None = None
        self.first_leg_s: float | None = None
        self.legs_done = 0
        self.legs: set[str] = set()
        self.max_error_m = 0.0  # a flight gone wrong (a stalled stream at speed-up) shows here
        self.last: dict = {}
        self.kinds: dict[str, int] = {}
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            try:
                event = json.loads(line)
            except ValueError:
                continue
            name = event.get("event")
            self.kinds[name] = self.kinds.get(name, 0) + 1
            if event.get("t_vehicle_s") is not None:
                self.t_vehicle_s = event["t_vehicle_s"]
            if name == "leg_started" and self.first_leg_s is None:
                self.first_leg_s = time.monotonic()
            if name == "leg_done" and event.get("leg") not in self.legs:
                self.legs.add(event.get("leg"))  # once per leg (the first report of it)
                self.legs_done += 1
                self.max_error_m = max(self.max_error_m, event.get("error_m") or 0.0)
            self.last = event


def slope_mb_per_h(samples: list[tuple[float, float, float]]) -> float | None:
    """Least-squares slope of RSS [MB] against vehicle time [h] (samples: wall, t_vehicle, rss)."""
    pts = [(t / 3600.0, r) for _, t, r in samples if t is not None]
    if len(pts) < 3:
        return None
    n = len(pts)
    mean_t = sum(t for t, _ in pts) / n
    mean_r = sum(r for _, r in pts) / n
    var = sum((t - mean_t) ** 2 for t, _ in pts)
    if var == 0:
        return None
    return sum((t - mean_t) * (r - mean_r) for t, r in pts) / var


def load_average() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def soak(args) -> dict:
    env = dict(os.environ)
    if args.source:
        first = str(Path(args.source).resolve())
        env["PYTHONPATH"] = first + os.pathsep + env.get("PYTHONPATH", "")
    legs = max(4, math.ceil(args.sim_hours * 3600.0 / LEG_S))
    port = free_udp_port()
    with tempfile.TemporaryDirectory(prefix="soak-") as tmp:
        mission = Path(tmp) / "soak.toml"
        write_mission(mission, legs)
        sitl = subprocess.Popen(
            [sys.executable, "-m", "sitl.cli", "--speedup", str(args.speedup),
             "--style", args.style, "--out", f"udpout:127.0.0.1:{port}"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        gcs = subprocess.Popen(
            [sys.executable, "-m", "qball_gcs", "connect", f"udp:127.0.0.1:{port}",
             "--mission", str(mission), "--json-events", "--log-dir", str(Path(tmp) / "logs")],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        )  # fmt: skip
        events = Events(gcs.stdout)
        samples: list[tuple[float, float | None, float]] = []
        at_first_leg: float | None = None
        started = time.monotonic()
        wall_limit_s = args.sim_hours * 3600.0 / args.speedup * 2.0 + 300.0
        load_before = load_average()
        try:
            while gcs.poll() is None and time.monotonic() - started < wall_limit_s:
                rss = rss_mb(gcs.pid)
                if rss is not None:
                    if events.first_leg_s is not None:
                        if at_first_leg is None:
                            at_first_leg = rss
                        samples.append((time.monotonic() - started, events.t_vehicle_s, rss))
                    if args.verbose and len(samples) % 6 == 1:
                        print(f"  {time.monotonic() - started:7.0f} s wall, vehicle "
                              f"{events.t_vehicle_s} s, legs {events.legs_done}, {rss:.1f} MB",
                              file=sys.stderr)  # fmt: skip
                time.sleep(args.every)
        finally:
            for proc in (gcs, sitl):
                if proc.poll() is None:
                    proc.terminate()
            for proc in (gcs, sitl):
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    proc.kill()
    flown = [s for s in samples if s[1] is not None]
    t_first = flown[0][1] if flown else None
    t_last = flown[-1][1] if flown else None
    return {
        "source": args.source or "installed",
        "speedup": args.speedup,
        "style": args.style,
        "legs_planned": legs,
        "legs_done": events.legs_done,
        "max_leg_error_m": round(events.max_error_m, 4),
        "exit": gcs.returncode,
        "last_event": events.last.get("event"),
        "vehicle_s_flown": None if t_first is None else round(t_last - t_first, 1),
        "wall_s": round(time.monotonic() - started, 1),
        "rss_first_leg_mb": None if at_first_leg is None else round(at_first_leg, 1),
        "rss_end_mb": round(flown[-1][2], 1) if flown else None,
        "rss_peak_mb": round(max(r for *_, r in flown), 1) if flown else None,
        "growth_mb": round(flown[-1][2] - at_first_leg, 1) if flown else None,
        "slope_mb_per_flight_h": (lambda s: None if s is None else round(s, 1))(
            slope_mb_per_h(flown)
        ),
        # after the first 10 flight minutes: the bounded records have filled their budgets
        "slope_after_10_min_mb_per_flight_h": (lambda s: None if s is None else round(s, 1))(
            slope_mb_per_h([x for x in flown if x[1] - t_first >= WARM_UP_S])
        ),
        "samples": len(flown),
        "load_before": load_before,
        "load_after": load_average(),
        "events": events.kinds,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-hours", type=float, default=2.0, help="simulated flight [h]")
    parser.add_argument("--speedup", type=float, default=8.0, help="qball-sitl speed-up")
    parser.add_argument(
        "--style",
        default="ardupilot",
        choices=("px4", "ardupilot"),
        help="autopilot style (ArduPilot's GUIDED has no offboard-loss "
        "failsafe, so a loaded machine's late setpoint does not end the soak)",
    )
    parser.add_argument("--every", type=float, default=5.0, help="RSS sample interval [wall s]")
    parser.add_argument("--source", help="a checkout to run instead of the installed package")
    parser.add_argument("--verbose", action="store_true", help="progress on stderr")
    args = parser.parse_args()
    result = soak(args)
    print(json.dumps(result, indent=1))
    return 0 if result["growth_mb"] is not None else 1


if __name__ == "__main__":
    sys.exit(main())
