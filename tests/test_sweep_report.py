"""The sweep report on a synthetic sweep folder: spread statistics, worst runs, failures."""

from __future__ import annotations

import re

import numpy as np

from cosim.analysis.sweep_report import METRICS, build_sweep_report, spread
from support.synthetic_sweeps import SCALES, sweep_rows, write_sweep_dir

def test_the_spread_is_median_min_max_over_the_runs_at_each_value():
    rows = sweep_rows()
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
    rows = sweep_rows()
    path = build_sweep_report(write_sweep_dir(tmp_path, rows), tmp_path / "report")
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
