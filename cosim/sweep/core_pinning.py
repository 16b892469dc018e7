"""One core per worker of a local sweep: a run's plant and its controller share it.

A run in lockstep keeps one of its two sides busy at a time: the plant steps while the
controller waits, then the other way round. Left to the kernel's scheduler, two runs on
two cores put four processes on both cores. Each tick's hand-over is then a wake-up on
the other core, and the runs take each other's cores: on the project's 2-core machines
a sweep of zmq runs was 1.57 times faster than the same runs in series, where 2 was
the aim. Pinned, the pair of worker k (the plant in the worker, the controller it
spawns, and their threads) runs on core k. Its hand-overs stay on that core, and the
two runs do not meet.

Only for runs whose waiting side sleeps: zmq (tcp, ipc), UDP with ``udp_poll = "block"``,
and a controller in the plant's process (``inproc``). A side that spins (``shm``, busy
UDP) would hold the one core its peer needs.

``pinned(worker_index)`` pins the calling thread, and with it the threads and processes
it starts, to the worker's core for the duration of the run. Linux only: elsewhere it
does nothing.
"""

from __future__ import annotations

import contextlib
import os
from typing import Iterable, Iterator

from ..core.scenario import Scenario

SLEEPING_TRANSPORTS = ("zmq", "zmq-ipc", "inproc")


def waits_by_sleeping(scenario: Scenario) -> bool:
    """Whether neither side of ``scenario``'s bus spins while it waits for the other."""
    bus = scenario.bus
    return bus.transport in SLEEPING_TRANSPORTS or (bus.transport == "udp" and bus.udp_poll == "block")


def pinnable(scenarios: Iterable[Scenario], workers: int) -> bool:
    """Whether the workers of a local cluster can each have a core: no more workers than
    cores this process may use, and every run waits by sleeping."""
    if not hasattr(os, "sched_getaffinity"):
        return False
    return workers <= len(os.sched_getaffinity(0)) and all(waits_by_sleeping(s) for s in scenarios)


@contextlib.contextmanager
def pinned(worker_index: int | None) -> Iterator[None]:
    """The calling thread on core ``worker_index`` (of the cores it may use, in order) while
    inside; nothing for None or where affinity cannot be set."""
    if worker_index is None or not hasattr(os, "sched_setaffinity"):
        yield
        return
    before = os.sched_getaffinity(0)
    cores = sorted(before)
    os.sched_setaffinity(0, {cores[worker_index % len(cores)]})
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)
