"""Cost of the SCM soil inside RoverPlant.fmu: the plant step with six wheels on the grid.

The run of scenarios/high_fidelity.toml's plant, driven by the in-plant servos
at 0.24 rad/s (0.03 m/s) from its equilibrium start on the kink terrain with
unevenness (terrain = 2), 12 grousers of 1 cm, 0.5 ms sub-steps (two RK4
sub-steps per 1 ms communication step). Each timed step sets the 24 inputs,
calls fmi2DoStep and reads all outputs, as the orchestrator does. Measured one
after the other in one process (these machines are shared; compare ratios):

- the same drive on the synthesis soil (contact_model 0): the plant without SCM;
- SCM at 2 cm and 1 cm cells, each with ``scm_coupling`` 0 (the grid at every
  RK4 stage: 3 evaluations and 1 commit per sub-step) and 1 (one commit per
  sub-step, held over the stages).

``scm_us`` is the median step minus the synthesis soil's median step: the soil
grid's share. Bar (issue 12): six wheels at 1 cm <= 1 ms per step on one core.
Anchor: Project Chrono's SCM, one wheel, 8.6 ms per step at 1 cm and 2.1 ms at
2 cm on a desktop CPU with 4 threads (its SCM_benchmarks.md).

Prints the figures as one JSON object on its last line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cosim.rover.equilibrium_start import equilibrium_parameters  # noqa: E402
from fmus.build import build_fmu  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_rover_plant import drive_inputs  # noqa: E402
from bench_single_wheel_rig import summary, timed_steps_ns  # noqa: E402

TERRAIN = {"terrain": 2, "kink_position": -1.0, "kink_angle": 0.17453292519943295,
           "uneven_seed": 1.0}
SCM = {"contact_model": 3, "scm_grousers": 12, "scm_grouser_height": 0.01,
       "scm_grouser_thickness": 0.004, "b_wheel": 0.11}
CASES = {
    "synthesis": {},
    "scm_2cm_coupling0": SCM | {"scm_cell": 0.02, "scm_coupling": 0},
    "scm_2cm_coupling1": SCM | {"scm_cell": 0.02, "scm_coupling": 1},
    "scm_1cm_coupling0": SCM | {"scm_cell": 0.01, "scm_coupling": 0},
    "scm_1cm_coupling1": SCM | {"scm_cell": 0.01, "scm_coupling": 1},
}


def parameters(fmu: Path, case: dict) -> dict[str, float]:
    given = dict(TERRAIN)
    for name, value in case.items():
        if name == "contact_model":
            given |= {f"contact_model[{i}]": float(value) for i in range(1, 7)}
        else:
            given[name] = float(value)
    start = equilibrium_parameters(fmu, x=-2.34, parameters=given)
    return start | {"drive_mode": 1, "steer_mode": 1, "cosim.substep": 5e-4}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=3000, help="steps to time per case (1 ms each)")
    args = parser.parse_args()
    fmu = build_fmu("RoverPlant")
    inputs = drive_inputs()
    result = {"ticks": args.ticks, "substep_s": 5e-4}
    for name, case in CASES.items():
        result[name] = summary(timed_steps_ns(fmu, parameters(fmu, case), args.ticks,
                                              lambda tick: inputs))
        print(f"{name:20s} median {result[name]['median_us']:8.1f} us  "
              f"p99 {result[name]['p99_us']:8.1f} us", flush=True)
    base = result["synthesis"]["median_us"]
    for name in CASES:
        if name != "synthesis":
            result[name]["scm_us"] = result[name]["median_us"] - base
            result[name]["ratio_to_synthesis"] = result[name]["median_us"] / base
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
