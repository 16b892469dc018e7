"""The RoverPlant step in C: with and without the reduced algebraic passes, with and
without gcc's -mavx, in one run.

Builds RoverPlant.fmu as ``make fmus`` does and, into temporary folders, the same model
without the reduced passes (every evaluation a full pass, rumoca's second pass after the
derivatives kept: the build before the reduction of docs/modelica-toolchain.md) and the
same model with the flags of a CPU without AVX (``fmus.toolchain.optimisation_flags``;
measured only where the CPU has AVX, else it is the project's build). Compiles
``benchmarks/plant_step_harness.c`` with gcc and steps each binary in C, without Python in
the timing: per tick set the 24 inputs, ``fmi2DoStep`` over 1 ms at the 0.5 ms sub-step,
get the 132 outputs, on the drive of ``bench_rover_plant.py`` (servos at 0.24 rad/s from
rest on the level part of the kink terrain, synthesis soil). The three builds alternate
``--rounds`` times, since these machines are shared and their speed varies by up to 2x
from minute to minute: the figure of each is its best median, the results their ratios. The
outputs of every tick must hash equal (the results bit-identical).

Prints one line per round and ONE JSON object on the last line.

Usage: ``python benchmarks/bench_plant_passes.py [--ticks N] [--rounds R]``
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from fmpy import extract  # noqa: E402

from bench_rover_plant import drive_inputs, drive_parameters  # noqa: E402
from cosim.core.plant import read_model_description  # noqa: E402
from fmus import build, toolchain  # noqa: E402
from fmus.rumoca_0_9_13.reduced_passes import ReducedPasses, _fallback_functions  # noqa: E402

SUBSTEP = 5e-4


def unreduced_fmu(out_dir: Path) -> Path:
    """RoverPlant built with a full pass at every evaluation, as before the reduction."""
    reduced = build.reduced_passes
    build.reduced_passes = lambda c_source, input_vrs: ReducedPasses(
        _fallback_functions(), -1, -1, -1, False, True, "unreduced (benchmark)")
    try:
        return build.build_fmu("RoverPlant", out_dir=out_dir)
    finally:
        build.reduced_passes = reduced


def fmu_without_avx(out_dir: Path) -> Path:
    """RoverPlant built with the gcc flags of a CPU without AVX."""
    flags = toolchain.optimisation_flags
    toolchain.optimisation_flags = lambda: tuple(f for f in flags() if f != "-mavx")
    try:
        return build.build_fmu("RoverPlant", out_dir=out_dir)
    finally:
        toolchain.optimisation_flags = flags


def write_setup(fmu: Path, path: Path) -> None:
    """The harness's setup file: guid, parameters, inputs (with values), outputs."""
    parameters = drive_parameters(fmu, SUBSTEP)
    description = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in description.modelVariables}
    inputs = [v.name for v in description.modelVariables if v.causality == "input"]
    outputs = [v.name for v in description.modelVariables if v.causality == "output"]
    lines = [description.guid, str(len(parameters))] + [f"{vr[n]} {float(v)!r}" for n, v in parameters.items()]
    lines += [str(len(inputs))] + [f"{vr[n]} {v!r}" for n, v in zip(inputs, drive_inputs())]
    lines += [str(len(outputs))] + [str(vr[n]) for n in outputs]
    path.write_text("\n".join(lines) + "\n")


def step_in_c(harness: Path, fmu: Path, setup: Path, ticks: int, folder: Path) -> tuple[float, str]:
    """(median tick in us, hash of the outputs) of one harness run on ``fmu``."""
    unzipped = extract(str(fmu), unzipdir=str(folder))
    binary = Path(unzipped) / "binaries" / "linux64" / f"{fmu.stem}.so"
    result = subprocess.run([str(harness), str(binary), str(setup), str(ticks)],
                            capture_output=True, text=True, check=True)
    median, _, _, digest = result.stdout.split()
    return float(median), digest


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=10_000, help="1 ms steps per run")
    parser.add_argument("--rounds", type=int, default=6, help="runs of each binary, alternating")
    args = parser.parse_args()
    reduced = build.build_fmu("RoverPlant")
    with tempfile.TemporaryDirectory(prefix="bench-plant-passes-") as tmp:
        tmp = Path(tmp)
        builds = {"reduced": reduced, "unreduced": unreduced_fmu(tmp / "unreduced"),
                  "reduced_without_avx": fmu_without_avx(tmp / "without-avx")}
        harness = tmp / "plant_step_harness"
        subprocess.run([toolchain.gcc_path(), "-O2", "-o", str(harness),
                        str(HERE / "plant_step_harness.c"), "-ldl"], check=True)
        for name, fmu in builds.items():    # each with its guid (the flags are in the key)
            write_setup(fmu, tmp / f"setup-{name}.txt")
        medians: dict[str, list[float]] = {name: [] for name in builds}
        digests = set()
        for round_ in range(args.rounds):
            for name, fmu in builds.items():
                median, digest = step_in_c(harness, fmu, tmp / f"setup-{name}.txt", args.ticks,
                                           tmp / f"{name}-{round_}")
                medians[name].append(median)
                digests.add(digest)
                shutil.rmtree(tmp / f"{name}-{round_}", ignore_errors=True)
            print(f"round {round_ + 1}: " + ", ".join(f"{name} {values[-1]:.2f} us"
                                                       for name, values in medians.items()))
    best = {name: min(values) for name, values in medians.items()}
    print(json.dumps({"ticks": args.ticks, "rounds": args.rounds, "substep_s": SUBSTEP,
                      "reduced_step_best_median_us": best["reduced"],
                      "unreduced_step_best_median_us": best["unreduced"],
                      "reduced_without_avx_step_best_median_us": best["reduced_without_avx"],
                      "reduced_over_unreduced": best["reduced"] / best["unreduced"],
                      "avx_over_without_avx": best["reduced"] / best["reduced_without_avx"],
                      "gcc_flags": " ".join(toolchain.optimisation_flags()),
                      "outputs_bit_identical": len(digests) == 1}))
    return 0 if len(digests) == 1 else 1


if __name__ == "__main__":
    sys.exit(main())
