"""Lockstep overhead per transport beside the raw round-trip floor of that transport.

For each transport, in one run: the raw ping-pong floor between two Python
processes (``bench_transport_floor``: pyzmq REQ/REP, plain UDP sockets, two
shared-memory counters), then a lockstep run of ``scenarios/rover_openloop.toml``
(RoverPlant with the ``openloop`` controller in its own process; ``--plant rig``
for ``scenarios/rig_openloop.toml``) whose
per-tick bus time (round trip less the controller's own compute time) is read
from its ``run.json``. Reported: floor and bus medians and p99 (us), their
ratio (the issue's bar: <= 1.5), plant step and controller compute medians,
and ``rtf_total``. Nothing is pinned to a CPU, in both measurements alike.

The rover plant's sensor frame is 8 + 8 * (108 + 15) = 992 bytes, its command
frame 64 bytes; the floor uses 640 bytes each way.

Usage: ``python benchmarks/bench_lockstep.py [--plant rover|rig] [--duration S] [--only zmq udp ...] [--json]``
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_transport_floor as floor  # noqa: E402

from cosim.orchestrator import run_scenario  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402
from fmus.build import build_fmu  # noqa: E402

SCENARIOS = {"rover": ROOT / "scenarios" / "rover_openloop.toml",
             "rig": ROOT / "scenarios" / "rig_openloop.toml"}
# lockstep transport -> transport name in bench_transport_floor
FLOORS = {"zmq": "zmq-tcp", "zmq-ipc": "zmq-ipc", "udp": "udp-block", "shm": "shm", "inproc": None}


def raw_floor(transport: str, round_trips: int) -> dict[str, float] | None:
    name = FLOORS[transport]
    if name is None:
        return None
    raw_case, _, kind = floor.TRANSPORTS[name]
    return floor.summary([floor.measure(raw_case, kind, round_trips, None)])


def lockstep(transport: str, duration: float, scenario_file: Path) -> dict:
    scenario = load_scenario(scenario_file, [f"duration={duration!r}"])
    with tempfile.TemporaryDirectory() as out:
        outcome = run_scenario(scenario, build_fmu(scenario.plant.model), Path(out),
                               transport=transport)
        record = json.loads((Path(out) / "run.json").read_text())
    if outcome.status != "completed":
        raise RuntimeError(f"{transport}: {outcome.reason}")
    timing = record["timing"]
    return {part: timing[part] for part in ("plant", "bus", "controller")} | {
        "rtf_total": timing["rtf_total"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", choices=list(SCENARIOS), default="rover")
    parser.add_argument("--duration", type=float, default=200.0, help="simulated s per lockstep run")
    parser.add_argument("--round-trips", type=int, default=20_000, help="raw floor round trips")
    parser.add_argument("--only", nargs="+", choices=list(FLOORS), default=list(FLOORS))
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    results = {}
    for transport in args.only:
        base = raw_floor(transport, args.round_trips)
        run = lockstep(transport, args.duration, SCENARIOS[args.plant])
        ratio = run["bus"]["p50_us"] / base["median_us"] if base else None
        results[transport] = {"floor": base, "lockstep": run, "ratio_median": ratio}
    if args.json:
        print(json.dumps({"scenario": SCENARIOS[args.plant].name, "duration_s": args.duration,
                          "transports": results}, indent=2))
        return 0
    print(f"Lockstep {SCENARIOS[args.plant].name}, {args.duration:g} s simulated, per tick (us)")
    print(f"{'transport':10s} {'floor p50':>10s} {'bus p50':>9s} {'ratio':>6s} {'bus p99':>8s} "
          f"{'plant p50':>10s} {'ctrl p50':>9s} {'rtf_total':>10s}")
    for transport, r in results.items():
        lock, base = r["lockstep"], r["floor"]
        floor_text = f"{base['median_us']:10.1f}" if base else f"{'-':>10s}"
        ratio_text = f"{r['ratio_median']:6.2f}" if base else f"{'-':>6s}"
        print(f"{transport:10s} {floor_text} {lock['bus']['p50_us']:9.1f} {ratio_text} "
              f"{lock['bus']['p99_us']:8.1f} {lock['plant']['p50_us']:10.1f} "
              f"{lock['controller']['p50_us']:9.1f} {lock['rtf_total']:10.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
