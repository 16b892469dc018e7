"""One run of a sweep, as a worker executes it, and the summary row it becomes.

``run_task`` is the task a worker runs: ``run_scenario`` (exactly what
``rover-cosim run`` does) into the run's own folder, then the row. A run
that aborts (the plant or controller failed part-way) or cannot start (any
exception, e.g. the session did not open) is a row with its status and
reason: the sweep goes on. ``completed_row`` rebuilds the row of a run a
previous invocation completed, from its ``run.json``, if the scenario there
has the run's key; ``rerun`` of a sweep then skips it.

A row: ``run`` (folder), ``key``, ``controller``, the swept fields, ``status``
(``completed``, ``aborted`` or ``failed``), ``reason``, ``reused``,
``wall_s`` (s, the run's wall time), ``started_at`` and ``ended_at`` (s since the epoch;
all three also in ``run.json`` under ``sweep``), ``rtf`` (simulated over wall time of the loop) and every metric of ``run.json`` flattened: ``SEGMENT.METRIC``, a
per-wheel metric as ``SEGMENT.METRIC[i]`` (i = 1..6), ``end.*`` and
``controller_flags.*``.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

from ..analysis.metrics import read_record
from ..core.orchestrator import run_scenario
from ..core.results import write_run_json
from .core_pinning import pinned
from .sweep_file import SweepRun, scenario_key


@dataclasses.dataclass(frozen=True)
class RunTask:
    run: SweepRun
    fmu: Path
    out_dir: Path               # the run's folder
    scenario_file: str
    pin: bool = False           # on the core of its worker (``core_pinning``)


def run_task(task: RunTask) -> dict[str, Any]:
    """Run ``task`` (in a worker) and return its row."""
    started_at, started = time.time(), time.perf_counter()
    try:
        with pinned(_worker_index() if task.pin else None):
            outcome = run_scenario(task.run.scenario, task.fmu, task.out_dir,
                                   scenario_file=task.scenario_file)
        status, reason = outcome.status, outcome.reason
    except Exception as err:    # the run could not start; the sweep records why and goes on
        status, reason = "failed", " ".join(f"{type(err).__name__}: {err}".split())
    record = read_record(task.out_dir)
    wall_s = time.perf_counter() - started
    if record:
        record |= {"sweep": {"key": task.run.key, "wall_s": wall_s, "started_at": started_at,
                             "ended_at": started_at + wall_s}}
        write_run_json(task.out_dir, record)
    return row(task.run, task.out_dir, record, status, reason, wall_s, reused=False)


def _worker_index() -> int | None:
    """The index of the ``LocalCluster`` worker this runs in (its name), None elsewhere."""
    from distributed import get_worker
    try:
        name = get_worker().name
    except ValueError:          # not in a worker
        return None
    return name if isinstance(name, int) else None


def completed_row(run: SweepRun, out_dir: Path) -> dict[str, Any] | None:
    """The row of ``run`` if ``out_dir`` holds a completed run of its scenario, else None."""
    record = read_record(out_dir)
    if record.get("status") != "completed" or "scenario" not in record:
        return None
    from ..core.scenario import Scenario
    if scenario_key(Scenario.model_validate(record["scenario"])) != run.key:
        return None
    return row(run, out_dir, record, "completed", "", (record.get("sweep") or {}).get("wall_s"),
               reused=True)


def row(run: SweepRun, out_dir: Path, record: dict, status: str, reason: str,
        wall_s: float | None, reused: bool) -> dict[str, Any]:
    out: dict[str, Any] = {"run": out_dir.name, "key": run.key, "controller": run.controller}
    out |= {field: _cell(value) for field, value in run.values.items()}
    sweep = record.get("sweep") or {}
    out |= {"status": status, "reason": reason, "reused": reused, "wall_s": wall_s,
            "started_at": sweep.get("started_at"), "ended_at": sweep.get("ended_at"),
            "rtf": (record.get("timing") or {}).get("rtf_total"),
            "last_tick": record.get("last_tick", -1)}
    return out | flat_metrics(record.get("metrics") or {})


def flat_metrics(metrics: dict) -> dict[str, Any]:
    """The metrics of ``run.json`` as flat columns (see the module docstring)."""
    out: dict[str, Any] = {}
    for segment, values in (metrics.get("segments") or {}).items():
        out |= _flat(segment, values)
    out |= _flat("end", metrics.get("end") or {})
    out |= _flat("controller_flags", metrics.get("controller_flags") or {})
    return out


def _flat(prefix: str, values: dict) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, value in values.items():
        if isinstance(value, list):
            out |= {f"{prefix}.{name}[{i}]": v for i, v in enumerate(value, start=1)}
        elif not isinstance(value, dict):
            out[f"{prefix}.{name}"] = value
    return out


def _cell(value: Any) -> Any:
    """A swept value as a table cell: scalars as they are, lists and tables as JSON."""
    return json.dumps(value) if isinstance(value, (list, dict)) else value
