"""Busy-wait policy of the shared-memory transport and busy-polled UDP.

A waiter first checks its condition back to back (the answer of a lockstep
peer on another core usually comes within microseconds, the next request
within a plant step). How long it spins adapts (``SpinPolicy``): long
(``SPIN_ITERATIONS`` checks of a shared-memory word, ~1 ms, or
``SPIN_SECONDS`` of UDP polling) while such spins end the wait; after
``LONG_FAILURES`` in a row that did not, short (``SPIN_SHORT`` checks,
``SPIN_SHORT_SECONDS``), except every ``PROBE_EVERY``-th wait, which spins
long to find out whether that would now succeed. Long spins that keep
failing mean the peer does not run meanwhile, typically because it shares
this core (two spinning sides on a loaded 2-core machine): spinning on would
only delay it, and a waiter the kernel wakes runs soon, whereas one that
spins is the one preempted. A single failure is more often a long wait of
the peer's own (a row group written, a preemption), after which spinning
still pays. After
the spin the transports wait in the kernel (a futex, ``poll``); where they
cannot, ``Backoff`` follows each failed check with ``time.sleep(0)``, which
releases the GIL and enters the kernel, so another runnable task gets the
core, and once the wait has lasted ``IDLE_AFTER`` seconds with a real
``IDLE_SLEEP`` sleep, so an idle side stops burning a core; that costs at
most about one ``IDLE_SLEEP`` (plus timer slack) of extra latency, and only
on waits that are already that long.
"""

from __future__ import annotations

import time

SPIN_ITERATIONS = 25000
"""~1 ms of checks: long enough to catch a model-based controller's reply (ATC2 takes ~0.3
ms), whose wake-up from a kernel sleep costs 30-75 us on these VMs. Measured on the
nominal scenario with ATC2 over shm (30 s): an ~80 us spin gave bus 75 us, controller
347 us, plant 36 us per tick (rtf 1.8); a ~0.6 ms spin 8.6, 307 and 28 us (rtf 2.4)."""
SPIN_RANGE = range(SPIN_ITERATIONS)
SPIN_SHORT = range(100)
SPIN_SECONDS = 1e-3
SPIN_SHORT_SECONDS = 5e-6
PROBE_EVERY = 64
LONG_FAILURES = 3
IDLE_AFTER = 0.005
IDLE_SLEEP = 50e-6


class SpinPolicy:
    """Whether one waiting side's next spin is long, learnt from how its spins ended."""

    __slots__ = ("_long", "_waits", "_failures")

    def __init__(self):
        self._long, self._waits, self._failures = True, 0, 0

    def spin_long(self) -> bool:
        """Whether the wait starting now spins long."""
        self._waits += 1
        return self._long or self._waits % PROBE_EVERY == 0

    def ended(self, long: bool, caught: bool) -> None:
        """A spin (long or short) ended; ``caught``: the condition came true during it."""
        if not long:
            return
        if caught:
            self._long, self._failures = True, 0
        else:
            self._failures += 1
            self._long = self._failures < LONG_FAILURES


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
