"""Sweep files: axes, their combination, the runs they resolve to, and the one-line errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.core.scenario import ScenarioError, load_scenario
from cosim.sweep import load_sweep
from cosim.sweep.axes import Axis, AxisLengthError, combinations
from cosim.sweep.sweep_file import scenario_key

REPO = Path(__file__).parents[1]
CLI = Path(sys.executable).with_name("rover-cosim")
UNEVEN = REPO / "scenarios" / "uneven.toml"


def test_a_range_by_num_includes_both_ends():
    axis = Axis(field="x", range={"start": 0.0, "stop": 0.02, "num": 5})
    assert axis.points() == [0.0, 0.005, 0.01, 0.015, 0.02]


def test_a_range_by_step_excludes_stop_and_keeps_integers():
    assert Axis(field="seed", range={"start": 1, "stop": 6, "step": 1}).points() == [1, 2, 3, 4, 5]
    assert Axis(field="x", range={"start": 0.0, "stop": 1.0, "step": 0.25}).points() == [0.0, 0.25, 0.5, 0.75]


def test_random_samples_are_numpys_draws_of_the_seed():
    axis = Axis(field="x", random={"samples": 4, "seed": 7, "uniform": [1.0, 2.0]})
    assert axis.points() == list(np.random.default_rng(7).uniform(1.0, 2.0, 4))
    assert axis.points() == axis.points()
    ints = Axis(field="seed", random={"samples": 50, "seed": 3, "integers": [1, 4]}).points()
    assert set(ints) <= {1, 2, 3} and all(isinstance(v, int) for v in ints)


def test_axes_cross_and_groups_zip():
    a = Axis(field="a", values=[1, 2])
    b = Axis(field="b", values=[10, 20, 30])
    c = Axis(field="c", values=["x", "y"], group="g")
    d = Axis(field="d", values=[0.1, 0.2], group="g")
    points = combinations([a, b, c, d])
    assert len(points) == 2 * 3 * 2
    assert points[0] == {"a": 1, "b": 10, "c": "x", "d": 0.1}
    assert points[1] == {"a": 1, "b": 10, "c": "y", "d": 0.2}
    assert points[-1] == {"a": 2, "b": 30, "c": "y", "d": 0.2}
    assert combinations([]) == [{}]
    with pytest.raises(AxisLengthError, match="group 'g'.*c 2, d 3"):
        combinations([c, Axis(field="d", values=[1, 2, 3], group="g")])


def _sweep(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(f'name = "t"\nscenario = "{UNEVEN}"\n' + body)
    return path


def test_runs_resolve_to_the_scenarios_that_run_would_make(tmp_path):
    sweep = load_sweep(_sweep(tmp_path, """
