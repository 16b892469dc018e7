"""``openloop``: replays a command schedule from the scenario (for tests and rigs).

Parameters::

    commands = { <plant input> = [[t0, value0], [t1, value1], ...], ... }
    units    = { <plant input> = "N.m", ... }        # optional, checked against the plant

Each command is piecewise constant: ``value_j`` holds from ``t_j`` (s) until
the next entry; before ``t0`` the command is 0. Times must increase. The
controller reads no sensors; its only diagnostic is none.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .base import Controller, ControllerConfigError
from .registry import register
from .signals import Signal


@register("openloop")
class OpenLoop(Controller):

    def reset(self, params: Mapping[str, Any], dt: float) -> None:
        commands = params.get("commands")
        if not isinstance(commands, Mapping) or not commands:
            raise ControllerConfigError("openloop: params.commands must map plant inputs to "
                                        "[[t, value], ...] lists")
        units = params.get("units", {})
        self.outputs = tuple(Signal(name, units.get(name, "")) for name in commands)
        self._changes: dict[int, list[tuple[int, float]]] = {}  # tick -> [(output, value)]
        for i, (name, schedule) in enumerate(commands.items()):
            for tick, value in zip(*_schedule(name, schedule, dt)):
                self._changes.setdefault(int(tick), []).append((i, float(value)))
        self._y = np.zeros(len(self.outputs))

    def step(self, tick: int, u: np.ndarray) -> np.ndarray:
        """The commands at ``tick``; ticks must come in order from 0 (a lockstep run)."""
        for i, value in self._changes.get(tick, ()):
            self._y[i] = value
        return self._y.copy()


def _schedule(name: str, schedule: Any, dt: float) -> tuple[np.ndarray, np.ndarray]:
    try:
        table = np.asarray(schedule, dtype=float)
    except (TypeError, ValueError):
        table = None
    if table is None or table.ndim != 2 or table.shape[1] != 2 or len(table) == 0:
        raise ControllerConfigError(f"openloop: params.commands.{name}: {schedule!r} is not a "
                                    "list of [t, value] pairs")
    if np.any(np.diff(table[:, 0]) <= 0):
        raise ControllerConfigError(f"openloop: params.commands.{name}: times must increase")
    return np.round(table[:, 0] / dt).astype(np.int64), table[:, 1]
