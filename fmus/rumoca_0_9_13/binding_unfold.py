"""Keep parameter-dependent bindings and start values as expressions.

rumoca 0.9.13 constant-folds a binding such as ``parameter Real k2 = 2*k`` or
``Real x(start = 2*k)`` into the literal of its default value, so setting ``k``
later would leave ``k2`` and the start of ``x`` stale. It does not fold
expressions under ``noEvent(...)``, which is semantically a no-op in a binding.
This pass finds every binding that was folded (a literal in the flattened
model whose source text is not a literal) and wraps its source text in
``noEvent(...)``; the build then compiles the rewritten sources.
"""

from __future__ import annotations

import re
from typing import Any, Iterator

from ..sources import CompilationUnit

_LITERAL = re.compile(r"^\s*([+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|true|false)\s*$")
_VARIABLE_GROUPS = ("p", "x", "y", "u", "w", "z", "m")


def folded_bindings(dae: dict[str, Any], unit: CompilationUnit) -> list[tuple[int, int]]:
    """Character spans ``(start, end)`` of folded non-literal bindings in ``unit``."""
    data = unit.text.encode("utf-8")
    spans = set()
    for start, end in _literal_start_spans(dae):
        text = data[start:end].decode("utf-8", errors="replace")
        if not _LITERAL.match(text) and not text.lstrip().startswith("noEvent"):
            spans.add((len(data[:start].decode("utf-8")), len(data[:end].decode("utf-8"))))
    return sorted(spans)


def unfold(unit: CompilationUnit, spans: list[tuple[int, int]]) -> CompilationUnit:
    """``unit`` with each span's text wrapped in ``noEvent(...)``."""
    return unit.with_text_replaced(
        [(start, end, f"noEvent({unit.text[start:end]})") for start, end in spans])


def _literal_start_spans(dae: dict[str, Any]) -> Iterator[tuple[int, int]]:
    for group in _VARIABLE_GROUPS:
        for variable in dae.get(group, {}).values():
            literal = (variable.get("start") or {}).get("Literal")
            span = (literal or {}).get("span")
            declared = variable.get("source_span") or {}
            # A variable without a binding gets a default literal whose span is
            # its own declaration; only a span outside the declared name is a binding.
            if span and span["end"] > span["start"] and not (
                    span["start"] < declared.get("end", -1)
                    and declared.get("start", -1) < span["end"]):
                yield span["start"], span["end"]
