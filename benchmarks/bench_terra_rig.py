"""Real-time factor of the TerRA single-wheel rig (Section 3.6.3) beside the synthesis-model rig.

The run is the rig experiment of Section 3.6.3 on SingleWheelRig.fmu: the
wheel dropped at t = 0, 0.5 rad/s from 2 s (in-plant rate servo), 10 N
against the motion, kinks to 8 and 20 deg, 30 s, 1 ms communication steps.
The dissertation reports TerRA "roughly 100 times faster than real time with
a step size of 1 ms"; the bar here is RTF >= 100.

Two measures per contact model and RK4 sub-step (``cosim.substep``; 1 ms is
the dissertation's fixed step, 0.25 ms the FMU's default):

- ``run``: simulated over wall-clock time of the whole 30 s run, stepping
  ``fmi2DoStep`` and setting the inputs every tick, reading nothing: what a
  simulation of the rig costs;
- ``tick``: the orchestrator's per-tick cost, set all inputs, doStep, read all
  outputs through ``cosim.core.plant.FmuPlant`` (median and p99; RTF from the
  median). Reading the outputs through fmpy/numpy costs several us per tick
  by itself, so this RTF is bounded well below the model's.

Bekker-Wong (16-point Gauss-Legendre over the patch, three integrals) is
timed alongside for comparison. The machines are shared and noisy: the
empty loop of the same process is printed as a yardstick.

Usage: ``python benchmarks/bench_terra_rig.py [--seconds S] [--json]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cosim.core.plant import FmuPlant  # noqa: E402
from cosim.rover.single_wheel_rig import CONTACT_MODELS, rig_parameters  # noqa: E402
from fmus.build import build_fmu  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_single_wheel_rig import empty_loop_ns, summary, timed_steps_ns  # noqa: E402

SUBSTEPS = (1e-3, 2.5e-4)
DRIVE_START = 2000   # tick of the 0.5 rad/s step


def rig_inputs(tick: int) -> list[float]:
    """(T_cmd, omega_cmd, F_resist) of the Section 3.6.3 run at a tick."""
    return [0.0, 0.5 if tick >= DRIVE_START else 0.0, 10.0]


def whole_run(fmu: Path, contact_model: int, substep: float, seconds: float) -> dict[str, float]:
    """Wall-clock time of the whole run: inputs set and doStep every tick, nothing read."""
    n = int(round(seconds * 1e3))
    parameters = {**rig_parameters(contact_model), "cosim.substep": substep}
    with FmuPlant(fmu, 1e-3, parameters) as plant:
        start = time.perf_counter()
        for tick in range(n):
            plant.set_inputs(rig_inputs(tick))
            plant.step(tick)
        wall = time.perf_counter() - start
        x_end = float(plant.get(["x"])[0])
    return {"seconds": seconds, "wall_s": wall, "rtf": seconds / wall, "x_end_m": x_end}


def tick_cost(fmu: Path, contact_model: int, substep: float, n: int) -> dict[str, float]:
    """Per-tick cost as the orchestrator pays it: set inputs, doStep, read all outputs."""
    parameters = {**rig_parameters(contact_model), "cosim.substep": substep}
    result = summary(timed_steps_ns(fmu, parameters, n, rig_inputs))
    result["rtf"] = 1e3 / result["median_us"]
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated time of each run")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    fmu = build_fmu("SingleWheelRig")
    n = int(round(args.seconds * 1e3))
    result = {"seconds": args.seconds, "empty_loop": summary(empty_loop_ns(n)), "rigs": {}}
    for model in (0, 1, 2):
        for h in SUBSTEPS:
            key = f"{CONTACT_MODELS[model]}, {h * 1e3:g} ms sub-step"
            result["rigs"][key] = {"contact_model": model, "substep_s": h,
                                   "run": whole_run(fmu, model, h, args.seconds),
                                   "tick": tick_cost(fmu, model, h, n)}
    terra = result["rigs"]["TerRA, 1 ms sub-step"]
    result["terra_rtf_at_1ms"] = terra["run"]["rtf"]
    result["terra_bar_met"] = terra["run"]["rtf"] >= 100
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    e = result["empty_loop"]
    print(f"Section 3.6.3 rig, {args.seconds:g} s at 1 ms steps "
          f"(empty loop: median {e['median_us']:.3f} us)")
    print(f"  {'contact model, RK4 sub-step':<36} {'run RTF':>9} {'tick median':>12} {'tick p99':>9} {'tick RTF':>9}")
    for key, res in result["rigs"].items():
        r, t = res["run"], res["tick"]
        print(f"  {key:<36} {r['rtf']:8.0f}x {t['median_us']:9.2f} us {t['p99_us']:6.1f} us {t['rtf']:8.0f}x")
    print(f"  TerRA at the dissertation's 1 ms step: RTF {result['terra_rtf_at_1ms']:.0f}x "
          f"(bar 100x: {'met' if result['terra_bar_met'] else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
