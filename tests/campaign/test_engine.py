"""Campaigns on Dask: a 2-worker LocalCluster through the command line, resume, a worker that
dies mid-flight, and an existing cluster (`dask scheduler` + `dask worker` on loopback)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import cloudpickle
import pytest
from campaign_specs import write_spec

from qball_gcs.campaign import engine
from qball_gcs.campaign.flight import run_flight
from qball_gcs.campaign.spec import load_spec
from qball_gcs.campaign.table import ResultTable
from qball_gcs.cli.main import main

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import tests/


def _comparable(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in ("wall_s", "cpu_s")}


def _campaign(argv, capsys) -> dict:
    summary, _ = _campaign_and_stderr(argv, capsys)
    return summary


def _campaign_and_stderr(argv, capsys) -> tuple[dict, str]:
    started = time.monotonic()
    assert main(["campaign", *argv, "--json"]) == 0
    took_s = time.monotonic() - started
    said = capsys.readouterr()
    summary = json.loads(said.out)
    # wall_s is the whole run (the cluster's start-up and the report too), not just the flights
    assert 0.8 * took_s <= summary["wall_s"] <= took_s + 0.01
    return summary, said.err


def test_a_small_campaign_on_two_local_workers(tmp_path, capsys):
    spec_path = write_spec(tmp_path)
    out = tmp_path / "out"
    summary = _campaign([str(spec_path), "--workers", "2", "--out", str(out)], capsys)
    assert summary["workers"] == 2 and summary["flights"] == 4 and summary["failed"] == 0
    rows = ResultTable(out).rows()
    assert sorted(r["seed"] for r in rows) == [10, 11, 12, 13]
    # a flight on a worker is the flight in this process: deterministic for its seed
    spec = load_spec(spec_path).spec
    assert _comparable(rows[0]) == _comparable(run_flight(spec, None, rows[0]["seed"]))
    assert summary["detected"] == summary["with_fault"] >= 1 and summary["false_alarms"] == 0
    for name in ("report.md", "roc.png", "confusion.png", "delay_per_rotor.png", "w_error.png",
                 "outcomes.png"):  # fmt: skip
        assert (out / name).stat().st_size > 0
    report = (out / "report.md").read_text()
    assert "![ROC](roc.png)" in report and "How to read the ROC" in report
    assert "| detection delay, median [s] |" in report and "`median_delay_s`" in report


def test_resume_skips_the_seeds_in_the_table(tmp_path, capsys):
    spec_path = write_spec(tmp_path)
    out = tmp_path / "out"
    first = _campaign([str(spec_path), "--workers", "1", "--flights", "2", "--out", str(out)],
                      capsys)  # fmt: skip
    assert first["flown_now"] == 2 and first["skipped"] == 0
    flown_s = sum(row["flight_s"] for row in ResultTable(out).rows())
    assert first["flight_h_per_wall_h"] == pytest.approx(flown_s / first["wall_s"], abs=0.051)
    table = out / "flights.jsonl"
    kept = table.read_text().splitlines()
    torn = json.dumps(json.loads(kept[1]))[:40]  # seed 11's line, cut as by a kill mid-write
    table.write_text(kept[0] + "\n" + torn)
    again = _campaign([str(spec_path), "--workers", "1", "--out", str(out)], capsys)
    assert again["flown_now"] == 3 and again["skipped"] == 1 and again["flights"] == 4
    rows = ResultTable(out).rows()
    assert sorted(r["seed"] for r in rows) == [10, 11, 12, 13]
    assert _comparable(json.loads(kept[1])) == _comparable(rows_by_seed(rows)[11])
    done, said = _campaign_and_stderr([str(spec_path), "--workers", "1", "--out", str(out)],
                                      capsys)  # fmt: skip
    assert "0/0" not in said and "done" not in said  # no empty progress bar, once or twice
    assert done["flown_now"] == 0 and done["skipped"] == 4 and done["flights"] == 4
    assert done["flight_h_per_wall_h"] is None  # nothing flew: no rate
    other = write_spec(tmp_path, spec_path.read_text().replace("seed = 10", "seed = 20"), "b.toml")
    assert main(["campaign", str(other), "--workers", "1", "--out", str(out)]) == 2
    assert "another spec" in capsys.readouterr().err


def rows_by_seed(rows):
    return {r["seed"]: r for r in rows}


def _dies_once(spec, base, seed, marker_dir):
    """Kills its worker process the first time it flies seed 11; flies normally otherwise."""
    marker = Path(marker_dir) / f"died-{seed}"
    if seed == 11 and not marker.exists():
        marker.write_text("once")
        os._exit(1)
    return run_flight(spec, base, seed)


def _raises(spec, base, seed):
    if seed == 12:
        raise RuntimeError("boom")
    return run_flight(spec, base, seed)


def test_a_dead_worker_s_flight_is_flown_again_and_errors_are_rows(tmp_path):
    loaded = load_spec(write_spec(tmp_path))
    table = ResultTable(tmp_path / "out")
    table.open_for("tiny", loaded.spec.digest())
    with engine.dask_client(2, None) as client:
        stats = engine.run_campaign(
            loaded.spec, None, [10, 11], table, client,
            fly=lambda spec, base, seed: _dies_once(spec, base, seed, tmp_path),
        )  # fmt: skip
        assert (tmp_path / "died-11").exists()  # the worker did die
        assert stats.failed == 0
        rows = rows_by_seed(table.rows())
        assert rows[11]["ok"] and rows[11]["outcome"]
        stats = engine.run_campaign(loaded.spec, None, [10, 11, 12], table, client,
                                    fly=_in_worker_raises)  # fmt: skip
    assert stats.flown == 1 and stats.failed == 1
    row = rows_by_seed(table.rows())[12]
    assert not row["ok"] and row["seed"] == 12 and "boom" in row["error"]


def _in_worker_raises(spec, base, seed):
    """run_flight's own error capture, around a flight that raises inside."""
    from qball_gcs.campaign import flight

    original = flight._fly
    flight._fly = lambda *a: _raises(*a) if seed == 12 else original(*a)
    try:
        return flight.run_flight(spec, base, seed)
    finally:
        flight._fly = original


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)


