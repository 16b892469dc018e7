"""Replay recorded runs through the compiled kernels and compare with the numpy controller.

For each run directory (``results.parquet`` and ``run.json`` of ``rover-cosim run``), the
recorded inputs go tick by tick through a fresh kernel (``controller.compiled``) with the
run's controller parameters; its commands and diagnostics are compared with the recorded
ones, which the numpy controller wrote in the closed loop. The first ``--check-numpy``
ticks also go through a fresh numpy controller, which must reproduce the recording bit for
bit (that the recording is what the controller saw and wrote). Prints one line per run:
ticks, the largest difference relative to its signal's range and that signal; exits 1 if it
exceeds ``--rel-tol``.

Usage: ``python scripts/compare_compiled.py RUN_DIR [RUN_DIR ...] [--rel-tol 1e-12]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.compiled.replay import read_run, relative_differences, replay, signal_names  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--rel-tol", type=float, default=1e-12)
    parser.add_argument("--check-numpy", type=int, default=20000, help="ticks replayed in numpy")
    args = parser.parse_args()
    worst = 0.0
    for run in args.runs:
        record = json.loads((run / "run.json").read_text())
        controller = record["scenario"]["controller"]["name"]
        params = record["scenario"]["controller"]["params"]
        dt = record["scenario"]["step_size"]
        ticks, inputs, recorded = read_run(run / "results.parquet", controller)
        n = min(args.check_numpy, len(ticks))
        numpy_out = replay(controller, params, dt, ticks[:n], inputs[:n], compiled=False)
        numpy_identical = numpy_out.tobytes() == recorded[:n].tobytes()
        start = time.perf_counter()
        compiled = replay(controller, params, dt, ticks, inputs, compiled=True)
        seconds = time.perf_counter() - start
        rel = relative_differences(recorded, compiled)
        names = signal_names(controller)[1]
        k = int(np.argmax(rel))
        worst = max(worst, float(rel[k]))
        commands = rel[:12].max()
        print(f"{run.name}: {controller} {params} {len(ticks)} ticks; numpy replay bit-identical "
              f"on {n} ticks: {numpy_identical}; compiled vs recorded: max rel {rel[k]:.3g} "
              f"({names[k]}), commands {commands:.3g}, bit-identical signals "
              f"{int(np.sum(rel == 0))}/{len(rel)}; replay {seconds:.1f} s")
    return 0 if worst <= args.rel_tol else 1


if __name__ == "__main__":
    sys.exit(main())
