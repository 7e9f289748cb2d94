"""Sweeps: a real Dask scheduler and two workers on 127.0.0.1, one killed mid-sweep."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

from cempack.workflows.sweep import load_sweep, run_sweep, sweep_tasks

from .conftest import EXAMPLES

SWEEP = """
[sweep]
configs = ["{cfg}"]
seeds = [0, 1, 2, 3, 4, 5]
box_edge = [160.0]
k = 20
write_particles = {particles}

[[sweep.tasks]]
config = "missing.toml"
seed = 9
"""


@pytest.fixture
def sweep_file(tmp_path):
    def make(particles="false"):
        p = tmp_path / "sweep.toml"
        cfg = (EXAMPLES / "paper" / "M_C28_0.60.toml").resolve()
        p.write_text(SWEEP.format(cfg=cfg, particles=particles))
        return p

    return make


def _start(args, tmp_path, name):
    log = open(tmp_path / f"{name}.log", "w")  # noqa: SIM115 - closed with the process
    env = dict(os.environ, PYTHONUNBUFFERED="1", NUMBA_NUM_THREADS="1")
    return subprocess.Popen(
        [sys.executable, "-m", *args],
        stdout=log,
        stderr=log,
        env=env,
        start_new_session=True,
        cwd=tmp_path,
    )


@pytest.fixture
def cluster(tmp_path):
    """A dask scheduler and two single-threaded workers, separate processes."""
    sched_file = tmp_path / "scheduler.json"
    procs = [
        _start(
            [
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            tmp_path,
            "sched",
        )
    ]
    for _ in range(100):
        if sched_file.is_file() and sched_file.stat().st_size > 0:
            break
        time.sleep(0.1)
    address = json.loads(sched_file.read_text())["address"]
    workers = [
        _start(
            [
                "distributed.cli.dask_worker",
                address,
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
            ],
            tmp_path,
            f"worker{i}",
        )
        for i in range(2)
    ]
    procs += workers
    from distributed import Client

    with Client(address, timeout="30s") as c:
        c.wait_for_workers(2, timeout=60)
    yield address, workers
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def test_sweep_on_a_cluster_survives_a_killed_worker_and_resumes(cluster, sweep_file, tmp_path):
    address, workers = cluster
    spec, base = load_sweep(sweep_file())
    tasks = sweep_tasks(spec, base)
    assert len(tasks) == 7
    out = tmp_path / "out"
    killed = []

    def kill_one(row):
        if not killed:  # after the first result, kill a worker (it may hold a running task)
            os.killpg(workers[0].pid, signal.SIGKILL)
            killed.append(row["task_id"])

    res = run_sweep(spec, base, out, scheduler=address, on_result=kill_one)
    assert killed and workers[0].poll() is not None
    assert res.n_tasks == 7 and not res.missing
    # a failing task (its config does not exist) is recorded, the others complete
    assert res.n_ok == 6 and res.n_failed == 1
    table = pq.read_table(out / "results.parquet").to_pylist()
    import pyarrow.csv as pcsv

    as_csv = pcsv.read_csv(out / "results.csv").to_pylist()  # the same rows, for spreadsheets
    assert [r["task_id"] for r in as_csv] == [r["task_id"] for r in table]
    assert len(table) == 7
    bad = [r for r in table if r["status"] != "ok"]
    assert len(bad) == 1 and "no such file" in bad[0]["error"]
    ok = [r for r in table if r["status"] == "ok"]
    assert sorted(r["seed"] for r in ok) == [0, 1, 2, 3, 4, 5]
    assert all(r["n_placed"] == r["n_requested"] and r["box_edge_um"] == 160.0 for r in ok)
    assert all(0.8 < r["spacing_ratio_to_baseline"] < 1.3 for r in ok)
    # same seed -> same packing -> same spacing, whichever worker ran it
    rerun = run_sweep(spec, base, tmp_path / "again", scheduler="serial")
    again = {
        r["task_id"]: r for r in pq.read_table(tmp_path / "again" / "results.parquet").to_pylist()
    }
    for r in ok:
        assert again[r["task_id"]]["spacing_mean_um"] == r["spacing_mean_um"]
    assert rerun.n_ok == 6
    # running the same sweep again skips what is done (and retries the failed task)
    res2 = run_sweep(spec, base, out, scheduler="serial")
    assert res2.n_skipped == 6 and res2.n_run == 1


def test_interrupted_sweep_keeps_finished_results(sweep_file, tmp_path):
    spec, base = load_sweep(sweep_file("true"))
    out = tmp_path / "out"
    seen = []

    def stop_after_two(row):
        seen.append(row)
        if len(seen) == 2:
            raise KeyboardInterrupt

    res = run_sweep(spec, base, out, scheduler="serial", on_result=stop_after_two)
    assert res.interrupted and len(res.missing) == 5
    assert len(pq.read_table(out / "results.parquet")) == 2
    assert len(list((out / "particles").glob("*.parquet"))) == 2
    res = run_sweep(spec, base, out, scheduler="serial")
    assert res.n_skipped == 2 and not res.missing


def test_sweep_file_errors(run_cli, tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[sweep]\nconfigs = ["nope.toml"]\n')
    code, _, err = run_cli("sweep", p, "--out", tmp_path / "o", "--scheduler", "serial")
    assert code == 2 and "no config file 'nope.toml'" in err
    p.write_text("[sweep]\nseeds = [-1]\n")
    code, _, err = run_cli("sweep", p, "--out", tmp_path / "o", "--scheduler", "serial")
    assert code == 2 and "sweep.seeds.0" in err