@pytest.fixture
def dask_cluster(tmp_path):
    """`dask scheduler` and one `dask worker` on 127.0.0.1, stopped afterwards."""
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not installed beside this python")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = [open(tmp_path / name, "w") for name in ("scheduler.log", "worker.log")]  # noqa: SIM115
    processes = []
    try:
        processes.append(subprocess.Popen(
            [str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
             "--no-dashboard"], stdout=logs[0], stderr=subprocess.STDOUT,
        ))  # fmt: skip
        processes.append(subprocess.Popen(
            [str(dask), "worker", address, "--nworkers", "1", "--nthreads", "1",
             "--host", "127.0.0.1", "--no-dashboard", "--death-timeout", "60"],
            stdout=logs[1], stderr=subprocess.STDOUT, cwd=tmp_path,
        ))  # fmt: skip
        yield address
    finally:
        for process in reversed(processes):
            _stop(process)
        for log in logs:
            log.close()


def test_a_campaign_through_an_existing_scheduler(dask_cluster, tmp_path, capsys):
    spec_path = write_spec(tmp_path)
    out = tmp_path / "out"
    summary = _campaign([str(spec_path), "--flights", "2", "--scheduler", dask_cluster,
                         "--out", str(out)], capsys)  # fmt: skip
    assert summary["workers"] == 1 and summary["flights"] == 2 and summary["failed"] == 0
    assert sorted(r["seed"] for r in ResultTable(out).rows()) == [10, 11]


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys):
    started = time.monotonic()
    code = main(["campaign", str(write_spec(tmp_path)), "--scheduler",
                 f"tcp://127.0.0.1:{_free_port()}", "--out", str(tmp_path / "o")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "cannot reach the Dask scheduler" in err
    assert time.monotonic() - started < 60


def test_the_local_workers_run_without_dask_s_profiler():
    """The LocalCluster's workers do not sample their stacks (no dashboard reads them; it cost
    the flights about a tenth of their CPU), and still fly."""
    import dask

    with engine.dask_client(1, None) as client:
        enabled = client.run(lambda: dask.config.get("distributed.worker.profile.enabled"))
        assert list(enabled.values()) == [False]
        assert client.submit(sum, [1, 2]).result() == 3
