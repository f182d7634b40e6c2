"""`qball-gcs replay FILE`: summarise a recorded log, export its telemetry, plot it.

Exit 0 with a summary; 2 with one line on stderr for anything the user can fix (missing path,
directory, empty file, not a log, bad config, unwritable output). `--json` prints one object with
stable keys: file, format, messages, bad_packets, duration_s, autopilot, vehicle_type, system_id,
streams, skipped, timestamps, window, missing, fdd (ran, time_running_s, note), events.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from qball_gcs.errors import EXIT_OK, EXIT_USAGE
from qball_gcs.io.logs.logfile import LogError
from qball_gcs.replay.fdd import NO_PARAMETERS
from qball_gcs.replay.pipeline import Pipeline, iter_telemetry, open_log, summarise
from qball_gcs.shared.arguments import finite_float

if TYPE_CHECKING:
    from qball_gcs.config.vehicle import VehicleConfig

_EVENTS_SHOWN = 25
PipelineFactory = Callable[["VehicleConfig | None"], "Pipeline | None"]


def add_replay_command(subparsers, pipeline_factory: PipelineFactory | None = None) -> None:
    """Register `replay` on an argparse subparsers object.

    pipeline_factory(vehicle_config or None) -> the fault pipeline to run over the telemetry
    (see qball_gcs.replay.pipeline.Pipeline), or None: then the summary's events list stays empty.
    """
    parser = subparsers.add_parser(
        "replay",
        help="summarise a recorded .tlog or .ulg log and run the fault pipeline over it",
        description="Read a MAVLink telemetry log (.tlog, MAVLink 1/2) or a PX4 ULog (.ulg), "
        "skipping damaged records, and report what it holds and what fault diagnosis would need.",
    )
    parser.add_argument("file", metavar="FILE", help="the .tlog or .ulg file")
    parser.add_argument("--config", metavar="FILE", help="vehicle preset name or TOML file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--csv", metavar="OUT", type=Path, help="write telemetry samples as CSV")
    parser.add_argument("--plot", metavar="OUT.png", type=Path, help="plot telemetry to a PNG")
    window = {"type": finite_float, "metavar": "S"}
    parser.add_argument("--from", dest="from_s", help="start [s in log]", **window)
    parser.add_argument("--to", dest="to_s", help="end [s in log]", **window)
    parser.set_defaults(run=lambda args: run_replay(args, pipeline_factory))


add_parser = add_replay_command  # the name the other commands' modules use


class _Progress:
    """A one-line progress bar on stderr, only when stderr is a terminal."""

    def __init__(self, label: str, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty()
        self.label = label
        self._last = 0.0

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if not self.enabled or (now - self._last < 0.1 and done < total):
            return
        self._last = now
        filled = int(30 * done / max(total, 1))
        self.stream.write(
            f"\r{self.label} [{'#' * filled}{' ' * (30 - filled)}] {done / max(total, 1):4.0%}"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self._last:
            self.stream.write("\r" + " " * (len(self.label) + 38) + "\r")
            self.stream.flush()


def run_replay(args: argparse.Namespace, pipeline_factory: PipelineFactory | None = None) -> int:
    progress = _Progress(f"replay {Path(args.file).name}")
    try:
        if args.from_s is not None and args.to_s is not None and args.from_s > args.to_s:
            raise LogError(f"--from {args.from_s:g} is after --to {args.to_s:g}")
        config = _load_config(args.config) if args.config else None
        pipeline = pipeline_factory(config) if pipeline_factory else None
        summary = summarise(
            args.file,
            from_s=args.from_s,
            to_s=args.to_s,
            vehicle_parameters_known=config is not None,
            pipeline=pipeline,
            progress=progress,
        )
        progress.close()
        summary["fdd"] = _fdd_report(pipeline, config, summary["missing"])
        if args.csv or args.plot:
            _export(args, pipeline)
    except LogError as exc:
        progress.close()
        print(f"qball-gcs replay: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # an output file that cannot be written
        progress.close()
        print(f"qball-gcs replay: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return EXIT_USAGE
    print(json.dumps(summary) if args.json else format_summary(summary))
    return EXIT_OK


def _load_config(name: str):
    """--config's vehicle (pydantic and the planner are imported only then)."""
    from qball_gcs.config.vehicle import ConfigError, load_vehicle_config

    try:
        return load_vehicle_config(name)
    except ConfigError as exc:
        raise LogError(str(exc)) from None


