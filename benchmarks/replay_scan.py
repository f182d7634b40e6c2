"""Replay summary speed against pymavlink's own tlog reading, measured in the same run.

    python benchmarks/replay_scan.py [LOG ...]

Default logs: the shared recorded logs next to the project (../shared/data/logs/*.tlog).
For each log: messages per second of `qball_gcs.replay.pipeline.summarise` (scan, CRC check of every
frame, heartbeat decode, stream counts) and of the loop a pymavlink user writes,
`mavutil.mavlink_connection(file)` + `recv_match(blocking=False)` until None, and their ratio.
Best of --repeat runs each, to damp the noise of a shared machine. Target: 200,000 msg/s.
A second table times the telemetry path (decode the FDD input messages into samples), as
samples per second and as a multiple of the log's real duration.

A third runs the whole process, `qball-gcs replay LOG --json` as a user does, on a ~100 MB tlog
made by repeating the shared dronekit flight (`--copies`, 40 by default: 109 MB, 3 M frames;
tests/tlog_repeat.py, in a temporary folder): wall and CPU time, messages per wall second and
peak RSS (the child's own, from wait4), best of --repeat. `--source DIR` runs the same command
from another checkout too (PYTHONPATH), e.g. the version before streaming, in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_LOGS = ROOT.parent / "shared" / "data" / "logs"
TARGET_MSG_S = 200_000
WHOLE_PROCESS_TARGET_MSG_S = 1_000_000


def pymavlink_count(path: Path) -> int:
    os.environ.setdefault("MAVLINK20", "1")  # pymavlink needs it to decode ids above 255
    from pymavlink import mavutil

    connection = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    count = 0
    while connection.recv_match(blocking=False) is not None:
        count += 1
    connection.close()
    return count


def ours_count(path: Path) -> int:
    from qball_gcs.replay.pipeline import summarise

    summary = summarise(path)
    return summary["messages"] + summary["bad_packets"]


def best_time(function, path: Path, repeat: int) -> tuple[float, int]:
    best, result = float("inf"), 0
    for _ in range(repeat):
        start = time.perf_counter()
        result = function(path)
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="*", type=Path)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--copies", type=int, default=40, help="copies in the large log")
    parser.add_argument("--source", help="also run replay from this checkout (PYTHONPATH)")
    parser.add_argument("--large-only", action="store_true", help="only the whole-process table")
    args = parser.parse_args()
    if args.large_only:
        return large_log_table(args)
    logs = args.logs or sorted(DEFAULT_LOGS.glob("*.tlog"))
    if not logs:
        print(f"no logs given and none in {DEFAULT_LOGS}", file=sys.stderr)
        return 2
    ours_summary(logs[0])  # warm imports (pymavlink dialect, numpy, scipy) outside the timing
    print(f"{'log':32} {'messages':>9} {'ours msg/s':>11} {'pymavlink msg/s':>16} {'ratio':>6}")
    total_ours = total_theirs = total_messages = 0.0
    for path in logs:
        t_ours, n_ours = best_time(ours_count, path, args.repeat)
        t_theirs, n_theirs = best_time(pymavlink_count, path, args.repeat)
        total_ours += t_ours
        total_theirs += t_theirs
        total_messages += n_theirs
        print(
            f"{path.name:32} {n_theirs:>9} {n_ours / t_ours:>11,.0f} {n_theirs / t_theirs:>16,.0f}"
            f" {t_theirs / t_ours:>6.1f}"
        )
    rate = total_messages / total_ours
    print(
        f"{'all':32} {int(total_messages):>9} {rate:>11,.0f}"
        f" {total_messages / total_theirs:>16,.0f} {total_theirs / total_ours:>6.1f}"
    )
    print(f"target {TARGET_MSG_S:,} msg/s: {'met' if rate >= TARGET_MSG_S else 'NOT met'}")
    print()
    print(f"{'telemetry path':32} {'samples':>9} {'samples/s':>11} {'x real time':>16}")
    for path in logs:
        elapsed, (samples, duration_s) = best_time(telemetry_count, path, args.repeat)
        rate, speed_up = samples / elapsed, duration_s / elapsed
        print(f"{path.name:32} {samples:>9} {rate:>11,.0f} {speed_up:>16,.0f}")
    print()
    return large_log_table(args)


def whole_replay(path: Path, source: str | None) -> tuple[float, float, float, int]:
    """`qball-gcs replay PATH --json` as a process: (wall s, CPU s, peak RSS MB, messages)."""
    env = dict(os.environ)
    if source:
        env["PYTHONPATH"] = str(Path(source).resolve()) + os.pathsep + env.get("PYTHONPATH", "")
    start = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-m", "qball_gcs", "replay", str(path), "--json"],
                             stdout=subprocess.PIPE, env=env)  # fmt: skip
    out = child.stdout.read()
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    if status != 0:
        raise SystemExit(f"replay failed ({status}) on {path}")
    messages = json.loads(out)["messages"]
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0, messages


def large_log_table(args) -> int:
    sys.path.insert(0, str(ROOT / "tests"))
    from tlog_repeat import repeat_tlog

    source_log = DEFAULT_LOGS / "dronekit_flight.tlog"
    if not source_log.exists():
        print(f"no {source_log}: skipping the large-log table", file=sys.stderr)
        return 0
    print(f"{'whole process, large tlog':32} {'MB':>6} {'messages':>9} {'wall s':>7} {'CPU s':>6}"
          f" {'msg/s wall':>11} {'peak RSS MB':>12}")  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="replay-scan-") as tmp:
        big = Path(tmp) / f"dronekit_x{args.copies}.tlog"
        size_mb = repeat_tlog(source_log, big, args.copies) / 1e6
        whole_replay(big, None)  # warm the page cache and the compiled scan
        for label, source in (("this checkout", None), (args.source, args.source)):
            if label is None:
                continue
            runs = [whole_replay(big, source) for _ in range(args.repeat)]
            wall, cpu, peak, messages = min(runs)
            print(f"{label[-32:]:32} {size_mb:>6.0f} {messages:>9} {wall:>7.2f} {cpu:>6.2f}"
                  f" {messages / wall:>11,.0f} {max(r[2] for r in runs):>12.0f}")  # fmt: skip
    print(
        f"load average {' '.join(Path('/proc/loadavg').read_text().split()[:3])}; target "
        f"{WHOLE_PROCESS_TARGET_MSG_S:,} msg/s whole process, peak RSS <= 300 MB"
    )
    return 0


def telemetry_count(path: Path) -> tuple[int, float]:
    from qball_gcs.replay.pipeline import iter_telemetry, open_log

    log = open_log(path)
    return sum(1 for _ in iter_telemetry(log)), log.duration_s


def ours_summary(path: Path) -> None:
    ours_count(path)


if __name__ == "__main__":
    sys.exit(main())
