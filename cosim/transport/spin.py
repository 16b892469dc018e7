"""Busy-wait policy of the shared-memory transport.

A waiter first checks its condition ``SPIN_ITERATIONS`` times back to back
(the reply of a lockstep peer usually arrives within microseconds), then
follows each failed check with ``time.sleep(0)``: that releases the GIL and
enters the kernel, so another runnable task gets the core on this 2-core
machine. Once the wait has lasted ``IDLE_AFTER`` seconds the peer is
evidently busy (or gone) and each check is followed by a real
``IDLE_SLEEP`` sleep, so an idle side stops burning a core; that costs at
most about one ``IDLE_SLEEP`` (plus timer slack) of extra latency, and only
on waits that are already that long.
"""

from __future__ import annotations

import time

SPIN_ITERATIONS = 2000
IDLE_AFTER = 0.005
IDLE_SLEEP = 50e-6
SPIN_RANGE = range(SPIN_ITERATIONS)


class Backoff:
    """The slow phase of a wait that ends at ``deadline`` (a ``time.perf_counter`` value)."""

    __slots__ = ("deadline", "_idle_at")

    def __init__(self, deadline: float):
        self.deadline = deadline
        self._idle_at = time.perf_counter() + IDLE_AFTER

    def pause(self) -> bool:
        """Yield or sleep briefly; False (without pausing) once the deadline has passed."""
        now = time.perf_counter()
        if now >= self.deadline:
            return False
        time.sleep(IDLE_SLEEP if now >= self._idle_at else 0)
        return True