def _fdd_report(pipeline, config, missing: list[str]) -> dict:
    """The summary's `fdd` entry: {ran, time_running_s, note}."""
    if pipeline is None:
        note = NO_PARAMETERS if config is None else "not run: no fault pipeline in this command"
        return {"ran": False, "time_running_s": 0.0, "note": note}
    report = getattr(pipeline, "report", None)
    if report is None:  # a pipeline that keeps no account of its own
        return {"ran": True, "time_running_s": None, "note": "ran"}
    return report(missing)


def _export(args: argparse.Namespace, pipeline) -> None:
    from qball_gcs.io.logs.telemetry_csv import write_csv
    from qball_gcs.plots.telemetry import plot_telemetry

    log = open_log(args.file)
    samples = _Telemetry(log, args.from_s, args.to_s)
    trace = getattr(pipeline, "trace", None)
    estimates = None
    if trace is not None and len(trace.t_vehicle_s):
        # estimates are on the vehicle clock; the plot and the CSV are on the log's
        t_log_s = trace.t_vehicle_s + (pipeline.log_minus_vehicle_s or 0.0)
        estimates = (t_log_s, trace.w, trace.sigma)
    if args.csv:
        write_csv(samples, args.csv, log.t0_s, estimates=estimates)
    if args.plot:
        plot_telemetry(
            samples, args.plot, log.t0_s, title=Path(args.file).name, estimates=estimates
        )


class _Telemetry:
    """The log's telemetry, read from the file again for each pass rather than held."""

    def __init__(self, log, from_s, to_s):
        self.log, self.from_s, self.to_s = log, from_s, to_s

    def __iter__(self):
        return iter_telemetry(self.log, self.from_s, self.to_s)


def format_summary(summary: dict) -> str:
    """The summary as aligned lines for a person."""
    skipped = ", ".join(f"{v:,} {k.replace('_', ' ')}" for k, v in summary["skipped"].items() if v)
    stamps = ", ".join(f"{v:,} {k}" for k, v in summary["timestamps"].items() if v)
    streams = summary["streams"]
    top = ", ".join(f"{name} {count:,}" for name, count in list(streams.items())[:8])
    more = f", ... ({len(streams)} types)" if len(streams) > 8 else ""
    vehicle = summary["vehicle_type"] or "unknown vehicle"
    autopilot = summary["autopilot"] or "unknown"
    events = summary["events"]
    lines = [
        f"file        {summary['file']} ({summary['format']})",
        f"vehicle     {vehicle}, autopilot {autopilot}"
        + (f", system {summary['system_id']}" if summary["system_id"] is not None else ""),
        f"duration    {summary['duration_s']:.1f} s",
        f"messages    {summary['messages']:,}",
        f"bad packets {summary['bad_packets']:,}" + (f" ({skipped})" if skipped else ""),
        f"timestamps  {stamps + ' (replaced)' if stamps else 'all trusted'}",
        f"streams     {top}{more}",
        f"missing     {', '.join(summary['missing']) or 'nothing'}",
        f"fdd         {summary['fdd']['note']}",
        f"events      {len(events)}",
    ]
    lines += [f"  {json.dumps(event)}" for event in events[:_EVENTS_SHOWN]]
    if len(events) > _EVENTS_SHOWN:
        lines.append(f"  ... {len(events) - _EVENTS_SHOWN} more (--json lists them all)")
    return "\n".join(lines)
