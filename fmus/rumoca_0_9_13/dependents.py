"""Re-evaluation of parameter bindings and start expressions at initialization.

rumoca 0.9.13 evaluates bindings and start expressions once, in
``initialize_defaults()`` at instantiation, so a parameter set before
initialization does not reach the parameters and start values that depend on
it. This module derives ``cosim_update_dependents()`` from that function: the
same statements in the same order, except that every value with a literal
default (a free parameter, an input, a literal start) is *read* from the
instance instead of being reset, while every value given by an expression is
recomputed from the values read before it.
"""

from __future__ import annotations

import dataclasses
import re

from ..build_error import BuildError

_FUNCTION = re.compile(r"static void initialize_defaults\(ModelInstance\* m\) \{\n(.*?)\n\}",
                       re.S)
_NUMBER = r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?"
_ASSIGN_LOCAL = re.compile(r"^(?P<local>\w+) = (?P<expr>.+);$")
_STORE = re.compile(r"^m->(?P<group>[a-z_]+)\[(?P<index>\d+)\] = (?P<expr>.+?);(\s*/\* (?P<name>.+) \*/)?$")
_LITERAL = re.compile(rf"^\(?{_NUMBER}\)?$")
_KEEP = re.compile(r"^(double\*? \w+ = .+;|m->dirty_values = 1;)$")


@dataclasses.dataclass(frozen=True)
class Dependents:
    c_function: str
    """C source of ``static void cosim_update_dependents(ModelInstance* m)``."""
    parameters: frozenset[str]
    """Names of parameters computed from other parameters (calculatedParameter)."""
    states: frozenset[str]
    """Names of variables whose start is computed from parameters."""


def derive_dependents(c_source: str) -> Dependents:
    """Build ``cosim_update_dependents()`` from rumoca's ``initialize_defaults()``."""
    match = _FUNCTION.search(c_source)
    if match is None:
        raise BuildError("rumoca output has no initialize_defaults(): unsupported toolchain output")
    # Drop whole-line comments (they may span lines); keep trailing /* name */ tags.
    text = re.sub(r"(?ms)^\s*/\*.*?\*/", "", match.group(1))
    lines = [ln.strip() for ln in text.splitlines()]
    body, parameters, states = [], set(), set()
    pending: tuple[str, str] | None = None   # (local, expr) awaiting its store
    for line in lines:
        if line == "m->time = 0.0;" or not line:
            continue
        store = _STORE.match(line)
        local = _ASSIGN_LOCAL.match(line)
        if store:
            group, index, expr = store["group"], store["index"], store["expr"]
            slot = f"m->{group}[{index}]"
            if pending and expr == pending[0]:
                name, value = pending
                if _LITERAL.match(value):
                    body.append(f"{name} = {slot};")
                else:
                    body += [f"{name} = {value};", f"{slot} = {name};"]
                    _record(group, store["name"] or name, parameters, states)
                pending = None
            elif not _LITERAL.match(expr):
                body.append(f"{slot} = {expr};")
                _record(group, store["name"] or slot, parameters, states)
        elif local and not line.startswith("double"):
            if pending:
                body.append(f"{pending[0]} = {pending[1]};")
            pending = (local["local"], local["expr"])
        elif _KEEP.match(line):
            body.append(line)
        else:
            raise BuildError(f"unexpected statement in rumoca initialize_defaults(): {line!r}")
    if pending:
        body.append(f"{pending[0]} = {pending[1]};")
    c_function = ("static void cosim_update_dependents(ModelInstance* m) {\n"
                  + "".join(f"    {ln}\n" for ln in body) + "}\n")
    return Dependents(c_function, frozenset(parameters), frozenset(states))


def _record(group: str, name: str, parameters: set[str], states: set[str]) -> None:
    if group == "p":
        parameters.add(name)
    elif group in ("x", "y", "w", "z", "m"):
        states.add(name)
