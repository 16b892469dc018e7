"""Modelica to C with rumoca 0.9.13, with errors that name file and line."""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import rumoca

from .build_error import BuildError
from .sources import UNIT_NAME, CompilationUnit

_POSITION = re.compile(re.escape(UNIT_NAME) + r":(\d+):(\d+)")
_QUOTED_NAME = re.compile(r"'([A-Za-z_][A-Za-z_0-9.]*)'")


@dataclasses.dataclass(frozen=True)
class GeneratedModel:
    """rumoca's fmi2 output for one model, plus its flattened DAE."""

    name: str
    c_source: str
    model_description: str
    dae: dict[str, Any]


def compile_model(unit: CompilationUnit, model: str) -> GeneratedModel:
    """Compile ``model`` from ``unit``; BuildError with file:line on failure."""
    _raise_on_syntax_errors(unit, model)
    try:
        compiled = rumoca.Session(roots=[]).loads(unit.text, model=model, filename=UNIT_NAME)
        files = {f.path: f.content for f in compiled.codegen("fmi2").files}
        dae = compiled.to_dict()
    except rumoca.RumocaError as err:
        raise BuildError(_located_message(unit, model, str(err))) from None
    c_name = f"sources/{model.replace('.', '_')}.c"
    if c_name not in files:
        c_name = next(p for p in files if p.endswith(".c"))
    return GeneratedModel(model, files[c_name], files["modelDescription.xml"], dae)


def _raise_on_syntax_errors(unit: CompilationUnit, model: str) -> None:
    errors = [d for d in rumoca.validate_source(unit.text, model=model, filename=UNIT_NAME)
              if d.level == "error"]
    if errors:
        raise BuildError("\n".join(_diagnostic_line(unit, d.message) for d in errors))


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
    return f"{unit.files[0].path}: {first}"
