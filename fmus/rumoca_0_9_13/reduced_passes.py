"""Reduced passes of rumoca's ``compute_algebraics``: the statements an evaluation needs.

rumoca 0.9.13's ``compute_algebraics`` assigns every algebraic variable and
output, one statement per line (``name = expr;`` followed by its store
``m->y[k] = name;``). Most derivative evaluations of the runtime's RK4 need
fewer:

- a **stage pass** (RK4 stages, and sub-step ends whose outputs nobody reads)
  runs only the statements the derivative code reads, directly or through
  other statements: the closure of ``compute_derivatives``' reads;
- an **input pass** (the first evaluation of ``fmi2DoStep``, at the states
  of the last full pass, after only the inputs were set) runs only the
  statements of the stage pass that read an input or the time, directly or
  through other statements; every other value the derivatives read still
  holds what the last full pass gave it.

Both keep rumoca's order and text, so every value they compute is the one a
full pass computes: results are bit-identical. They store in ``m->y`` only
what the derivative code reads from there; every other value a statement
reads was computed earlier in the same pass (the freshness below), and a
step ends with a full pass that stores everything (what ``fmi2GetReal`` and
the next input pass read). That holds when every
statement the pass runs reads only values that are fresh when it runs; the
build checks it by simulating the pass (as ``evaluation_order`` does for the
full pass) and otherwise falls back to the full pass. It also falls back for
models this analysis does not cover: more than one pass needed, event
indicators or discrete variables (whose code reads algebraics the closure
does not see), a statement that reads an array through a pointer alias, or
any line of ``compute_algebraics`` it does not recognize.

rumoca ends ``compute_derivatives`` with a second full pass "after
derivatives" and the outputs. The second pass changes a value only if a
statement reads a derivative (``der_*``); when none does, the build drops it
(``trailing_pass`` False) and the runtime computes the outputs only in a full
pass.
"""

from __future__ import annotations

import dataclasses
import re

from .evaluation_order import derivative_reads, function_body

_STATEMENT = re.compile(r"^\s+(\w+) = (.*);\s*(?:/\*.*\*/)?$")
_STORE = re.compile(r"^\s+m->[yw]\[\d+\] = (\w+);\s*(?:/\*.*\*/)?$")
_DECLARATION = re.compile(r"^\s+(?:const )?double(\*)? (\w+) = [^;]*;$")
_IDENTIFIER = re.compile(r"\b[A-Za-z_]\w*\b")
_NOISE = re.compile(r"^\s*(?:$|/\*.*\*/$|\(void\)[^;]*;(?:\s*\(void\)[^;]*;)*$)")


@dataclasses.dataclass(frozen=True)
class ReducedPasses:
    """The C functions ``compute_algebraics_stage`` and ``compute_algebraics_inputs``
    (each the full pass when its reduction does not apply), ``cosim_sets_input`` and
    the dispatch ``cosim_algebraics``; the statement counts (-1: not analysed).

    ``reduced``: the runtime may end a sub-step and begin a step with a stage pass
    (else those stay full, as rumoca has them); ``trailing_pass``: rumoca's second
    full pass after the derivatives stays; ``fallback``: why a pass is the full one."""

    c_functions: str
    full_statements: int
    stage_statements: int
    input_statements: int
    reduced: bool
    trailing_pass: bool
    fallback: str = ""


def reduced_passes(c_source: str, input_vrs: frozenset[int]) -> ReducedPasses:
    """The reduced passes of rumoca's C code; ``input_vrs`` are the value references of
    the inputs an importer sets (the runtime's own inputs excluded)."""
    body = function_body(c_source, "compute_algebraics")
    trailing = bool(re.search(r"^\s+\w+ = .*\bder_\w+", body, re.M))
    defines = {k: int(v) for k, v in re.findall(r"#define (N_\w+)\s+(\d+)", c_source)}
    slots = {vr - (2 * defines["N_STATES"] + defines["N_ALGEBRAICS"]) for vr in input_vrs}
    why = _unsupported(defines, body, trailing, c_source)
    if not why and not all(0 <= k < defines["N_INPUTS"] for k in slots):
        why = "an input's value reference lies outside rumoca's input range"
    statements = _statements(body) if not why else None
    if statements is None:
        why = why or "compute_algebraics has a line the analysis does not recognize"
        return ReducedPasses(_fallback_functions(), -1, -1, -1, False, trailing, why)
    locals_ = {name for name, _ in statements}
    read = derivative_reads(c_source)
    stage = _closure(read, statements)
    varying = _input_names(body, slots) | {"t", "time"}
    inputs = _dependents(varying, statements) & stage
    input_fallback = "" if _fresh_after(inputs, statements, locals_ - inputs) else \
        "an input-dependent statement reads one that the pass computes later"
    functions = (_pass_function(body, "compute_algebraics_stage", stage, read)
                 + (_pass_function(body, "compute_algebraics_inputs", inputs, read)
                    if not input_fallback else _alias("compute_algebraics_inputs"))
                 + _input_table(slots, defines["N_INPUTS"]) + _DISPATCH)
    return ReducedPasses(functions, len(statements), len(stage),
                         len(inputs) if not input_fallback else len(statements),
                         True, trailing, input_fallback)


