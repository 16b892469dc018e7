"""How often rumoca's ``compute_algebraics`` must run before the derivatives are fresh.

rumoca 0.9.13 computes the outputs (``m->w``) in ``compute_algebraics`` before
the local algebraics (``m->y``), and the locals in its own order, which is not
always a dependency order (equations reading a state that is the derivative of
another, plain aliases, arrays assigned piecewise are put last). A variable read
before it is computed holds the value of the previous evaluation, so RK4
stages would see stale forces. This module reads the generated C, simulates
which values are fresh after each pass, and returns the number of passes after
which every value the derivatives read is fresh; the runtime makes that many
passes per evaluation (``COSIM_ALGEBRAIC_PASSES``). Models written by the rule
of ``fmus/modelica`` (dynamics read locals, outputs alias locals) need one.
"""

from __future__ import annotations

import re

from ..build_error import BuildError

MAX_PASSES = 8


def function_body(c_source: str, name: str) -> str:
    start = c_source.index(f"static void {name}(ModelInstance* m) {{")
    return c_source[start:c_source.index("\n}\n", start)]


def _assignments(c_source: str) -> tuple[list[tuple[str, set[str]]], set[str], set[str]]:
    """The assignments of ``compute_algebraics`` in order, with the variables each reads,
    and the sets of local algebraics and outputs."""
    body = function_body(c_source, "compute_algebraics")
    local = set(re.findall(r"^\s+double (\w+) = m->y\[\d+\];", body, re.M))
    outputs = set(re.findall(r"^\s+double (\w+) = m->w\[\d+\];", body, re.M))
    statements = []
    for line in body.splitlines():
        match = re.match(r"^\s+(\w+) = (.*);", line)
        if match and not line.strip().startswith(("double", "const")) \
                and match.group(1) in local | outputs:
            reads = set(re.findall(r"\b[A-Za-z_]\w*\b", match.group(2))) & (local | outputs)
            statements.append((match.group(1), reads))
    return statements, local, outputs


def derivative_reads(c_source: str) -> set[str]:
    """The names of the algebraics and outputs that ``compute_derivatives`` reads (by slot)."""
    n_states = int(re.search(r"#define N_STATES\s+(\d+)", c_source).group(1))
    n_local = int(re.search(r"#define N_ALGEBRAICS\s+(\d+)", c_source).group(1))
    body = function_body(c_source, "compute_algebraics")
    by_slot = {int(k): n for n, k in re.findall(r"^\s+double (\w+) = m->y\[(\d+)\];", body, re.M)}
    by_slot |= {n_local + int(k): n for n, k in re.findall(r"^\s+double (\w+) = m->w\[(\d+)\];", body, re.M)}
    slots = {int(k) - n_states for k in re.findall(
        r"__rumoca_solve_y\(m, (\d+)\)", function_body(c_source, "compute_derivatives"))}
    return {by_slot[k] for k in slots if k in by_slot}


def algebraic_passes(c_source: str, where: str) -> int:
    """Passes of ``compute_algebraics`` after which everything the derivatives read is
    fresh; BuildError if that takes more than MAX_PASSES (a dependency cycle)."""
    if "no equation found" in c_source:
        raise BuildError(f"{where}: a variable has no equation (rumoca left a "
                         "'no equation found' comment in its C code)")
    statements, local, outputs = _assignments(c_source)
    needed = derivative_reads(c_source) | local
    fresh: set[str] = set()
    for passes in range(1, MAX_PASSES + 1):
        for name, reads in statements:
            if reads <= fresh:
                fresh.add(name)
            else:
                fresh.discard(name)
        if needed <= fresh:
            return passes
    stale = sorted(needed - fresh)
    raise BuildError(f"{where}: rumoca's evaluation order leaves {', '.join(stale)} stale after "
                     f"{MAX_PASSES} passes (a dependency cycle among the algebraic equations?)")
