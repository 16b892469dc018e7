"""Closed loops on the RoverPlant: ICR and ATC2 on the nominal scenario, and the demo's steps."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.metrics import compute_metrics
from cosim.orchestrator import run_scenario
from cosim.scenario import load_scenario

REPO = Path(__file__).parents[1]
NOMINAL = REPO / "scenarios" / "nominal.toml"


def test_demo_steps_run_on_a_shortened_scenario(tmp_path):
    """``make demo``'s job (three runs and the report) on 1 s of the nominal scenario."""
    out = tmp_path / "demo"
    result = subprocess.run([sys.executable, "-m", "cosim.cli", "demo", "--out", str(out),
                             "--stop-time", "1"], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr
    for run in ("atc2", "atc2-rho0", "icr"):
        record = json.loads((out / run / "run.json").read_text())
        assert record["status"] == "completed" and record["metrics"]["segments"]
    html = (out / "report" / "index.html").read_text()
    assert html.count("<img") >= 8 and "dissertation" in html
    assert f"report: {out / 'report' / 'index.html'}" in result.stdout
