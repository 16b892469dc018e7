"""The signals ``results.parquet`` keeps: the patterns of ``output.signals`` against a run's columns.

A pattern keeps the signals whose name equals it or matches it as a
case-sensitive fnmatch pattern (``*``, ``?``, ``[seq]``): ``v_r*`` keeps
``v_r[1]`` to ``v_r[3]``, ``v_r[1]`` the one signal of that name (as a pattern its
brackets would be a set). The columns are known once the controller's handshake
has named its diagnostics, so a pattern that matches no signal of the run is
refused when the loop starts, before any file is written.
"""

from __future__ import annotations

import difflib
from fnmatch import fnmatchcase
from typing import Sequence

import numpy as np

SHOWN = 6     # known names in the message of an unmatched pattern


class OutputSignalsError(ValueError):
    """A pattern of ``output.signals`` matches no signal of the run; the message is one
    line naming the field, the pattern and some known names."""


def matches(name: str, pattern: str) -> bool:
    return name == pattern or fnmatchcase(name, pattern)


def kept_columns(names: Sequence[str], patterns: Sequence[str]) -> np.ndarray:
    """The indices, in column order, of the ``names`` that match any of ``patterns``;
    ``OutputSignalsError`` if a pattern matches none of them."""
    unmatched = [p for p in patterns if not any(matches(n, p) for n in names)]
    if unmatched:
        raise OutputSignalsError(f"output.signals: {', '.join(map(repr, unmatched))}: matches no "
                                 f"signal of the run (known: {_known(unmatched[0], names)})")
    return np.array([i for i, n in enumerate(names) if any(matches(n, p) for p in patterns)],
                    dtype=np.intp)


def _known(pattern: str, names: Sequence[str]) -> str:
    """The names closest to ``pattern`` (else the first ones) in column order, and how many
    there are."""
    close = set(difflib.get_close_matches(pattern, names, n=SHOWN, cutoff=0.5))
    shown = [n for n in names if n in close] or list(names[:SHOWN])
    return f"{', '.join(shown)}, ... {len(names)} signals"
