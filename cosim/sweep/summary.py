"""A sweep's summary files: ``sweep.parquet`` (a row per run) and ``sweep.json``.

``sweep.parquet`` is rewritten, atomically, each time a run ends, so that a
sweep interrupted part-way keeps the rows of every run that ended (columns:
``cosim.sweep.run_task``). The rows are in the sweep's run order, whatever
order the runs ended in. ``sweep.json`` records the sweep file (path and
contents), the base scenario, the counts per status, the versions and git
commit, the cluster the sweep ran on and its start, end and wall time.
"""

from __future__ import annotations

import datetime as dt_
import json
from pathlib import Path
from typing import Any

import pandas as pd

from ..core.provenance import PACKAGES, git_commit, package_versions
from .sweep_file import Sweep

SUMMARY_FILE = "sweep.parquet"
RECORD_FILE = "sweep.json"
SWEEP_PACKAGES = ("dask", "distributed", "tqdm")


class SweepSummary:
    """The rows of a sweep's runs as they end, written to ``out_dir``."""

    def __init__(self, sweep: Sweep, out_dir: Path):
        self.sweep, self.out_dir = sweep, Path(out_dir)
        self.order = {run.folder: k for k, run in enumerate(sweep.runs)}
        self.rows: dict[str, dict[str, Any]] = {}
        self.started = dt_.datetime.now(dt_.timezone.utc)

    def add(self, row: dict[str, Any]) -> None:
        """Keep ``row`` and rewrite ``sweep.parquet``."""
        self.rows[row["run"]] = row
        frame = self.frame()
        partial = self.out_dir / (SUMMARY_FILE + ".partial")
        frame.to_parquet(partial, index=False)
        partial.replace(self.out_dir / SUMMARY_FILE)

    def frame(self) -> pd.DataFrame:
        rows = sorted(self.rows.values(), key=lambda r: self.order[r["run"]])
        return pd.DataFrame(rows)

    def counts(self) -> dict[str, int]:
        statuses = [r["status"] for r in self.rows.values()]
        return {"runs": len(self.sweep.runs), "ended": len(statuses),
                "completed": statuses.count("completed"), "aborted": statuses.count("aborted"),
                "failed": statuses.count("failed"),
                "reused": sum(bool(r["reused"]) for r in self.rows.values())}

    def write_record(self, cluster: dict[str, Any]) -> Path:
        """``sweep.json`` (atomically)."""
        ended = dt_.datetime.now(dt_.timezone.utc)
        record = {"sweep_file": str(self.sweep.path), "sweep": self.sweep.raw,
                  "name": self.sweep.spec.name, "scenario_file": str(self.sweep.scenario_file),
                  "fields": self.sweep.fields,
                  "controllers": sorted({run.controller for run in self.sweep.runs}),
                  "counts": self.counts(), "cluster": cluster, "git": git_commit(),
                  "versions": package_versions(PACKAGES + SWEEP_PACKAGES),
                  "started": self.started.isoformat(), "ended": ended.isoformat(),
                  "wall_s": (ended - self.started).total_seconds()}
        path = self.out_dir / RECORD_FILE
        partial = path.with_suffix(".json.partial")
        partial.write_text(json.dumps(record, indent=2, sort_keys=True, default=str) + "\n")
        partial.replace(path)
        return path
