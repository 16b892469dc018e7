"""Replay a recorded run through the numpy controller and the compiled kernel, and compare.

A run's ``results.parquet`` holds one row per tick with the sensor columns the controller
read, the commands it wrote and its ``diag.*`` diagnostics. ``replay`` feeds the recorded
inputs, tick by tick, to a fresh controller or kernel; ``relative_differences`` compares two
sets of signals the way ``scripts/reference_runs.py`` does: per signal, the largest
difference relative to the reference signal's range (max - min over the run), or absolute
where that range is below ``RANGE_FLOOR`` (zero, or round-off). Identical values (also inf) count as no difference.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pyarrow.parquet as pq

from ..atc2 import Atc2Controller
from ..icr import IcrController
from .atc2_kernel import Atc2Kernel
from .icr_kernel import IcrKernel

CONTROLLERS = {"atc2": (Atc2Controller, Atc2Kernel), "icr": (IcrController, IcrKernel)}


def signal_names(controller: str) -> tuple[list[str], list[str]]:
    """(input columns, command and ``diag.*`` columns) of ``controller`` in a results file."""
    cls = CONTROLLERS[controller][0]
    return ([s.name for s in cls.inputs],
            [s.name for s in cls.outputs] + [f"diag.{s.name}" for s in cls.diagnostics])


def read_run(path: Path, controller: str, stop: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ticks (n,), inputs (n, n_in), commands and diagnostics (n, n_out)) of a results file."""
    inputs, outputs = signal_names(controller)
    table = pq.read_table(path, columns=["tick"] + inputs + outputs)
    if stop is not None:
        table = table.slice(0, stop)
    columns = lambda names: np.column_stack([table.column(n).to_numpy() for n in names])  # noqa: E731
    return table.column("tick").to_numpy(), np.ascontiguousarray(columns(inputs)), columns(outputs)


def replay(controller: str, params: Mapping[str, Any], dt: float, ticks: np.ndarray,
           inputs: np.ndarray, compiled: bool) -> np.ndarray:
    """Commands and diagnostics (n, n_out) of a fresh numpy controller (``compiled=False``) or
    kernel stepped on the recorded ``inputs`` at ``ticks``."""
    cls, kernel_cls = CONTROLLERS[controller]
    n_out = len(cls.outputs) + len(cls.diagnostics)
    out = np.empty((len(ticks), n_out))
    if compiled:
        kernel = kernel_cls(params, dt)
        n_cmd = len(cls.outputs)
        for k, (tick, u) in enumerate(zip(ticks, inputs)):
            row = out[k]
            kernel.step(int(tick), u, row[:n_cmd], row[n_cmd:])
    else:
        c = cls()
        c.reset(params, dt)
        for k, (tick, u) in enumerate(zip(ticks, inputs)):
            out[k, :len(cls.outputs)] = c.step(int(tick), u)
            out[k, len(cls.outputs):] = c.diagnostic_values()
    return out


RANGE_FLOOR = 1e-9
"""Ranges below this (in the signal's SI unit) are round-off, not signal: the allocation
residual (4.46) is ~1e-13 N throughout, the yaw torque of the normal forces ~1e-15 N m while
the rover drives straight. Such signals are compared by their absolute difference."""


def relative_differences(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Per column (n_out,): max |other - reference| / (max - min of reference), the range
    taken as 1 (absolute difference) where it is below RANGE_FLOOR; 0 where identical."""
    same = (reference == other) | (np.isnan(reference) & np.isnan(other))
    diff = np.where(same, 0.0, np.abs(other - reference))
    finite = np.where(np.isfinite(reference), reference, np.nan)
    with np.errstate(invalid="ignore"):
        span = np.nanmax(finite, axis=0) - np.nanmin(finite, axis=0)
    span = np.where((span >= RANGE_FLOOR) & np.isfinite(span), span, 1.0)
    return np.max(diff, axis=0) / span
