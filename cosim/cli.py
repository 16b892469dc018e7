"""``rover-cosim``: the project's command-line interface.

Exit codes: 0 success, 2 user error (bad input, sources that do not compile,
missing toolchain), 1 a run that failed part-way.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmus.build_error import BuildError


def _build_fmu(args: argparse.Namespace) -> int:
    from fmus.build import MODELS, build_fmu
    for model in args.models or MODELS:
        path = build_fmu(model, source_dir=args.sources, out_dir=args.out, force=args.force)
        print(f"{model}: {path}")
    return 0


def _rig(args: argparse.Namespace) -> int:
    from fmus.build import build_fmu
    from .single_wheel_rig import RigRun, plot_rig, run_rig
    fmu = build_fmu("SingleWheelRig")
    frame = run_rig(fmu, RigRun(duration=args.stop_time))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    frame.to_parquet(out / "results.parquet")
    figure = plot_rig(frame, out / "single_wheel_rig.png")
    final = frame.iloc[-1]
    print(f"SingleWheelRig, {args.stop_time:g} s: x = {final['x']:.3f} m, "
          f"sinkage = {1e3 * final['sinkage']:.2f} mm, F_N = {final['F_N']:.1f} N")
    print(f"results: {out / 'results.parquet'}\nplot:    {figure}")
    return 0


def _parser() -> argparse.ArgumentParser:
    from fmus.build import BUILD_DIR, MODELICA_DIR
    parser = argparse.ArgumentParser(prog="rover-cosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    build = sub.add_parser("build-fmu", help="build plant FMUs from the Modelica sources")
    build.add_argument("models", nargs="*", help="model names (default: all plant models)")
    build.add_argument("--sources", type=Path, default=MODELICA_DIR,
                       help="directory of *.mo files (default: %(default)s)")
    build.add_argument("--out", type=Path, default=BUILD_DIR,
                       help="output directory (default: %(default)s)")
    build.add_argument("--force", action="store_true", help="rebuild even if up to date")
    build.set_defaults(run=_build_fmu)
    rig = sub.add_parser("rig", help="run the single-wheel rig and plot it")
    rig.add_argument("--out", default="results/single-wheel-rig", help="output directory")
    rig.add_argument("--stop-time", type=float, default=40.0, help="duration in s")
    rig.set_defaults(run=_rig)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.run(args)
    except BuildError as err:
        print(f"rover-cosim: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rover-cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