def _unsupported(defines: dict[str, int], body: str, trailing: bool, c_source: str) -> str:
    """Why the reduction does not apply to this model, or ''."""
    for name in ("N_EVENT_INDICATORS", "N_DISCRETE_REAL", "N_DISCRETE_VAL"):
        if defines.get(name, 0):
            return f"the model has {name} > 0"
    if trailing:
        return "a statement reads a derivative (der_*)"
    if line := _unknown_derivative_line(c_source):
        return f"compute_derivatives has a line the analysis does not recognize: {line}"
    pointers = set(re.findall(r"^\s+(?:const )?double\* (\w+) = ", body, re.M))
    for line in body.splitlines():
        match = _STATEMENT.match(line)
        if match and not line.lstrip().startswith(("double", "const")) \
                and pointers & set(_IDENTIFIER.findall(match.group(2))):
            return f"a statement reads an array through a pointer alias: {line.strip()}"
    return ""


_DERIVATIVE_TEMPORARY = re.compile(r"^\s+double __r\d+ = (.*);$")
_DERIVATIVE_STORE = re.compile(r"^\s+m->xdot\[\d+\] = __r\d+;$")
_UNPACK = re.compile(r"^\s+(?:const )?double\*? \w+ = &?m->\w+(?:\[\d+\])?;$")
_DERIVATIVE_FRAME = {"    compute_algebraics(m);", "    memset(m->xdot, 0, sizeof(m->xdot));",
                     "    compute_outputs(m);", "    m->dirty_values = 0;"}
_MATH = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp",
         "log", "log10", "sqrt", "pow", "fabs", "fmin", "fmax", "floor", "ceil", "fmod"}


def _unknown_derivative_line(c_source: str) -> str:
    """The first line of ``compute_derivatives`` that is not one of rumoca's known forms, or
    ''. Known: copies out of ``m``, the calls of the passes and outputs, the reset of ``xdot``, and
    temporaries ``double __rN = expr;`` whose expr reads only other temporaries, values by
    slot (``__rumoca_solve_y``, ``__rumoca_solve_p``), numbers and C math functions, each
    stored as ``m->xdot[k] = __rN;``. Anything else could read an algebraic the closure
    does not see."""
    for line in function_body(c_source, "compute_derivatives").splitlines()[1:]:
        if _UNPACK.match(line) or _NOISE.match(line) or line.rstrip() in _DERIVATIVE_FRAME \
                or _DERIVATIVE_STORE.match(line):
            continue
        temporary = _DERIVATIVE_TEMPORARY.match(line)
        if temporary:
            expression = re.sub(r"__rumoca_solve_[yp]\(m, \d+\)|__r\d+", "", temporary.group(1))
            if set(_IDENTIFIER.findall(re.sub(r"\d+\.?\d*(?:[eE][-+]?\d+)?", "", expression))) <= _MATH:
                continue
        return line.strip()
    return ""


def _statements(body: str) -> list[tuple[str, set[str]]] | None:
    """The assignments of ``compute_algebraics`` in order, with the identifiers each
    reads; None if a line is neither a declaration, a statement, a store, nor noise."""
    lines = body.splitlines()[1:]   # after the signature
    statements = []
    for line in lines:
        if _DECLARATION.match(line) or _STORE.match(line) or _NOISE.match(line):
            continue
        match = _STATEMENT.match(line)
        if not match:
            return None
        statements.append((match.group(1), set(_IDENTIFIER.findall(match.group(2)))))
    return statements


