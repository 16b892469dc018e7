"""Lockstep overhead per transport beside the raw round-trip floor of that transport.

For each transport, in one run: a lockstep run of ``scenarios/rover_openloop.toml``
(RoverPlant with the ``openloop`` controller in its own process; ``--plant rig``
for ``scenarios/rig_openloop.toml``) whose per-tick bus time (round trip less
the controller side's time; ``cosim.core.timing``) is read from its ``run.json``, then the raw
ping-pong floor between two Python processes (``bench_transport_floor``:
pyzmq REQ/REP, plain UDP sockets blocking or busy-polled, two shared-memory
counters) with the run's own frame sizes (``run.json`` ``frame_bytes``; the
rover's are 1088 bytes up, 64 down with the openloop controller). UDP runs twice, with ``bus.udp_poll``
block and busy, each beside its own floor (``udp`` selects both). Reported:
floor and bus medians and p99 (us), their ratio (the issue's bar: <= 1.5),
plant step, controller-side and orchestrator medians (``cosim.core.timing``: the
four add up to the tick), and ``rtf_total``. Nothing is
pinned to a CPU, in both measurements alike.

Usage: ``python benchmarks/bench_lockstep.py [--plant rover|rig] [--duration S] [--only shm udp ...] [--json]``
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

from cosim.core.orchestrator import run_scenario  # noqa: E402
from cosim.core.scenario import load_scenario  # noqa: E402
from fmus.build import build_fmu  # noqa: E402

SCENARIOS = {"rover": ROOT / "scenarios" / "rover_openloop.toml",
             "rig": ROOT / "scenarios" / "rig_openloop.toml"}
# benchmark case -> (lockstep transport, bus.udp_poll, transport name in bench_transport_floor)
CASES = {"zmq": ("zmq", "block", "zmq-tcp"), "zmq-ipc": ("zmq-ipc", "block", "zmq-ipc"),
         "udp-block": ("udp", "block", "udp-block"), "udp-busy": ("udp", "busy", "udp-busy"),
         "shm": ("shm", "block", "shm"), "inproc": ("inproc", "block", None)}
ALIASES = {"udp": ["udp-block", "udp-busy"]}


def raw_floor(name: str | None, round_trips: int, frame_bytes: dict) -> dict[str, float] | None:
    if name is None:
        return None
    raw_case, _, kind = floor.TRANSPORTS[name]
    return floor.summary([floor.measure(raw_case, kind, round_trips, None,
                                        frame_bytes["sensor"], frame_bytes["command"])])


def lockstep(transport: str, udp_poll: str, duration: float, scenario_file: Path) -> dict:
    scenario = load_scenario(scenario_file, [f"duration={duration!r}", f'bus.udp_poll="{udp_poll}"'])
    with tempfile.TemporaryDirectory() as out:
        outcome = run_scenario(scenario, build_fmu(scenario.plant.model), Path(out),
                               transport=transport)
        record = json.loads((Path(out) / "run.json").read_text())
    if outcome.status != "completed":
        raise RuntimeError(f"{transport}: {outcome.reason}")
    timing = record["timing"]
    return {part: timing[part] for part in ("plant", "bus", "controller", "orchestrator")} | {
        "rtf_total": timing["rtf_total"], "frame_bytes": record["frame_bytes"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", choices=list(SCENARIOS), default="rover")
    parser.add_argument("--duration", type=float, default=200.0, help="simulated s per lockstep run")
    parser.add_argument("--round-trips", type=int, default=20_000, help="raw floor round trips")
    parser.add_argument("--only", nargs="+", choices=list(CASES) + list(ALIASES), default=list(CASES))
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    results = {}
    for case in [c for name in args.only for c in ALIASES.get(name, [name])]:
        transport, udp_poll, floor_name = CASES[case]
        run = lockstep(transport, udp_poll, args.duration, SCENARIOS[args.plant])
        base = raw_floor(floor_name, args.round_trips, run["frame_bytes"])
        ratio = run["bus"]["p50_us"] / base["median_us"] if base else None
        results[case] = {"floor": base, "lockstep": run, "ratio_median": ratio}
    if args.json:
        print(json.dumps({"scenario": SCENARIOS[args.plant].name, "duration_s": args.duration,
                          "transports": results}, indent=2))
        return 0
    print(f"Lockstep {SCENARIOS[args.plant].name}, {args.duration:g} s simulated, per tick (us)")
    print(f"{'transport':10s} {'floor p50':>10s} {'floor p99':>10s} {'bus p50':>9s} {'ratio':>6s} "
          f"{'bus p99':>8s} {'plant p50':>10s} {'ctrl p50':>9s} {'orch p50':>9s} {'rtf_total':>10s}")
    for transport, r in results.items():
        lock, base = r["lockstep"], r["floor"]
        floor_text = f"{base['median_us']:10.1f} {base['p99_us']:10.1f}" if base else f"{'-':>10s} {'-':>10s}"
        ratio_text = f"{r['ratio_median']:6.2f}" if base else f"{'-':>6s}"
        print(f"{transport:10s} {floor_text} {lock['bus']['p50_us']:9.1f} {ratio_text} "
              f"{lock['bus']['p99_us']:8.1f} {lock['plant']['p50_us']:10.1f} "
              f"{lock['controller']['p50_us']:9.1f} {lock['orchestrator']['p50_us']:9.1f} "
              f"{lock['rtf_total']:10.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
