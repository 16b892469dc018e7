"""A user's height map as RoverPlant's terrain (terrain = 3), rigid and as the SCM surface.

References: the plant's own analytic terrains (a map sampled from the kink terrain
reproduces the kink run; a level map at height h lifts the equilibrium by exactly
h), the bilinear interpolation written out here, and the scenario's one-line
errors for files that cannot be used.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from PIL import Image

from cosim.core.heightmap import RESOURCE, Heightmap, load_heightmap
from cosim.core.orchestrator import run_scenario
from cosim.core.plant import FmuPlant
from cosim.core.scenario import ScenarioError, load_scenario
from cosim.rover.equilibrium_start import equilibrium_parameters
from fmus.build import build_fmu

REPO = Path(__file__).resolve().parents[1]
NOMINAL = REPO / "scenarios" / "nominal.toml"
CLI = Path(sys.executable).with_name("rover-cosim")
TAN_10 = np.tan(np.deg2rad(10.0))


def level(height: float, cell: float = 0.05) -> Heightmap:
    return Heightmap(np.full((81, 121), height), cell, (-3.0, -2.0))


def test_bilinear_sampling_and_the_resource_layout(tmp_path):
    z = np.arange(12.0).reshape(3, 4) ** 1.5             # rows y, columns x
    np.save(tmp_path / "m.npy", z)
    m = load_heightmap(tmp_path / "m.npy", 0.5, (1.0, -1.0), scale=2.0, offset=0.1)
    x, y = 1.0 + 0.5 * 1.25, -1.0 + 0.5 * 0.4           # inside cell (i 1, j 0)
    fx, fy = 0.25, 0.4
    zz = 0.1 + 2.0 * z
    expected = (zz[0, 1] * (1 - fx) + zz[0, 2] * fx) * (1 - fy) + (zz[1, 1] * (1 - fx) + zz[1, 2] * fx) * fy
    assert m.height(x, y) == pytest.approx(expected, rel=1e-15)
    assert m.height(-5.0, 9.0) == zz[2, 0]                # beyond the map: the edge value
    data = m.to_resource()
    assert data[:8] == b"RCHMAP01" and len(data) == 8 + 8 + 24 + 8 * 12
    assert np.array_equal(np.frombuffer(data[40:], "<f8").reshape(3, 4), zz)


@pytest.mark.parametrize("contact", [0, 3], ids=["synthesis", "scm"])
def test_a_level_map_lifts_the_equilibrium_by_its_height(rover_plant_fmu, contact):
    """terrain = 3 with a level map at 0.1 m: the start solved on the map is the flat
    terrain's start 0.1 m higher, for the rigid synthesis law and for the SCM grid, whose
    initial surface is the map; the terrain height output reads the map."""
    models = {f"contact_model[{i}]": float(contact) for i in range(1, 7)} | (
        {"scm_cell": 0.02} if contact == 3 else {})
    flat = equilibrium_parameters(rover_plant_fmu, parameters=models)
    resources = {RESOURCE: level(0.1).to_resource()}
    mapped = equilibrium_parameters(rover_plant_fmu, parameters=models | {"terrain": 3},
                                    resources=resources)
    assert mapped["z_start"] - flat["z_start"] == pytest.approx(0.1, abs=1e-9)
    assert mapped["pitch_start"] == pytest.approx(flat["pitch_start"], abs=1e-9)
    with FmuPlant(rover_plant_fmu, 1e-3, mapped, resources=resources) as plant:
        heights = plant.get([f"terrain_height[{i}]" for i in range(1, 7)])
        for tick in range(200):
            plant.step(tick)
        z_end = plant.get(["r_0[3]"])[0]
    assert np.all(heights == 0.1)
    assert abs(z_end - mapped["z_start"]) < 1e-4           # at rest on the map


def test_a_map_of_the_kink_terrain_reproduces_the_kink_run(tmp_path):
    """The nominal kink (10 deg at x = -1 m, rounded over 2 cm) sampled at 2 cm as a map:
    the first 40 s of the nominal run with ICR (the front wheels cross the kink at about
    30 s) end at the same pose within 0.1 mm; the map's kink is a corner, not rounded."""
    cell = 0.02
    x = np.arange(-4.0, 4.0 + 1e-9, cell)
    heights = np.tile(np.where(x > -1.0, (x + 1.0) * TAN_10, 0.0), (201, 1))
    np.save(tmp_path / "kink.npy", heights)
    text = NOMINAL.read_text().replace(
        "[plant.parameters]\n",
        '[plant.heightmap]\nfile = "kink.npy"\ncell = 0.02\norigin = [-4.0, -2.0]\n\n[plant.parameters]\n', 1)
    (tmp_path / "kink.toml").write_text(text)
    fmu = build_fmu("RoverPlant")
    ends = []
    for name, path in (("map", tmp_path / "kink.toml"), ("analytic", NOMINAL)):
        scenario = load_scenario(path, ["duration=40.0"], controller="icr")
        outcome = run_scenario(scenario, fmu, tmp_path / name, transport="inproc")
        assert outcome.status == "completed", outcome.reason
        frame = pq.read_table(tmp_path / name / "results.parquet",
                              columns=["r_0[1]", "r_0[3]", "rpy[2]"]).to_pandas()
        ends.append(frame.iloc[-1].to_numpy())
    assert np.max(np.abs(ends[0] - ends[1])) < 1e-4