def _input_names(body: str, input_slots: frozenset[int]) -> set[str]:
    """The C names of the inputs at ``input_slots`` of ``m->u``."""
    return {name for name, k in re.findall(r"^\s+const double (\w+) = m->u\[(\d+)\];", body, re.M)
            if int(k) in input_slots}


def _closure(roots: set[str], statements: list[tuple[str, set[str]]]) -> set[str]:
    """The statements' names that ``roots`` need, themselves included."""
    reads: dict[str, set[str]] = {}
    for name, names in statements:
        reads.setdefault(name, set()).update(names)
    needed, todo = set(), [r for r in roots if r in reads]
    while todo:
        name = todo.pop()
        if name not in needed:
            needed.add(name)
            todo.extend(n for n in reads[name] if n in reads)
    return needed


def _dependents(varying: set[str], statements: list[tuple[str, set[str]]]) -> set[str]:
    """The statements' names that read ``varying`` names, directly or through others."""
    dependent: set[str] = set()
    changed = True
    while changed:
        changed = False
        for name, reads in statements:
            if name not in dependent and reads & (varying | dependent):
                dependent.add(name)
                changed = True
    return dependent


def _fresh_after(run: set[str], statements: list[tuple[str, set[str]]], fresh: set[str]) -> bool:
    """True if running only the statements ``run`` in order, starting from ``fresh``
    values, reads only fresh ones (and so leaves every value of ``run`` fresh)."""
    fresh = set(fresh)
    for name, reads in statements:
        if name in run:
            if not reads & run <= fresh:
                return False
            fresh.add(name)
    return True


def _pass_function(body: str, name: str, keep: set[str], stored: set[str]) -> str:
    """``compute_algebraics`` under another name with only the statements of ``keep``, the
    stores of those in ``stored`` (what the derivative code reads from ``m->y``, ``m->w``;
    the others are read within the pass, from its locals) and the declarations they use."""
    kept = []
    for line in body.splitlines()[1:]:
        statement, store = _STATEMENT.match(line), _STORE.match(line)
        if store:
            if store.group(1) in keep & stored:
                kept.append(line)
        elif statement and not _DECLARATION.match(line):
            if statement.group(1) in keep:
                kept.append(line)
        elif line.strip():
            kept.append(line)
    used = {n for line in kept if not _DECLARATION.match(line)
            for n in _IDENTIFIER.findall(re.sub(r"/\*.*?\*/", "", line))}
    for line in reversed(kept):   # a declaration may read an earlier one
        declaration = _DECLARATION.match(line)
        if declaration and declaration.group(2) in used:
            used |= set(_IDENTIFIER.findall(re.sub(r"->\w+", "", line.split("=", 1)[1])))
    lines = [line for line in kept
             if not (d := _DECLARATION.match(line)) or d.group(2) in used]
    return f"static void {name}(ModelInstance* m) {{\n" + "\n".join(lines) + "\n}\n\n"


def _alias(name: str) -> str:
    return f"static void {name}(ModelInstance* m) {{ compute_algebraics(m); }}\n\n"


def _input_table(slots: set[int], n_inputs: int) -> str:
    """``cosim_sets_input(vr)``: 1 for the value reference of an input an importer sets."""
    flags = ", ".join("1" if k in slots else "0" for k in range(max(n_inputs, 1)))
    return (f"static const unsigned char cosim_is_input[{max(n_inputs, 1)}] = {{{flags}}};\n"
            "static int cosim_sets_input(fmi2ValueReference vr) {\n"
            "    return vr >= VR_U && vr < VR_U + N_INPUTS && cosim_is_input[vr - VR_U];\n}\n\n")


_DISPATCH = """/* The pass of compute_algebraics that cosim_pass asks for (compute_derivatives' first). */
static void cosim_algebraics(ModelInstance* m) {
    switch (cosim_pass) {
    case COSIM_PASS_STAGE: compute_algebraics_stage(m); break;
    case COSIM_PASS_INPUTS: compute_algebraics_inputs(m); break;
    default: compute_algebraics(m);
    }
}
"""


def _fallback_functions() -> str:
    return (_alias("compute_algebraics_stage") + _alias("compute_algebraics_inputs")
            + "static int cosim_sets_input(fmi2ValueReference vr) { (void)vr; return 0; }\n\n"
            + _DISPATCH)
