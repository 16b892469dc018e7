"""The chassis-controller interface.

A controller is a discrete-time system stepped once per tick (t = tick * dt):

* ``reset(params, dt)`` configures it for a run and returns nothing; after it,
  the ports are fixed:
* ``inputs``: the signals it reads, a subset of what the orchestrator offers
  (plant sensor outputs and the reference trajectory, see ``cosim.frames``);
* ``outputs``: the commands it writes, each the name of a plant input;
* ``diagnostics``: named values published every tick (may be empty);
* ``step(tick, u) -> y``: ``u`` holds the ``inputs`` in order, ``y`` the
  ``outputs`` in order (float64 vectors); ``diagnostic_values()`` the
  diagnostics of the last step.

A controller must be deterministic: the same ``reset`` and the same input
sequence give bit-identical outputs.

``plant_parameters`` names plant parameters the controller needs (e.g. the
plant's servo modes); the orchestrator sets them over the scenario's.
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar, Mapping

import numpy as np

from .signals import Signal


class ControllerConfigError(ValueError):
    """A controller parameter is missing or invalid (message names it)."""


class Controller(abc.ABC):
    inputs: tuple[Signal, ...] = ()
    outputs: tuple[Signal, ...] = ()
    diagnostics: tuple[Signal, ...] = ()
    plant_parameters: ClassVar[Mapping[str, float]] = {}

    @abc.abstractmethod
    def reset(self, params: Mapping[str, Any], dt: float) -> None:
        """Configure for a run with step ``dt`` (s) and fix the ports."""

    @abc.abstractmethod
    def step(self, tick: int, u: np.ndarray) -> np.ndarray:
        """Commands for tick ``tick`` from the inputs ``u``."""

    def diagnostic_values(self) -> np.ndarray:
        """Diagnostics of the last step, in ``diagnostics`` order."""
        return np.empty(0)
