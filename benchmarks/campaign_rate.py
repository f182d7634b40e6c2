"""Campaign throughput: simulated flight hours per wall hour, on 1 and 2 workers, against what a
user would write instead, measured in the same run.

    python benchmarks/campaign_rate.py [FLIGHTS] [--against OTHER_SOURCE_TREE]

The flights: the first FLIGHTS (default 40) of the bundled `qualification` spec, each a whole
lockstep mission (take-off, one to three random legs, landing) with diagnosis on: the four
telemetry streams at 50 Hz, every PWM sample an input and position, attitude and IMU one
stacked filter update every `min_update_interval_s` (0.02 s: 50 Hz), 70 % with a rotor fault,
sensor noise and 5 % model mismatch. Variants, each flying the same flights:

  sequential        a plain loop over run_flight in this process (what a script would do)
  Pool(2)           multiprocessing.Pool(2).imap_unordered over the same function
  dask 1 / dask 2   `qball-gcs campaign`'s engine: a LocalCluster of 1 or 2 worker processes,
                    each row appended (fsync'd) to the table as its flight ends

The Dask and Pool rates include starting the processes (each also loads the compiled plant);
"steady" leaves that out (from the first result, Pool; from the workers' start, Dask). The
machine is shared, so each variant also reports flight hours per CPU hour of the processes that
flew (each flight's own process_time) and how busy it kept its workers (CPU over wall times
workers): on a quiet machine, workers x the per-CPU rate x that share is the wall rate. Every
variant must produce the same flights, or the comparison is void.

`--against DIR` also flies the sequential loop on another checkout's source (DIR holds its
qball_gcs/ and sitl/, e.g. `git worktree add ../old main`), in a subprocess right after this
one's, and prints the ratio of flight hours per CPU hour: a speed-up measured in one run, which
holds on a busy machine where the absolute rates do not. The last lines are the summary: flight
hours per wall hour on 1 and 2 workers, the scaling, and the load average.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# the source tree to measure: this checkout, or (for --against) the one the parent names
ROOT = Path(os.environ.get("CAMPAIGN_RATE_SOURCE") or Path(__file__).resolve().parent.parent)
sys.path.insert(0, str(ROOT))
# ... and the same source in the Dask and Pool worker processes, whatever is installed
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
# One BLAS thread per process everywhere, as Dask's nanny sets for its workers: the filter's
# matrices are 20 x 20, and a second thread per process only contends with the other workers.
for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

from qball_gcs.campaign.flight import run_flight  # noqa: E402
from qball_gcs.campaign.spec import load_spec  # noqa: E402
from qball_gcs.campaign.table import ResultTable  # noqa: E402

SPEC = load_spec("qualification").spec


def _fly(seed: int) -> dict:
    return run_flight(SPEC, None, seed)


def _source() -> str:
    """Where this process imports qball-gcs from (the workers must fly ROOT's code)."""
    import qball_gcs

    return qball_gcs.__file__


def _key(row: dict) -> tuple:
    return row["seed"], row["outcome"], json.dumps(row["detections"]), row["flight_s"]


def _rate(rows: list[dict], wall_s: float) -> float:
    return sum(row["flight_s"] for row in rows) / wall_s  # flight h per wall h = s per s


def sequential(seeds):
    started = time.perf_counter()
    rows = [_fly(seed) for seed in seeds]
    return rows, time.perf_counter() - started, None


def pool(seeds, workers=2):
    started = time.perf_counter()
    rows, first = [], None
    with multiprocessing.get_context("spawn").Pool(workers) as workers_pool:
        for row in workers_pool.imap_unordered(_fly, seeds):
            first = first or time.perf_counter()
            rows.append(row)
    end = time.perf_counter()
    return rows, end - started, end - first


def dask(seeds, workers):
    from qball_gcs.campaign import engine

    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        table = ResultTable(Path(folder))
        table.open_for(SPEC.name, SPEC.digest())
        with engine.dask_client(workers, None) as client:
            client.wait_for_workers(workers)
            sources = client.run(_source).values()
            assert all(path.startswith(str(ROOT)) for path in sources), sources
            ready = time.perf_counter()
            engine.run_campaign(SPEC, None, seeds, table, client)
            end = time.perf_counter()
        rows = table.rows()
    return rows, end - started, end - ready


def _load() -> str:
    return "/".join(f"{v:.1f}" for v in os.getloadavg())


def _sequential_elsewhere(tree: str, flights: int) -> dict:
    """The sequential loop on another source tree, in a subprocess: its per-CPU rate."""
    env = {**os.environ, "CAMPAIGN_RATE_SOURCE": str(Path(tree).resolve())}
    out = subprocess.run([sys.executable, __file__, str(flights), "--sequential-json"], env=env,
                         check=True, capture_output=True, text=True).stdout  # fmt: skip
    return json.loads(out.strip().splitlines()[-1])


def _sequential_json(flights: int) -> None:
    seeds = SPEC.seeds(flights)
    _fly(seeds[0])
    rows, wall_s, _ = sequential(seeds)
    cpu_s = sum(row["cpu_s"] for row in rows)
    print(json.dumps({"per_cpu": _rate(rows, cpu_s), "per_wall": _rate(rows, wall_s),
                      "keys": sorted(map(_key, rows)), "source": str(ROOT)}))  # fmt: skip


def main() -> None:
    args = sys.argv[1:]
    flights = int(args[0]) if args and args[0].isdigit() else 40
    if "--sequential-json" in args:
        return _sequential_json(flights)
    against = args[args.index("--against") + 1] if "--against" in args else None
    seeds = SPEC.seeds(flights)
    _fly(seeds[0])  # compile / load the plant once, so sequential is not charged for it
    results = {}
    from qball_gcs.core.fdd.settings import FddSettings
    from sitl.flight import STREAM_HZ

    update_hz = 1.0 / FddSettings().min_update_interval_s
    print(f"{flights} qualification flights; diagnosis on: telemetry "
          f"{', '.join(f'{k} {v:g} Hz' for k, v in STREAM_HZ.items())}; filter updates "
          f"{update_hz:g} Hz")  # fmt: skip
    print(f"load average before (1/5/15 min): {_load()} on {os.cpu_count()} cores")
    workers = {"sequential": 1, "Pool(2)": 2, "dask 1": 1, "dask 2": 2}
    loads = {}
    for name, run in (("sequential", lambda: sequential(seeds)),
                      ("Pool(2)", lambda: pool(seeds)),
                      ("dask 1", lambda: dask(seeds, 1)),
                      ("dask 2", lambda: dask(seeds, 2))):  # fmt: skip
        rows, wall_s, steady_s = run()
        assert sorted(map(_key, rows)) == sorted(map(_key, results.get("sequential", (rows,))[0]))
        results[name] = (rows, wall_s, steady_s)
        loads[name] = _load()
        hours = sum(row["flight_s"] for row in rows) / 3600
        failed = sum(not row["ok"] for row in rows)
        steady = "" if steady_s is None else f", {_rate(rows, steady_s):4.0f} without start-up"
        cpu_s = sum(row["cpu_s"] for row in rows)
        busy = cpu_s / ((steady_s or wall_s) * workers[name])
        print(
            f"{name:11s} {len(rows)} flights ({hours:.3f} flight h, {failed} failed) in "
            f"{wall_s:5.1f} s: {_rate(rows, wall_s):4.0f} flight h per wall h{steady}; "
            f"{_rate(rows, cpu_s):4.0f} per CPU h, workers {busy:.0%} busy; load {loads[name]}"
        )
    rows, wall_s, _ = results["sequential"]
    per_flight = sorted(row["flight_s"] / row["cpu_s"] for row in rows)
    own_cpu = _rate(rows, sum(row["cpu_s"] for row in rows))
    if against is not None:
        other = _sequential_elsewhere(against, flights)
        same = other["keys"] == [list(key) for key in sorted(map(_key, rows))]
        print(
            f"against {other['source']}: {other['per_cpu']:.0f} flight h per CPU h "
            f"(sequential), this tree {own_cpu:.0f}: {own_cpu / other['per_cpu']:.2f}x; "
            f"same flights: {'yes' if same else 'NO'}; load {_load()}"
        )
    one, two = (results[k] for k in ("dask 1", "dask 2"))
    rate_one, rate_two = _rate(one[0], one[1]), _rate(two[0], two[1])
    print("summary (the `qball-gcs campaign` engine, start-up included):")
    print(f"  1 worker : {rate_one:5.0f} flight h per wall h (load {loads['dask 1']})")
    print(f"  2 workers: {rate_two:5.0f} flight h per wall h (load {loads['dask 2']})")
    print(f"  scaling 1 -> 2 workers: {rate_two / rate_one:.2f}x")
    print(
        f"  per core: {own_cpu:.0f} flight h per CPU h, median flight "
        f"{per_flight[len(per_flight) // 2]:.0f}x real time per CPU second"
    )
    print(f"  load average after (1/5/15 min): {_load()} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
