"""Modelica to C with rumoca 0.9.13, with errors that name file and line."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

from ..build_error import BuildError
from ..sources import UNIT_NAME, CompilationUnit

_PACKAGE_PARENT = Path(__file__).resolve().parents[2]
_POSITION = re.compile(re.escape(UNIT_NAME) + r":(\d+):(\d+)")
_QUOTED_NAME = re.compile(r"'([A-Za-z_][A-Za-z_0-9.]*)'")


@dataclasses.dataclass(frozen=True)
class GeneratedModel:
    """rumoca's fmi2 output for one model, plus its flattened DAE."""

    name: str
    c_source: str
    model_description: str
    dae: dict[str, Any]
    integers: frozenset[str] = frozenset()
    """Variables declared ``Integer`` or ``Boolean`` (array names without subscripts):
    rumoca writes every variable as a Real in modelDescription.xml."""


def compile_model(unit: CompilationUnit, model: str) -> GeneratedModel:
    """Compile ``model`` from ``unit``; BuildError naming file and line on failure.

    rumoca runs in a child process (``rumoca_worker``), so that a compiler
    crash is reported like any other compile error.
    """
    request = json.dumps({"model": model, "text": unit.text, "filename": UNIT_NAME})
    run = subprocess.run([sys.executable, "-m", "fmus.rumoca_0_9_13.worker"], input=request,
                         capture_output=True, text=True, cwd=_PACKAGE_PARENT)
    if run.returncode != 0:
        raise BuildError(f"{unit.location_of_class(model)}: rumoca crashed compiling model "
                         f"'{model}' (exit code {run.returncode}); simplify the construct last "
                         f"changed. {run.stderr.strip()[-500:]}".strip())
    reply = json.loads(run.stdout)
    if "syntax" in reply:
        raise BuildError("\n".join(_diagnostic_line(unit, m) for m in reply["syntax"]))
    if "error" in reply:
        raise BuildError(_located_message(unit, model, reply["error"]))
    files = reply["files"]
    c_name = f"sources/{model.replace('.', '_')}.c"
    if c_name not in files:
        c_name = next(p for p in files if p.endswith(".c"))
    dae = reply["dae"]
    return GeneratedModel(model, files[c_name], files["modelDescription.xml"], dae,
                          _declared_integers(dae, unit))


def _declared_integers(dae: dict[str, Any], unit: CompilationUnit) -> frozenset[str]:
    """Names of the variables whose declaration (``source_span``: type and name) is an
    Integer or Boolean one."""
    data = unit.text.encode("utf-8")
    names = set()
    for group in ("p", "x", "y", "u", "w", "z", "m"):
        for name, var in dae.get(group, {}).items():
            span = var.get("source_span") or {}
            declared = data[span.get("start", 0):span.get("end", 0)].decode("utf-8", "replace")
            if re.match(r"(Integer|Boolean)\s", declared):
                names.add(name)
    return frozenset(names)


def _diagnostic_line(unit: CompilationUnit, message: str) -> str:
    """One ``file:line:col: what`` line per rumoca diagnostic message."""
    summary = next((ln.strip().lstrip("×").strip() for ln in message.splitlines()
                    if ln.strip().startswith("×")), message.splitlines()[0])
    position = _POSITION.search(message)
    if position is None:
        return f"{unit.files[0].path}: {summary}"
    where = unit.location_of_line(int(position.group(1)), int(position.group(2)))
    return f"{where}: {summary}"


def _located_message(unit: CompilationUnit, model: str, message: str) -> str:
    """Attach a file:line to a compile error that rumoca reports without one.

    rumoca's semantic errors name the offending identifier in quotes but give
    no position; the first whole-word occurrence of that identifier in the
    sources is reported as the location.
    """
    first = message.splitlines()[0]
    if " could not be compiled because resolve/parse failed" in first:
        return f"{unit.files[0].path.parent}: model '{model}' not found in the Modelica sources"
    for name in _QUOTED_NAME.findall(message):
        leaf = name.split(".")[-1]
        found = re.search(rf"(?<![\w.]){re.escape(leaf)}(?!\w)", unit.text)
        if found:
            return f"{unit.location_of_offset(found.start())}: {first}"
    return f"{unit.location_of_class(model)}: {first}"
