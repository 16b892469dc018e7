"""Sweep throughput: 8 runs of 10 s on 2 workers against the same runs in series.

The runs: ``scenarios/uneven.toml`` for 10 s, terrain seeds 1-4, ATC2 and ICR in their
compiled kernels. Each transport of ``--transports`` is measured in turn: ``inproc`` (the
controller in the plant's process) and ``zmq`` (each controller in its own process, as
``rover-cosim run`` does by default); the results are the same bit for bit.

For each, in this one run:

* ``series``: each run's task (``cosim.sweep.run_task``, what a worker executes) one after
  another in this process, after one short untimed run per controller has loaded their
  kernels and the FMU here;
* ``session``: ``run_sweep`` on the session's cluster (``--scheduler``): a LocalCluster of
  2 workers started before and warmed by a short untimed sweep of the same controllers,
  as a campaign of sweeps runs on one cluster. Its wall time against the series' is
  ``throughput_ratio``: warm against warm;
* ``cold``: ``run_sweep`` starting its own LocalCluster, from the cluster's start to its
  close (the workers' start, their first imports and the preparation included):
  ``cold_ratio``.

``steady_ratio``: the series' run times added up over the span from the first run's
start to the last run's end on the session's cluster. The rows of all three must have
the same metrics. The bar of the issue: throughput ratio >= 1.6 on a 2-core machine; it
needs both cores free (the 1-minute load average at the end is printed beside it).

Usage: ``python benchmarks/bench_sweep.py [--run-seconds S] [--workers N] [--transports T ...]``
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.sweep import load_sweep, run_sweep  # noqa: E402
from cosim.sweep.execution import RUNS_DIR, WORKER_CONFIG, _pending  # noqa: E402
from cosim.sweep.run_task import run_task  # noqa: E402
from cosim.sweep.summary import SweepSummary  # noqa: E402

SWEEP = """name = "throughput"
scenario = "{scenario}"
[set]
duration = {duration!r}
bus.transport = "{transport}"
[[controllers]]
name = "atc2"
params = {{ compiled = true }}
[[controllers]]
name = "icr"
params = {{ compiled = true }}
[[axes]]
field = "seed"
values = {seeds}
"""


def sweep_file(folder: Path, name: str, duration: float, transport: str, seeds: list[int]):
    path = folder / f"{name}.toml"
    path.write_text(SWEEP.format(scenario=ROOT / "scenarios" / "uneven.toml", duration=duration,
                                 transport=transport, seeds=seeds))
    return load_sweep(path)


def tasks_of(sweep, folder: Path) -> list:
    (folder / RUNS_DIR).mkdir(parents=True)
    return _pending(sweep, folder, SweepSummary(sweep, folder))


def series(sweep, warm_up, folder: Path) -> tuple[float, list[dict]]:
    """Wall time (s) and rows of the sweep's tasks one after another in this process, after
    the warm-up's tasks (untimed)."""
    for task in tasks_of(warm_up, folder / "series-warm"):
        run_task(task)
    tasks = tasks_of(sweep, folder / "series")
    start = time.perf_counter()
    rows = [run_task(task) for task in tasks]
    return time.perf_counter() - start, rows


def measure(transport: str, duration: float, workers: int, tmp: Path) -> dict:
    import dask
    import pandas as pd
    from distributed import Client, LocalCluster
    folder = tmp / transport
    folder.mkdir()
    sweep = sweep_file(folder, "sweep", duration, transport, [1, 2, 3, 4])
    warm_up = sweep_file(folder, "warm", 0.2, transport, list(range(1, workers + 1)))
    series_s, series_rows = series(sweep, warm_up, folder)
    with dask.config.set(WORKER_CONFIG), LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.ERROR) as cluster, Client(cluster):
        run_sweep(warm_up, folder / "session-warm", scheduler=cluster.scheduler_address)
        start = time.perf_counter()
        run_sweep(sweep, folder / "session", scheduler=cluster.scheduler_address)
        session_s = time.perf_counter() - start
    start = time.perf_counter()
    outcome = run_sweep(sweep, folder / "cold", workers=workers)
    cold_s = time.perf_counter() - start
    session, cold = (pd.read_parquet(folder / name / "sweep.parquet").set_index("run")
                     for name in ("session", "cold"))
    span_s = float(session.ended_at.max() - session.started_at.min())
    same = all(row["all.v_x.err_rms"] == session.loc[row["run"], "all.v_x.err_rms"]
               == cold.loc[row["run"], "all.v_x.err_rms"] for row in series_rows)
    print(f"{transport}: {len(series_rows)} runs of {duration:g} s: in series {series_s:.1f} s, on "
          f"{workers} workers {session_s:.1f} s (session's cluster), {cold_s:.1f} s (own cluster); "
          f"metrics equal: {same}")
    return {f"{transport}_series_s": round(series_s, 2), f"{transport}_session_s": round(session_s, 2),
            f"{transport}_cold_s": round(cold_s, 2),
            f"{transport}_throughput_ratio": round(series_s / session_s, 3),
            f"{transport}_cold_ratio": round(series_s / cold_s, 3),
            f"{transport}_runs_span_s": round(span_s, 2),
            f"{transport}_steady_ratio": round(sum(r["wall_s"] for r in series_rows) / span_s, 3),
            f"{transport}_completed": outcome.counts["completed"],
            f"{transport}_metrics_equal": same}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run-seconds", type=float, default=10.0, help="duration of each run (s)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--transports", nargs="+", default=["inproc", "zmq"],
                        help="bus.transport of the runs, measured in turn")
    args = parser.parse_args()
    result: dict = {"runs": 8, "run_duration_s": args.run_seconds, "workers": args.workers,
                    "bar_ratio": 1.6}
    with tempfile.TemporaryDirectory() as tmp:
        for transport in args.transports:
            result |= measure(transport, args.run_seconds, args.workers, Path(tmp))
    result["load_1min_at_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
