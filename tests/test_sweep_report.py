"""The sweep report on a synthetic sweep folder: spread statistics, worst runs, failures."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd

from cosim.analysis.sweep_report import METRICS, build_sweep_report, spread

RNG = np.random.default_rng(5)
SCALES = [0.0, 0.25, 0.5, 0.75, 1.0]
SEEDS = [1, 2, 3]


def _rows() -> pd.DataFrame:
    rows = []
    for controller, gain in (("atc2", 2.0), ("icr", 1.0)):
        for scale in SCALES:
            for seed in SEEDS:
                run = f"{controller}-{scale}-{seed}"
                error = gain * scale * 1e-3 + RNG.uniform(0, 1e-4)
                rows.append({"run": run, "key": run, "controller": controller,
                             "plant.parameters.uneven_scale": scale, "seed": seed,
                             "status": "completed", "reason": "", "reused": False,
                             "all.v_x.err_rms": error, "all.v_y.err_rms": error / 2,
                             "all.w_z.err_rms": error * 3, "all.zeta.spread_mean": scale / 10,
                             "all.delta.osc_amplitude": scale})
    rows[7] |= {"status": "aborted", "reason": "tick 12: controller atc2: step: boom",
                **{m.column: np.nan for m in METRICS}}
    return pd.DataFrame(rows)


def _sweep_dir(tmp_path, rows: pd.DataFrame):
    rows.to_parquet(tmp_path / "sweep.parquet", index=False)
    (tmp_path / "sweep.json").write_text(json.dumps({
        "name": "roughness", "sweep": {"description": "synthetic"}, "scenario_file": "uneven.toml",
        "fields": ["plant.parameters.uneven_scale", "seed"], "controllers": ["atc2", "icr"],
        "counts": {"runs": 31, "completed": 29, "aborted": 1, "failed": 0, "ended": 30, "reused": 0},
        "cluster": {"kind": "LocalCluster", "workers": 2}, "wall_s": 12.0}))
    return tmp_path


def test_the_spread_is_median_min_max_over_the_runs_at_each_value():
    rows = _rows()
    done = rows[rows.status == "completed"]
    stats = spread(done, "plant.parameters.uneven_scale", "atc2", METRICS[0])
    assert list(stats.index) == SCALES
    for scale in SCALES:
        values = 1e3 * done.loc[(done.controller == "atc2") &
                                (done["plant.parameters.uneven_scale"] == scale), "all.v_x.err_rms"]
        assert stats.loc[scale, "median"] == np.median(values)
        assert (stats.loc[scale, "min"], stats.loc[scale, "max"]) == (values.min(), values.max())
        assert stats.loc[scale, "size"] == len(values)
    assert stats.loc[0.5, "size"] == 2             # row 7 (atc2, 0.5, seed 2) aborted


def test_the_report_ranks_the_worst_runs_and_lists_the_failures(tmp_path):
    rows = _rows()
    path = build_sweep_report(_sweep_dir(tmp_path, rows), tmp_path / "report")
    page = path.read_text()
    worst = re.findall(r"<tr><td><code>([^<]+)</code></td><td>", page.split('id="worst"')[1]
                       .split('id="failures"')[0])
    expected = rows[rows.status == "completed"].sort_values("all.w_z.err_rms", ascending=False).run
    assert worst == list(expected[:5])
    failures = page.split('id="failures"')[1]
    assert "Runs that did not complete: 1" in failures
    assert "tick 12: controller atc2: step: boom" in failures and rows.run[7] in failures
    assert "29 completed, 1 aborted, 0 failed" in page and "1 not run yet" in page
    assert len(re.findall(r"data:image/png;base64,", page)) == 2      # one figure per numeric field
    assert "no traces" in page                                         # no run folders here
