"""Per-step cost of SingleWheelRig.fmu through fmpy, beside an empty Python loop.

Each measured step sets the three inputs, calls ``fmi2DoStep`` for one 1 ms
communication step (four RK4 sub-steps at the default 0.25 ms) and reads the
outputs, as the orchestrator does every tick. The empty loop runs the same
number of iterations in the same process right before, so the ratio of the
two is what to compare across machines (these machines are shared and noisy).

Usage: ``python benchmarks/bench_single_wheel_rig.py [--ticks N] [--json]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cosim.core.plant import FmuPlant  # noqa: E402
from cosim.rover.single_wheel_rig import RIG_PARAMETERS  # noqa: E402
from fmus.build import build_fmu  # noqa: E402


def empty_loop_ns(n: int) -> np.ndarray:
    """Duration (ns) of each iteration of a loop that only reads the clock."""
    clock = time.perf_counter_ns
    samples = np.empty(n, dtype=np.int64)
    for i in range(n):
        start = clock()
        samples[i] = clock() - start
    return samples


def timed_steps_ns(fmu: Path, parameters: dict, n: int, inputs_at) -> np.ndarray:
    """Duration (ns) of set-inputs + doStep + get-outputs per tick, as the orchestrator pays
    it; ``inputs_at(tick)`` gives the input vector (computed outside the timed part)."""
    clock = time.perf_counter_ns
    samples = np.empty(n, dtype=np.int64)
    with FmuPlant(fmu, 1e-3, parameters) as plant:
        for tick in range(n):
            inputs = inputs_at(tick)
            start = clock()
            plant.set_inputs(inputs)
            plant.step(tick)
            plant.outputs()
            samples[tick] = clock() - start
    return samples


def plant_step_ns(fmu: Path, n: int) -> np.ndarray:
    """Per-tick cost on the rig run (0.5 rad/s from tick 2000, 10 N)."""
    return timed_steps_ns(fmu, RIG_PARAMETERS, n,
                          lambda tick: [0.0, 0.5 if tick >= 2000 else 0.0, 10.0])


def summary(samples: np.ndarray) -> dict[str, float]:
    return {"median_us": float(np.median(samples)) / 1e3,
            "p99_us": float(np.percentile(samples, 99)) / 1e3}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20_000, help="steps to time (1 ms each)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    fmu = build_fmu("SingleWheelRig")
    empty = summary(empty_loop_ns(args.ticks))
    step = summary(plant_step_ns(fmu, args.ticks))
    result = {"ticks": args.ticks, "empty_loop": empty, "plant_step": step,
              "ratio_median": step["median_us"] / max(empty["median_us"], 1e-9),
              "real_time_factor": 1e3 / step["median_us"]}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"SingleWheelRig step over {args.ticks} ticks (1 ms each, inputs set, outputs read)")
        print(f"  empty loop : median {empty['median_us']:8.3f} us   p99 {empty['p99_us']:8.3f} us")
        print(f"  plant step : median {step['median_us']:8.3f} us   p99 {step['p99_us']:8.3f} us")
        print(f"  ratio (median plant / median empty): {result['ratio_median']:.0f}")
        print(f"  real-time factor at the median: {result['real_time_factor']:.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
