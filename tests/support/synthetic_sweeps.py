"""A synthetic sweep folder: ``sweep.parquet`` and ``sweep.json`` of 30 runs with known metrics
(two controllers, five roughness steps, three seeds; one run aborted), for the sweep report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.analysis.sweep_report import METRICS

SCALES = [0.0, 0.25, 0.5, 0.75, 1.0]
SEEDS = [1, 2, 3]


def sweep_rows() -> pd.DataFrame:
    """The rows; the same on every call (seeded noise on the errors)."""
    rng, rows = np.random.default_rng(5), []
    for controller, gain in (("atc2", 2.0), ("icr", 1.0)):
        for scale in SCALES:
            for seed in SEEDS:
                run = f"{controller}-{scale}-{seed}"
                error = gain * scale * 1e-3 + rng.uniform(0, 1e-4)
                rows.append({"run": run, "key": run, "controller": controller,
                             "plant.parameters.uneven_scale": scale, "seed": seed,
                             "status": "completed", "reason": "", "reused": False,
                             "all.v_x.err_rms": error, "all.v_y.err_rms": error / 2,
                             "all.w_z.err_rms": error * 3, "all.zeta.spread_mean": scale / 10,
                             "all.delta.osc_amplitude": scale})
    rows[7] |= {"status": "aborted", "reason": "tick 12: controller atc2: step: boom",
                **{m.column: np.nan for m in METRICS}}
    return pd.DataFrame(rows)


def write_sweep_dir(folder: Path, rows: pd.DataFrame) -> Path:
    rows.to_parquet(folder / "sweep.parquet", index=False)
    (folder / "sweep.json").write_text(json.dumps({
        "name": "roughness", "sweep": {"description": "synthetic"}, "scenario_file": "uneven.toml",
        "fields": ["plant.parameters.uneven_scale", "seed"], "controllers": ["atc2", "icr"],
        "counts": {"runs": 31, "completed": 29, "aborted": 1, "failed": 0, "ended": 30, "reused": 0},
        "cluster": {"kind": "LocalCluster", "workers": 2}, "wall_s": 12.0}))
    return folder