def _scenario_with(tmp_path, heightmap: str) -> Path:
    text = NOMINAL.read_text().replace("[plant.parameters]\n", heightmap + "\n[plant.parameters]\n", 1)
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("make, message", [
    (lambda d: None, "no such file"),
    (lambda d: np.save(d / "m.npy", np.array(["a", "b"])), "not real numbers"),
    (lambda d: np.save(d / "m.npy", np.zeros(5)), "has shape (5,)"),
    (lambda d: np.save(d / "m.npy", np.array([[0.0, np.nan], [0.0, 0.0]])), "not finite"),
    (lambda d: (d / "m.npy").write_bytes(b"not an array"), "not a readable .npy array"),
], ids=["missing", "strings", "1-D", "NaN", "garbage"])
def test_a_bad_npy_map_is_a_one_line_error_naming_file_and_field(tmp_path, make, message):
    make(tmp_path)
    path = _scenario_with(tmp_path, '[plant.heightmap]\nfile = "m.npy"\ncell = 0.02\n')
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    line = str(err.value)
    assert "\n" not in line
    assert line.startswith(f"{path}: plant.heightmap.file: '{tmp_path / 'm.npy'}': ")
    assert message in line


def test_png_maps_need_16_bit_grey_levels(tmp_path):
    levels = (np.arange(20).reshape(4, 5) * 1000).astype(np.uint16)
    Image.fromarray(levels).save(tmp_path / "m16.png")
    Image.fromarray(levels.astype(np.uint8)).save(tmp_path / "m8.png")
    m = load_heightmap(tmp_path / "m16.png", 0.1, (0.0, 0.0), scale=1e-4)
    assert np.array_equal(m.heights, levels * 1e-4)       # row 0 is the image's top row
    path = _scenario_with(tmp_path, '[plant.heightmap]\nfile = "m8.png"\ncell = 0.1\n')
    with pytest.raises(ScenarioError, match="is a PNG in mode L, not 16-bit grey"):
        load_scenario(path)


def test_the_command_line_exits_2_with_one_line(tmp_path):
    path = _scenario_with(tmp_path, '[plant.heightmap]\nfile = "none.npy"\ncell = 0.02\n')
    result = subprocess.run([str(CLI), "run", str(path), "--stop-time", "0.01"],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert "plant.heightmap.file" in result.stderr and "none.npy" in result.stderr


def test_a_plant_without_a_heightmap_port_refuses_one(tmp_path):
    np.save(tmp_path / "m.npy", np.zeros((3, 3)))
    text = (REPO / "scenarios" / "rig_openloop.toml").read_text()
    path = tmp_path / "rig.toml"
    path.write_text(text.replace("[plant.parameters]\n",
                                 '[plant.heightmap]\nfile = "m.npy"\ncell = 0.1\n\n[plant.parameters]\n', 1))
    with pytest.raises(ScenarioError, match="plant.heightmap applies to RoverPlant, not SingleWheelRig"):
        load_scenario(path)


def test_the_fmu_without_the_map_file_fails_initialization_with_its_path(rover_plant_fmu):
    with pytest.raises(Exception, match="terrain = 3 \\(height map\\): .*heightmap.bin: cannot be opened"):
        FmuPlant(rover_plant_fmu, 1e-3, {"terrain": 3})
