"""One core per sweep worker (cosim.sweep.core_pinning): which runs may share a core, and that
the pinning holds for the calling thread and what it starts, and is undone after."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from cosim.core.scenario import load_scenario
from cosim.sweep.core_pinning import pinnable, pinned, waits_by_sleeping

NOMINAL = Path(__file__).parents[1] / "scenarios" / "nominal.toml"
linux = pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="Linux affinity calls")


@pytest.mark.parametrize("transport, udp_poll, sleeps", [
    ("zmq", "block", True), ("zmq-ipc", "block", True), ("inproc", "block", True),
    ("udp", "block", True), ("udp", "busy", False), ("shm", "block", False)])
def test_only_runs_whose_waiting_side_sleeps_share_a_core(transport, udp_poll, sleeps):
    scenario = load_scenario(NOMINAL, [f'bus.transport="{transport}"', f'bus.udp_poll="{udp_poll}"'])
    assert waits_by_sleeping(scenario) is sleeps
    assert pinnable([scenario], 1) is (sleeps and hasattr(os, "sched_getaffinity"))


@linux
def test_more_workers_than_cores_are_not_pinned():
    scenario = load_scenario(NOMINAL, ['bus.transport="inproc"'])
    assert not pinnable([scenario], len(os.sched_getaffinity(0)) + 1)


@linux
def test_the_thread_its_threads_and_its_processes_keep_to_the_core_until_the_run_ends():
    before = os.sched_getaffinity(0)
    cores = sorted(before)
    index = len(cores) + 1                       # wraps around: the second core, or the only one
    seen = {}
    with pinned(index):
        thread = threading.Thread(target=lambda: seen.update(thread=os.sched_getaffinity(0)))
        thread.start()
        thread.join()
        child = subprocess.run([sys.executable, "-c", "import os; print(sorted(os.sched_getaffinity(0)))"],
                               capture_output=True, text=True, check=True).stdout.strip()
        seen["here"] = os.sched_getaffinity(0)
    expected = {cores[index % len(cores)]}
    assert seen["here"] == seen["thread"] == expected and child == str(sorted(expected))
    assert os.sched_getaffinity(0) == before


def test_no_worker_index_pins_nothing():
    before = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    with pinned(None):
        if before is not None:
            assert os.sched_getaffinity(0) == before
