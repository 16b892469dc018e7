"""Named, unit-carrying signals: the ports of plants and controllers.

A port is an ordered tuple of ``Signal``; values travel as float64 vectors in
that order. ``Ports.index`` maps names to positions so that a system can pick
the entries it needs from a wider vector without dictionaries on the 1 kHz path.
"""

from __future__ import annotations

import dataclasses
from typing import Iterable, Sequence

import numpy as np


@dataclasses.dataclass(frozen=True)
class Signal:
    name: str
    unit: str = ""
    description: str = ""

    def as_dict(self) -> dict[str, str]:
        return dataclasses.asdict(self)


def signals(names: Iterable[str], units: dict[str, str] | None = None,
            descriptions: dict[str, str] | None = None) -> tuple[Signal, ...]:
    """Signals for ``names`` with units and descriptions looked up by name."""
    units, descriptions = units or {}, descriptions or {}
    return tuple(Signal(n, units.get(n, ""), descriptions.get(n, "")) for n in names)


def names(port: Sequence[Signal]) -> tuple[str, ...]:
    return tuple(s.name for s in port)


def selector(source: Sequence[Signal], wanted: Sequence[Signal]) -> np.ndarray:
    """Indices into ``source`` of the ``wanted`` signals; KeyError names what is missing."""
    position = {s.name: i for i, s in enumerate(source)}
    missing = [s.name for s in wanted if s.name not in position]
    if missing:
        raise KeyError(", ".join(missing))
    return np.array([position[s.name] for s in wanted], dtype=np.intp)
