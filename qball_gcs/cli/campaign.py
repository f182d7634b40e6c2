"""`qball-gcs campaign SPEC`: a Monte Carlo fault campaign on Dask, its table and its report.

Exit 0 when every flight was flown (failed flights are recorded, and counted, not fatal); 2 with
one line on stderr for a bad spec, option or --out, or a scheduler that cannot be reached.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import time
from pathlib import Path

from qball_gcs.errors import EXIT_OK, UserError

_SCHEDULER = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+$")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {text!r}")
    return value


def _scheduler(text: str) -> str:
    if not _SCHEDULER.match(text):
        raise argparse.ArgumentTypeError(f"expected tcp://HOST:PORT, got {text!r}")
    return text


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "campaign",
        help="fly a Monte Carlo fault campaign on Dask and report detection, isolation, ROC",
        description="Fly the flights a campaign spec draws (rotor faults, sensor noise, model "
        "mismatch) in lockstep with the real flight logic and fault pipeline, on a Dask "
        "cluster; each flight's row goes to --out/flights.jsonl as it ends (a second run skips "
        "the seeds there), then report.md with its figures. Bundled specs: smoke, qualification.",
    )
    parser.add_argument("spec", metavar="SPEC", help="campaign spec: a bundled name or a TOML file")
    parser.add_argument("--flights", type=_positive_int, metavar="N",
                        help="fly seeds seed .. seed + N - 1 (default: the spec's flights)")
    parser.add_argument("--workers", type=_positive_int, metavar="N",
                        help="worker processes of the local cluster (default: the cores)")
    parser.add_argument("--scheduler", type=_scheduler, metavar="tcp://HOST:PORT",
                        help="join this Dask cluster instead of starting a local one")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="results and report (default: campaign-NAME)")
    parser.add_argument("--json", action="store_true", help="print the summary as one object")
    parser.set_defaults(run=run)


def run(args) -> int:
    from qball_gcs.campaign import engine
    from qball_gcs.campaign.flight import check_spec
    from qball_gcs.campaign.progress import Progress
    from qball_gcs.campaign.spec import load_spec
    from qball_gcs.campaign.table import ResultTable

    if args.scheduler and args.workers:
        raise UserError("--workers sizes the local cluster; a --scheduler's cluster has its own")
    loaded = load_spec(args.spec)
    spec = loaded.spec
    base = None if loaded.base is None else str(loaded.base.resolve())
    check_spec(spec, base)
    out_dir = args.out or Path(f"campaign-{spec.name}")
    table = ResultTable(out_dir)
    table.open_for(spec.name, spec.digest())
    seeds = spec.seeds(args.flights)
    progress = Progress(f"campaign {spec.name}", len(seeds))
    workers = args.workers or os.cpu_count() or 1
    started = time.monotonic()  # wall_s is the whole run: the cluster's start-up, the report
    with engine.dask_client(workers, args.scheduler) as client:
        stats = engine.run_campaign(spec, base, seeds, table, client, progress=progress)
    summary = report(out_dir, spec, seeds, table)
    stats = dataclasses.replace(stats, wall_s=time.monotonic() - started)
    if args.json:
        rate = stats.flight_h_per_wall_h
        print(json.dumps({**summary, "flown_now": stats.flown, "skipped": stats.skipped,
                          "workers": stats.workers, "wall_s": round(stats.wall_s, 2),
                          "flight_h_per_wall_h": None if rate is None else round(rate, 1),
                          "out": str(out_dir)}))  # fmt: skip
    else:
        print(f"campaign {spec.name}: {stats.flown} flown, {stats.skipped} already in {out_dir}, "
              f"{stats.failed} failed, on {stats.workers} workers in {stats.wall_s:.1f} s"
              f"{_throughput(stats)}")
        for key, value in summary.items():
            print(f"  {key:24s} {value}")
        print(f"  report                   {out_dir / 'report.md'}")
    return EXIT_OK


def _throughput(stats) -> str:
    """How fast this run flew: simulated flight hours per wall hour, start-up included."""
    rate = stats.flight_h_per_wall_h
    hours = stats.flown_flight_s / 3600.0
    return "" if rate is None else f" ({hours:.2f} flight h: {rate:.0f} flight h per wall h)"


def report(out_dir: Path, spec, seeds: list[int], table) -> dict:
    """Summary of this campaign's seeds in the table; writes report.md and its figures."""
    from qball_gcs.campaign import roc
    from qball_gcs.campaign.report import write_report
    from qball_gcs.campaign.score import score_flight, summary

    wanted = set(seeds)
    rows = [row for row in table.rows() if row["seed"] in wanted]
    ok = [row for row in rows if row.get("ok") and row.get("diagnosis", True)]
    scores = [score_flight(row) for row in ok]
    grid = roc.thresholds(*spec.roc.thresholds_s, spec.roc.points)
    curve = roc.rescore(rows, grid)
    flown = {row["threshold_s"] for row in ok}
    figures = summary(rows)
    write_report(out_dir, spec.name, figures, scores, curve,
                 flown.pop() if len(flown) == 1 else None,
                 [row for row in rows if not row.get("ok")])  # fmt: skip
    return figures
