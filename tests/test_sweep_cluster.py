"""Sweeps on a real dask LocalCluster of two workers: the same results as single runs, a
worker killed mid-sweep, a run that aborts, a rerun that skips what was completed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from cosim.analysis.metrics import compute_metrics
from cosim.sweep import load_sweep, run_sweep
from support.failing_controllers import FAILING_TICK, STEP_MESSAGE

pytestmark = [pytest.mark.slow, pytest.mark.fmu]

REPO = Path(__file__).parents[1]
CLI = Path(sys.executable).with_name("rover-cosim")
SCENARIOS = REPO / "scenarios"


def _sweep_file(tmp_path: Path, scenario: str, body: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(f'name = "t"\nscenario = "{SCENARIOS / scenario}"\n' + body)
    return path


def _tables_equal(a: Path, b: Path) -> bool:
    ta, tb = pq.read_table(a), pq.read_table(b)
    return ta.column_names == tb.column_names and all(
        np.array_equal(ta[c].to_numpy(), tb[c].to_numpy(), equal_nan=True) for c in ta.column_names)


@pytest.fixture
def cluster():
    """A LocalCluster of two single-threaded worker processes that know the failing test
    controllers (they run in the worker: transport inproc)."""
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      preload=["support.failing_controllers"]) as local, Client(local) as client:
        yield local, client


def test_four_runs_on_two_workers_equal_the_same_runs_made_one_by_one(tmp_path):
    sweep = load_sweep(_sweep_file(tmp_path, "uneven.toml", """
traces = true
[set]
duration = 1.0
[[controllers]]
name = "icr"
[[controllers]]
name = "atc2"
[[axes]]
field = "plant.parameters.uneven_scale"
values = [0.5, 1.0]
"""))
    outcome = run_sweep(sweep, tmp_path / "out", workers=2)
    assert outcome.exit_code == 0 and outcome.cluster["workers"] == 2
    assert outcome.cluster["pinned"] == "one core per worker"      # zmq runs sleep while waiting
    again = run_sweep(sweep, tmp_path / "out", workers=2)        # all done: no cluster at all
    assert again.counts["reused"] == 4 and again.cluster["kind"].startswith("none")
    rows = pd.read_parquet(tmp_path / "out" / "sweep.parquet")
    assert len(rows) == 4 and set(rows.status) == {"completed"}
    assert list(rows.controller) == ["icr", "icr", "atc2", "atc2"]
    for _, row in rows.iterrows():
        single = tmp_path / "single" / row.run
        subprocess.run([str(CLI), "run", str(SCENARIOS / "uneven.toml"), "--controller", row.controller,
                        "--stop-time", "1.0", "--set",
                        f"plant.parameters.uneven_scale={row['plant.parameters.uneven_scale']!r}",
                        "--out", str(single)], cwd=REPO, check=True, capture_output=True, timeout=300)
        swept = tmp_path / "out" / "runs" / row.run
        assert _tables_equal(swept / "results.parquet", single / "results.parquet")
        stored = json.loads((swept / "run.json").read_text())["metrics"]
        assert stored == json.loads((single / "run.json").read_text())["metrics"]
        assert stored == json.loads(json.dumps(compute_metrics(single)))
        assert row["all.v_x.err_rms"] == stored["segments"]["all"]["v_x.err_rms"]


def test_a_worker_killed_mid_sweep_loses_no_run(tmp_path, cluster):
    local, client = cluster
    sweep = load_sweep(_sweep_file(tmp_path, "rig_openloop.toml", """
[set]
duration = 8.0
bus.transport = "inproc"
[[axes]]
field = "plant.parameters.x_kink1"
values = [0.30, 0.35, 0.40, 0.45]
"""))
    killed = {}

    def kill_a_busy_worker():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            busy = [w for w, keys in client.processing().items() if keys]
            running = list((tmp_path / "out" / "runs").glob("*/results.parquet"))
            if busy and running:
                time.sleep(1.0)                       # inside a run
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed["pid"] = pid
            time.sleep(0.1)

    killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
    killer.start()
    outcome = run_sweep(sweep, tmp_path / "out", scheduler=local.scheduler_address)
    killer.join(5)
    assert killed, "no worker was killed"
    rows = pd.read_parquet(tmp_path / "out" / "sweep.parquet")
    assert outcome.exit_code == 0 and len(rows) == 4 and set(rows.status) == {"completed"}
    assert (rows.last_tick == 7999).all()
    for run in rows.run:          # no traces asked: tick and time at 1 Hz
        results = pq.read_table(tmp_path / "out" / "runs" / run / "results.parquet")
        assert results.column_names == ["tick", "time"]
        assert results["tick"].to_pylist() == list(range(0, 8000, 1000))


def test_an_aborted_run_is_a_row_with_its_reason_and_a_rerun_skips_the_completed(tmp_path, cluster):
    local, _ = cluster
    sweep = load_sweep(_sweep_file(tmp_path, "rig_openloop.toml", """
[set]
duration = 1.0
bus.transport = "inproc"
[[controllers]]
name = "openloop"
params = { commands = { omega_cmd = [[0.0, 0.5]] }, units = { omega_cmd = "rad/s" } }
[[controllers]]
name = "test-fails-in-step"
"""))
    first = run_sweep(sweep, tmp_path / "out", scheduler=local.scheduler_address)
    rows = pd.read_parquet(tmp_path / "out" / "sweep.parquet").set_index("controller")
    assert first.exit_code == 1
    assert (first.counts["completed"], first.counts["aborted"]) == (1, 1)
    assert rows.loc["test-fails-in-step", "status"] == "aborted"
    assert rows.loc["test-fails-in-step", "reason"] == (
        f"tick {FAILING_TICK}: controller test-fails-in-step: step: ValueError: {STEP_MESSAGE}")
    assert rows.loc["test-fails-in-step", "last_tick"] == FAILING_TICK - 1
    assert rows.loc["openloop", "status"] == "completed" and rows.loc["openloop", "last_tick"] == 999
    completed = tmp_path / "out" / "runs" / rows.loc["openloop", "run"] / "results.parquet"
    written = completed.stat().st_mtime_ns

    second = run_sweep(sweep, tmp_path / "out", scheduler=local.scheduler_address)
    again = pd.read_parquet(tmp_path / "out" / "sweep.parquet").set_index("controller")
    assert (second.counts["reused"], second.counts["aborted"]) == (1, 1)
    assert bool(again.loc["openloop", "reused"]) and not bool(again.loc["test-fails-in-step", "reused"])
    assert completed.stat().st_mtime_ns == written
    assert again.loc["openloop", "all.n_ticks"] == rows.loc["openloop", "all.n_ticks"] == 1000
    record = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert record["counts"]["runs"] == 2 and record["cluster"]["kind"] == "external"
