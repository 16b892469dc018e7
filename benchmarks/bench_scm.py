"""Cost of the SCM soil (fmus/scm) for the six wheels of the rover, per RK4 sub-step.

Six wheels (r 0.125 m, b 0.110 m; smooth and with 12 grousers of 1 cm) at the
BB2 contact points roll forward at 0.1 m/s with 20 % slip, sunk 3 cm, over
flat virgin soil of Chrono's demo parameters. One RK4 sub-step of the FMU
runtime is 3 evaluations of all six wheels (the stage points k2, k3, k4) plus
one commit, which also returns the wrenches at the step's end (the next
sub-step's k1, bit for bit what a 4th evaluation would give); a 1 ms
communication step is 4 such sub-steps at the default 0.25 ms. Timed
through the ctypes binding, whose per-call overhead is measured separately and
reported (not subtracted). Times are the process's CPU time (the machines
running this are shared, so wall time is also printed). The shared object is
built before any timing.

Bar (issue 12): six wheels at 1 cm <= 1 ms per step on one core. Anchor:
Chrono's SCM, one wheel, 8.6 ms/step at 1 cm and 2.1 ms at 2 cm with 4 threads
(Chrono src/tests/benchmark_tests/vehicle/SCM_benchmarks.md).

Prints the figures as one JSON object on the last line.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ctypes as C  # noqa: E402

from fmus.scm.binding import Soil, Terrain, WheelState, _State, _Wrench, load  # noqa: E402

R, B = 0.125, 0.110
# wheel contact points of the rover at q_b = 0 (x forward, y left; docs/bb2-geometry.md),
# in the wheel order of (3.2): left front, middle, rear, right rear, middle, front
POSITIONS = [(0.68, 0.60), (0.04, 0.60), (-0.68, 0.60), (-0.68, -0.60), (0.04, -0.60), (0.68, -0.60)]
SPEED, SLIP, SINKAGE = 0.1, 0.2, 0.03
SUBSTEP = 0.25e-3


def states(t: float) -> list[WheelState]:
    omega = SPEED / ((1.0 - SLIP) * R)
    return [WheelState(centre=(x + SPEED * t, y, R - SINKAGE), axis=(0.0, 1.0, 0.0),
                       angle=omega * t, velocity=(SPEED, 0.0, 0.0), omega=(0.0, omega, 0.0))
            for x, y in POSITIONS]


def run(cell: float, n_grousers: int, n_substeps: int) -> dict:
    """Time n_substeps RK4 sub-steps; the wheel states are built as C structures
    beforehand, so the timed loop is the C calls and ctypes' call overhead."""
    lib = load()
    terrain = Terrain(cell=cell, flat=0.0, soil=Soil())
    for _ in POSITIONS:
        terrain.add_wheel(R, B, n_grousers=n_grousers, grouser_height=0.01 if n_grousers else 0.0)
    warmup = 400   # 0.1 s of travel builds the ruts behind the wheels
    for k in range(warmup):
        t = (k + 1) * SUBSTEP
        terrain.commit(states(t), t)
    stage_offsets = (0.5 * SUBSTEP, 0.5 * SUBSTEP, SUBSTEP)   # k2, k3, k4
    plans = []
    for k in range(n_substeps):
        t0 = (warmup + k) * SUBSTEP
        stages = [(t0 + dt, [s._c() for s in states(t0 + dt)]) for dt in stage_offsets]
        end = (_State * 6)(*(s._c() for s in states(t0 + SUBSTEP)))
        plans.append((stages, end, t0 + SUBSTEP))
    out = _Wrench()
    ends = (_Wrench * 6)()
    ptr, evaluate, commit = terrain._ptr, lib.scm_evaluate, lib.scm_commit
    cpu_eval = cpu_commit = wall = 0.0
    visited = contact = 0
    for stages, end, t1 in plans:
        w0, c0 = time.perf_counter(), time.process_time()
        for ts, st in stages:
            for w in range(6):
                evaluate(ptr, w, C.byref(st[w]), ts, C.byref(out))
                visited += out.n_visited
                contact += out.n_contact
        c1 = time.process_time()
        commit(ptr, 6, end, t1, ends)       # also the end-of-step wrenches (next k1)
        c2, w2 = time.process_time(), time.perf_counter()
        cpu_eval += c1 - c0
        cpu_commit += c2 - c1
        wall += w2 - w0
    per_sub = (cpu_eval + cpu_commit) / n_substeps
    return {
        "evaluate_six_wheels_cpu_us": 1e6 * cpu_eval / (3 * n_substeps),
        "commit_six_wheels_cpu_us": 1e6 * cpu_commit / n_substeps,
        "substep_cpu_us": 1e6 * per_sub,
        "substep_wall_us": 1e6 * wall / n_substeps,
        "tick_1ms_cpu_us": 1e6 * per_sub * round(1e-3 / SUBSTEP),
        # one force evaluation and one commit of one wheel: the unit of Chrono's anchor
        "one_wheel_evaluate_and_commit_cpu_us": 1e6 * (cpu_eval / 3 + cpu_commit) / (6 * n_substeps),
        "nodes_visited_per_wheel": visited / (18 * n_substeps),
        "nodes_in_contact_per_wheel": contact / (18 * n_substeps),
    }


def ctypes_overhead_us(terrain: Terrain, n: int = 20000) -> float:
    lib = load()
    c0 = time.perf_counter()
    for _ in range(n):
        lib.scm_committed_time(terrain._ptr)
    return 1e6 * (time.perf_counter() - c0) / n


def main() -> None:
    load()   # build before timing
    figures = {}
    for cell in (0.01, 0.02):
        for grousers in (0, 12):
            res = run(cell, grousers, n_substeps=400)
            tag = f"{int(round(cell * 1000))}mm_{'grousers12' if grousers else 'smooth'}"
            for key, val in res.items():
                if val is not None:
                    figures[f"{tag}_{key}"] = round(val, 2)
            print(f"cell {cell * 100:.0f} cm, {grousers:2d} grousers: evaluate(6 wheels) "
                  f"{res['evaluate_six_wheels_cpu_us']:.1f} us, commit {res['commit_six_wheels_cpu_us']:.1f} us, "
                  f"RK4 sub-step (3 evaluations + commit) {res['substep_cpu_us']:.1f} us CPU ({res['substep_wall_us']:.1f} us wall), "
                  f"1 ms tick {res['tick_1ms_cpu_us']:.1f} us CPU; {res['nodes_visited_per_wheel']:.0f} nodes "
                  f"visited, {res['nodes_in_contact_per_wheel']:.0f} in contact per wheel")
    terrain = Terrain(flat=0.0)
    figures["ctypes_call_overhead_us"] = round(ctypes_overhead_us(terrain), 3)
    figures["anchor_chrono_one_wheel_1cm_4threads_ms"] = 8.6
    figures["anchor_chrono_one_wheel_2cm_4threads_ms"] = 2.1
    figures["bar_six_wheels_1cm_ms"] = 1.0
    figures["load_average_1min"] = round(os.getloadavg()[0], 2)
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
