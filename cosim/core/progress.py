"""The progress line on stderr: a loop observer printing simulated time and real-time factor."""

from __future__ import annotations

import sys
import time
from typing import Sequence

import numpy as np

from controller.signals import Signal

from .timing import TickTimer

INTERVAL_S = 0.5  # wall time between two updates of the line


class ProgressLine:
    """``t = ... / ... s   RTF ...`` rewritten in place every ``INTERVAL_S``; the real-time
    factor is the ``timer``'s (an observer notified before this one)."""

    def __init__(self, timer: TickTimer):
        self._timer = timer
        self._dt, self._duration, self._next_report = 0.0, 0.0, 0.0

    def start(self, columns: Sequence[Signal], dt: float, n_ticks: int) -> None:
        self._dt, self._duration, self._next_report = dt, n_ticks * dt, 0.0

    def tick(self, tick: int, row: np.ndarray, plant_ns: int, round_trip_ns: int,
             controller_ns: int) -> None:
        if time.perf_counter() >= self._next_report:
            self._next_report = time.perf_counter() + INTERVAL_S
            sys.stderr.write(f"\r  t = {(tick + 1) * self._dt:8.3f} / {self._duration:g} s   "
                             f"RTF {self._timer.rtf_total():6.1f}")
            sys.stderr.flush()

    def end(self, status: str, reason: str, last_tick: int) -> None:
        sys.stderr.write("\n")
