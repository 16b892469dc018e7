"""Scenario files: valid ones load, every mistake is one line naming file, field and value."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.core.scenario import ScenarioError, load_scenario

SCENARIOS = Path(__file__).parents[1] / "scenarios"
MINIMAL = """name = "t"
duration = 1.0
[plant]
model = "SingleWheelRig"
[controller]
name = "openloop"
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.name)
def test_shipped_scenarios_load(path):
    scenario = load_scenario(path)
    assert scenario.n_ticks == round(scenario.duration / scenario.step_size)


def test_overrides_use_toml_values(tmp_path):
    scenario = load_scenario(write(tmp_path, MINIMAL), [
        "duration=2.5", "plant.parameters.k_s=2e5", 'bus.transport="udp"', "output.csv=true"])
    assert scenario.duration == 2.5 and scenario.plant.parameters == {"k_s": 2e5}
    assert scenario.bus.transport == "udp" and scenario.output.csv is True
    assert scenario.bus.udp_poll == "block"
    assert load_scenario(write(tmp_path, MINIMAL), ['bus.udp_poll="busy"']).bus.udp_poll == "busy"


@pytest.mark.parametrize("old, new, expected", [
    ("duration = 1.0", "duration = -1.0", "duration: -1.0: Input should be greater than 0"),
    ('name = "t"', 'name = "t"\nbogus = 3', "bogus: 3: Extra inputs are not permitted"),
    ('model = "SingleWheelRig"', 'model = "Nope"', "plant.model: 'Nope': unknown plant model"),
    ('name = "openloop"', 'name = "nope"', "controller.name: 'nope': unknown controller"),
    ("duration = 1.0", 'duration = "long"', "duration: 'long': Input should be a valid number"),
])
def test_mistakes_name_file_field_and_value(tmp_path, old, new, expected):
    path = write(tmp_path, MINIMAL.replace(old, new, 1))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert f"{path}: {expected}" in str(err.value)


def test_missing_field_and_off_grid_step_time(tmp_path):
    path = write(tmp_path, MINIMAL.replace("duration = 1.0\n", ""))
    with pytest.raises(ScenarioError, match=rf"{path}: duration: missing required field"):
        load_scenario(path)
    path = write(tmp_path, MINIMAL + "[trajectory]\nsteps = [{t = 0.0005, v_x = 1}]\n")
    with pytest.raises(ScenarioError, match=r"trajectory.steps.0.t = 0.0005 is not a multiple"):
        load_scenario(path)


def test_toml_syntax_error_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"s\.toml: not valid TOML: .*line 2"):
        load_scenario(write(tmp_path, 'name = "t"\nduration = \n'))
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "absent.toml")


def test_an_override_reaches_into_an_array_of_tables_counted_from_1():
    """``faults[1].start``: the first ``[[faults]]`` table, as the error lines count them; a
    bracketed plant parameter such as ``contact_model[1]`` stays a key as written."""
    path = SCENARIOS / "fault_drive.toml"
    given = load_scenario(path).faults[0]
    moved = load_scenario(path, ["faults[1].start=30.0"]).faults
    assert moved == [given | {"start": 30.0}]
    with pytest.raises(ScenarioError, match=r"^.*fault_drive.toml: --set faults\[2\].start: faults has "
                                            r"1 table\(s\), no \[2\] \(the first is \[1\]\)$"):
        load_scenario(path, ["faults[2].start=30.0"])
    scenario = load_scenario(SCENARIOS / "nominal.toml", ["plant.parameters.contact_model[1]=1"])
    assert scenario.plant.parameters["contact_model[1]"] == 1.0
