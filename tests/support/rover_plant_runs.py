"""Stepping the RoverPlant FMU for the plant tests: recorded variables per tick."""

from __future__ import annotations

import numpy as np

from cosim.core.plant import FmuPlant

STEP = 1e-3                      # s, communication step


def ports(name: str, size: int = 6) -> list[str]:
    """The element names name[1] .. name[size] of an array variable."""
    return [f"{name}[{k}]" for k in range(1, size + 1)]


def run(fmu, parameters: dict, n_ticks: int, record: list[str], inputs=None) -> np.ndarray:
    """Values of ``record`` at ticks 0..n_ticks; ``inputs(tick)`` gives the 24 inputs (None:
    the start values)."""
    with FmuPlant(fmu, STEP, parameters) as plant:
        out = np.empty((n_ticks + 1, len(record)))
        out[0] = plant.get(record)
        for tick in range(n_ticks):
            if inputs is not None:
                plant.set_inputs(inputs(tick))
            plant.step(tick)
            out[tick + 1] = plant.get(record)
    return out
