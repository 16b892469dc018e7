"""Sweep throughput: 8 runs of 10 s on a LocalCluster of 2 workers against the same runs in series.

The runs: ``scenarios/uneven.toml`` for 10 s, terrain seeds 1-4, ATC2 and ICR in
their compiled kernels, each controller in its own process over ZeroMQ
(``--transport inproc``: in the worker's process, the results are the same bit for bit). In series: each run's task (``cosim.sweep.run_task``, what a
worker executes) one after another in this process. On the cluster:
``run_sweep`` with 2 workers, its wall time from the cluster's start to the
last row (the start and the scheduling included). Both in this one run, the
series first; the rows of both must have the same metrics. ``throughput_ratio``: the
series' wall time over the sweep's; ``steady_ratio``: the series' run times added up over
the span from the first run's start to the last run's end on the cluster (without the
cluster's start, the workers' first imports and the preparation before the runs). The bar of the
issue: throughput ratio >= 1.6 on a 2-core machine; it needs both cores free (the
1-minute load average at the end is printed beside it).

Usage: ``python benchmarks/bench_sweep.py [--runs-seconds S] [--workers N]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.sweep import load_sweep, run_sweep  # noqa: E402
from cosim.sweep.execution import RUNS_DIR, _pending  # noqa: E402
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
values = [1, 2, 3, 4]
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run-seconds", type=float, default=10.0, help="duration of each run (s)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--transport", default="zmq", help="bus.transport of every run (zmq: the "
                        "controller in its own process; inproc: in the plant's)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sweep.toml"
        path.write_text(SWEEP.format(scenario=ROOT / "scenarios" / "uneven.toml", duration=args.run_seconds,
                                    transport=args.transport))
        sweep = load_sweep(path)
        series_dir = Path(tmp) / "series"
        (series_dir / RUNS_DIR).mkdir(parents=True)
        tasks = _pending(sweep, series_dir, SweepSummary(sweep, series_dir))
        start = time.perf_counter()
        series_rows = [run_task(task) for task in tasks]
        series_s = time.perf_counter() - start
        start = time.perf_counter()
        outcome = run_sweep(sweep, Path(tmp) / "cluster", workers=args.workers)
        sweep_s = time.perf_counter() - start
        import pandas as pd
        cluster_rows = pd.read_parquet(Path(tmp) / "cluster" / "sweep.parquet")
    load = os.getloadavg()[0]
    span_s = float(cluster_rows.ended_at.max() - cluster_rows.started_at.min())
    same = all(row["all.v_x.err_rms"] == cluster_rows.loc[k, "all.v_x.err_rms"]
               for k, row in enumerate(series_rows))
    print(f"{len(tasks)} runs of {args.run_seconds:g} s: in series {series_s:.1f} s, on "
          f"{args.workers} workers {sweep_s:.1f} s; metrics equal: {same}")
    print(json.dumps({"runs": len(tasks), "run_duration_s": args.run_seconds, "workers": args.workers,
                      "transport": args.transport,
                      "series_s": round(series_s, 2), "sweep_s": round(sweep_s, 2),
                      "throughput_ratio": round(series_s / sweep_s, 3), "bar_ratio": 1.6,
                      "runs_span_s": round(span_s, 2),
                      "steady_ratio": round(sum(r["wall_s"] for r in series_rows) / span_s, 3),
                      "completed": outcome.counts["completed"], "metrics_equal": same,
                      "load_1min_at_end": round(load, 2)}))


if __name__ == "__main__":
    main()
