"""What a run writes (``[output]``): the ticks of ``every``, the signals of ``signals``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from controller.signals import Signal
from cosim.cli import main
from cosim.core.output_selection import OutputSignalsError, kept_columns
from cosim.core.orchestrator import run_scenario
from cosim.core.results import ResultRecorder
from cosim.core.scenario import ScenarioError, load_scenario

REPO = Path(__file__).parents[1]
RIG = REPO / "scenarios" / "rig_openloop.toml"
DT = 1e-3
COLUMNS = (Signal("x", "m"), Signal("v_r[1]", "m/s"), Signal("v_r[2]", "m/s"), Signal("w_r[3]", "rad/s"),
           Signal("diag.atc2.rho.1", "N"), Signal("diag.atc2.rho.2", "N"), Signal("diag.icr.p.v_x", "m/s"))
NAMES = [c.name for c in COLUMNS]


def rows(n: int) -> np.ndarray:
    data = np.random.default_rng(5).standard_normal((n, len(COLUMNS)))
    data[::13, 2] = np.nan
    return data


def record(out: Path, n_ticks: int, every: int = 1, signals=("*",), row_group: int = 5) -> Path:
    """``n_ticks`` rows of ``rows`` through the result recorder, as the loop would."""
    recorder = ResultRecorder(out, row_group, every=every, signals=signals)
    recorder.start(COLUMNS, DT, 1000)
    for tick, row in enumerate(rows(n_ticks)):
        recorder.tick(tick, row, 0, 0, 0)
    recorder.end("aborted" if n_ticks < 1000 else "completed", "", n_ticks - 1)
    return out / "results.parquet"


def columns_of(path: Path) -> dict[str, np.ndarray]:
    table = pq.read_table(path)
    return {name: table.column(name).to_numpy() for name in table.column_names}


# --- which ticks and signals ------------------------------------------------------------------

@pytest.mark.parametrize("n_ticks", [106, 100])     # 16 rows: 3 full row groups and 1 row; 15: 3
def test_every_n_keeps_ticks_0_n_2n_across_row_groups_and_a_partial_end(tmp_path, n_ticks):
    """every = 7, row groups of 5 rows (35 ticks, not a multiple of 7 rows): ticks 0, 7, ...,
    the last group partial when the run ends mid-group; the values those of the ticks kept."""
    path = record(tmp_path, n_ticks, every=7, row_group=5)
    kept = np.arange(0, n_ticks, 7)
    got = columns_of(path)
    assert np.array_equal(got["tick"], kept)
    assert np.array_equal(got["time"], kept * DT)
    assert np.array_equal(np.column_stack([got[n] for n in NAMES]), rows(n_ticks)[kept], equal_nan=True)
    assert pq.ParquetFile(path).metadata.num_row_groups == -(-len(kept) // 5)


def test_signal_patterns_select_the_matching_columns_in_column_order():
    assert [NAMES[i] for i in kept_columns(NAMES, ["x"])] == ["x"]
    assert [NAMES[i] for i in kept_columns(NAMES, ["v_r*"])] == ["v_r[1]", "v_r[2]"]
    assert [NAMES[i] for i in kept_columns(NAMES, ["v_r[2]"])] == ["v_r[2]"]   # a name, not a set
    assert [NAMES[i] for i in kept_columns(NAMES, ["diag.*.rho.?", "w_r*", "x"])] == [
        "x", "w_r[3]", "diag.atc2.rho.1", "diag.atc2.rho.2"]
    assert [NAMES[i] for i in kept_columns(NAMES, ["*"])] == NAMES
    assert list(kept_columns(NAMES, [])) == []


def test_a_pattern_that_matches_nothing_is_one_line_naming_it_and_known_names():
    with pytest.raises(OutputSignalsError) as err:
        kept_columns(NAMES, ["v_r*", "v_rr*"])
    message = str(err.value)
    assert message.startswith("output.signals: 'v_rr*': matches no signal of the run (known: v_r[")
    assert message.endswith("7 signals)") and "\n" not in message


def test_kept_rows_and_columns_are_bit_identical_to_the_full_file(tmp_path):
    full = columns_of(record(tmp_path / "full", 1000))
    part = columns_of(record(tmp_path / "part", 1000, every=10, signals=["v_r*", "diag.icr.*"]))
    assert list(part) == ["tick", "time", "v_r[1]", "v_r[2]", "diag.icr.p.v_x"]
    kept = np.isin(full["tick"], part["tick"])
    assert kept.sum() == 100
    for name, values in part.items():
        assert np.array_equal(values, full[name][kept], equal_nan=True), name


def test_the_output_options_and_rows_are_in_run_json(tmp_path, single_wheel_rig_fmu):
    scenario = load_scenario(RIG, ["duration=0.1", "output.every=4", 'output.signals=["x", "F_*"]'])
    outcome = run_scenario(scenario, single_wheel_rig_fmu, tmp_path / "r", transport="inproc")
    saved = json.loads((outcome.out_dir / "run.json").read_text())
    assert saved["scenario"]["output"]["every"] == 4
    assert saved["scenario"]["output"]["signals"] == ["x", "F_*"]
    assert (saved["status"], saved["last_tick"], saved["rows"]) == ("completed", 99, 25)
    names = pq.read_schema(outcome.out_dir / "results.parquet").names
    assert names[:3] == ["tick", "time", "x"] and all(n.startswith("F_") for n in names[3:])


def test_an_unmatched_pattern_ends_the_run_before_its_first_tick_in_one_line(tmp_path, capsys,
                                                                             single_wheel_rig_fmu):
    """The CLI exits 2 with one line naming the file, output.signals and the pattern; run.json
    says aborted and why; no results file is started."""
    out = tmp_path / "r"
    code = main(["run", str(RIG), "--stop-time", "0.1", "--transport", "inproc", "--out", str(out),
                 "--set", 'output.signals=["x", "omega_cmdd"]'])
    stderr = capsys.readouterr().err
    assert code == 2 and stderr.count("\n") == 1 and "Traceback" not in stderr
    assert stderr == (f"rover-cosim: error: {RIG}: output.signals: 'omega_cmdd': matches no signal "
                      "of the run (known: omega, omega_cmd, ... 31 signals)\n")
    saved = json.loads((out / "run.json").read_text())
    assert saved["status"] == "aborted" and saved["reason"] == stderr.removeprefix("rover-cosim: error: ").strip()
    assert not (out / "results.parquet").exists()
    with pytest.raises(ScenarioError, match="^output.signals: 'nope'"):
        run_scenario(load_scenario(RIG, ["duration=0.1", 'output.signals=["nope"]']), single_wheel_rig_fmu,
                     tmp_path / "api", transport="inproc")