[set]
duration = 2.0
[[controllers]]
name = "icr"
[[controllers]]
name = "atc2"
label = "atc2-rho0"
params = { optimize = false }
[[axes]]
field = "plant.parameters.uneven_scale"
values = [0.0, 0.5]
[[axes]]
field = "seed"
values = [1, 2, 3]
"""))
    assert len(sweep.runs) == 2 * 2 * 3
    run = sweep.runs[-1]
    assert (run.controller, run.values) == ("atc2-rho0", {"plant.parameters.uneven_scale": 0.5, "seed": 3})
    expected = load_scenario(UNEVEN, ["output.signals=[]", "output.every=1000",     # no traces asked
                                      "duration=2.0", "controller.params.optimize=false",
                                      "plant.parameters.uneven_scale=0.5", "seed=3"], controller="atc2")
    assert run.scenario == expected and run.key == scenario_key(expected)
    assert len({r.key for r in sweep.runs}) == len(sweep.runs)
    assert sweep.runs[0].scenario.controller.params == {}          # icr: the file's atc2 params dropped


def test_the_key_changes_with_any_field():
    a = load_scenario(UNEVEN)
    assert scenario_key(a) == scenario_key(load_scenario(UNEVEN))
    assert scenario_key(a) != scenario_key(load_scenario(UNEVEN, ["seed=2"]))
    assert scenario_key(a) != scenario_key(load_scenario(UNEVEN, ["controller.params.rho_tau=0.2"]))


@pytest.mark.parametrize("body, line", [
    ('[[axes]]\nfield = "plant.foo"\nvalues = [1]\n',
     "axes.0.plant.foo: 1: {UNEVEN}: plant.foo: 1: Extra inputs are not permitted"),
    ('[[axes]]\nfield = "seed"\nvalues = []\n',
     "axes.0.values: []: List should have at least 1 item after validation, not 0"),
    ('[[axes]]\nfield = "seed"\nvalues = ["one"]\n',
     "axes.0.seed: 'one': {UNEVEN}: seed: 'one': Input should be a valid integer"),
    ('[[axes]]\nfield = "plant.parameters.uneven_sclae"\nvalues = [0.5]\n',
     "plant.parameters.uneven_sclae: not a parameter of RoverPlant"),
    ('[[axes]]\nfield = "seed"\nrange = { start = 1, stop = 3 }\n',
     "axes.0.range: {'start': 1, 'stop': 3}: give exactly one of num and step"),
    ('[[controllers]]\nname = "atc3"\n',
     "controllers.0 (atc3): {UNEVEN}: controller.name: 'atc3': unknown controller"),
    ('[[controllers]]\nname = "atc2"\nparams = { optimise = false }\n',
     "controllers.0 (atc2): {UNEVEN}: controller.params.optimise: false: unknown parameter"),
    ('[set]\nduration = -1.0\n', "set: {UNEVEN}: duration: -1.0: Input should be greater than 0"),
    ('[[axes]]\nfield = "seed"\nvalues = [1, 1]\n', "axes: runs 1 and 2 (atc2, {'seed': 1}) are the same scenario"),
    ('colour = "red"\n', "colour: 'red': Extra inputs are not permitted"),
])
def test_a_bad_sweep_file_is_one_line_and_exit_2_before_anything_runs(tmp_path, body, line):
    path = _sweep(tmp_path, body)
    out = tmp_path / "out"
    result = subprocess.run([str(CLI), "sweep", str(path), "--out", str(out)], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"rover-cosim: error: {path}: {line.replace('{UNEVEN}', str(UNEVEN))}")
    assert not out.exists()


def test_a_missing_base_scenario_names_the_sweep_file(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text('name = "t"\nscenario = "nowhere.toml"\n')
    with pytest.raises(ScenarioError, match=f"^{path}: scenario: 'nowhere.toml': no such file"):
        load_sweep(path)


def test_the_showcase_sweep_is_five_roughness_steps_by_five_seeds_by_three_controllers():
    sweep = load_sweep(REPO / "scenarios" / "sweeps" / "roughness.toml")
    assert len(sweep.runs) == 75
    assert sorted({r.values["plant.parameters.uneven_scale"] for r in sweep.runs}) == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert sorted({r.values["seed"] for r in sweep.runs}) == [1, 2, 3, 4, 5]
    assert [r.controller for r in sweep.runs[::25]] == ["atc2", "atc2-rho0", "icr"]
    top = sweep.runs[24].scenario
    assert top.plant.parameters["uneven_scale"] == 1.0 and top.plant.parameters["terrain"] == 2
    assert (top.output.every, top.output.signals) == (100, ["*"])
    assert sweep.runs[25].scenario.controller.params == {"optimize": False, "compiled": True}


@pytest.mark.slow          # dask gives up on the address after 10 s
def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path):
    path = _sweep(tmp_path, '[set]\nduration = 0.01\n')
    result = subprocess.run([str(CLI), "sweep", str(path), "--scheduler", "tcp://127.0.0.1:9",
                             "--out", str(tmp_path / "out")], cwd=REPO, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines() == [
        "rover-cosim: error: --scheduler tcp://127.0.0.1:9: cannot connect: Timed out trying to "
        "connect to tcp://127.0.0.1:9 after 10 s"]


def test_an_axis_sweeps_a_field_of_a_fault_table(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text(f'name = "t"\nscenario = "{REPO / "scenarios" / "fault_drive.toml"}"\n'
                    '[[axes]]\nfield = "faults[1].start"\nvalues = [20.0, 40.0]\n')
    runs = load_sweep(path).runs
    assert [r.scenario.faults[0]["start"] for r in runs] == [20.0, 40.0]
    assert runs[0].scenario.faults[0]["wheel"] == "RM"
