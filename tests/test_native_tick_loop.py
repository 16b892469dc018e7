"""The compiled tick loop (``cosim.core.native``): when it runs, and what it says when it cannot.

That its runs equal the Python loop's bit for bit, failures included, is in
``test_orchestrator.py`` (shm runs take the compiled loop)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cosim.core import native
from cosim.core.native.compiled_ticks import CompiledTicks
from cosim.core.orchestrator import run_scenario
from cosim.core.scenario import load_scenario

REPO = Path(__file__).parents[1]
RIG = REPO / "scenarios" / "rig_openloop.toml"


@pytest.fixture
def fresh_native(monkeypatch, tmp_path):
    """``native.library`` with no outcome kept and its builds in ``tmp_path``."""
    monkeypatch.setattr(native, "_LOADED", {})
    monkeypatch.setattr(native, "BUILD_DIR", tmp_path / "build")
    return native


def test_the_library_is_built_once_into_a_file_named_by_its_source(fresh_native):
    first = fresh_native.library("compiled_ticks")
    built = list(fresh_native.BUILD_DIR.glob("compiled_ticks-*.so"))
    assert len(built) == 1 and not list(fresh_native.BUILD_DIR.glob(".*"))   # no partial left
    assert fresh_native.library("compiled_ticks") is first
    assert hasattr(first, "cosim_ticks")


def test_without_gcc_the_reason_is_one_line_and_kept(fresh_native, monkeypatch):
    monkeypatch.setattr(native.shutil, "which", lambda name: None)
    for _ in range(2):
        with pytest.raises(native.NativeUnavailable, match=r"^compiled_ticks\.c: gcc is not on PATH$"):
            fresh_native.library("compiled_ticks")
    monkeypatch.undo()
    monkeypatch.setattr(native, "_LOADED", {"compiled_ticks": native.NativeUnavailable("kept")})
    with pytest.raises(native.NativeUnavailable, match="^kept$"):
        native.library("compiled_ticks")


def test_a_source_that_does_not_compile_gives_gcc_s_first_line(fresh_native, monkeypatch, tmp_path):
    (tmp_path / "broken.c").write_text("int f(void) { return undeclared; }\n")
    monkeypatch.setattr(native, "HERE", tmp_path)
    with pytest.raises(native.NativeUnavailable) as err:
        fresh_native.library("broken")
    message = str(err.value)
    assert message.startswith("broken.c: gcc failed: ") and "undeclared" in message
    assert "\n" not in message and not list(fresh_native.BUILD_DIR.glob("*.so"))


def test_other_transports_and_plants_say_why_the_compiled_loop_does_not_apply():
    assert CompiledTicks.for_run(object(), object(), 9, 12, 1e-3, 2.0) == "the plant is not an FMU plant"


def test_without_gcc_a_shm_run_takes_the_python_loop_and_says_why(tmp_path, single_wheel_rig_fmu,
                                                                   fresh_native, monkeypatch):
    """The same run over shm with and without the compiled loop: equal files, and run.json
    names the loop and the reason."""
    scenario = load_scenario(RIG, ["duration=1.2"])
    compiled = run_scenario(scenario, single_wheel_rig_fmu, tmp_path / "compiled", transport="shm")
    monkeypatch.setattr(fresh_native, "_LOADED", {})
    monkeypatch.setattr(native.shutil, "which", lambda name: None)
    python = run_scenario(scenario, single_wheel_rig_fmu, tmp_path / "python", transport="shm")
    loops = [json.loads((o.out_dir / "run.json").read_text())["tick_loop"] for o in (compiled, python)]
    assert loops == ["compiled (cosim/core/native/compiled_ticks.c)",
                     "python (compiled_ticks.c: gcc is not on PATH)"]
    assert compiled.status == python.status == "completed"
    files = [(o.out_dir / "results.parquet").read_bytes() for o in (compiled, python)]
    assert files[0] == files[1]


def test_frames_larger_than_the_slots_leave_the_ticks_to_the_python_loop(tmp_path,
                                                                          single_wheel_rig_fmu):
    """Over a shm block with 512-byte slots the rig's frames with 19 reference values fit;
    with as many references as make the sensor frame one word larger than the slot they do
    not, and the compiled loop says why it does not apply (the Python loop's send then
    raises the size error, naming the ?size= option)."""
    from cosim.core.plant import FmuPlant
    from cosim.core.transport import connect, free_endpoint, listen
    endpoint = free_endpoint("shm") + "?size=512"
    with listen(endpoint) as server, connect(endpoint) as client, \
            FmuPlant(single_wheel_rig_fmu, 1e-3) as plant:
        client.send(b"hello")
        assert server.recv(1.0) == b"hello"
        n_outputs = len(plant.output_names)
        assert isinstance(CompiledTicks.for_run(plant, client, 19, 3, 1e-3, 1.0), CompiledTicks)
        too_many = (512 // 8) - n_outputs
        assert CompiledTicks.for_run(plant, client, too_many, 3, 1e-3, 1.0) == (
            f"a frame of {8 * (1 + n_outputs + too_many)} bytes exceeds the transport's 512")


def test_a_block_refuses_arrays_of_the_wrong_shape(tmp_path, single_wheel_rig_fmu):
    """``CompiledTicks.run`` checks its arrays before C writes into them."""
    from cosim.core.plant import FmuPlant
    from cosim.core.transport import listen, free_endpoint, connect
    endpoint = free_endpoint("shm")
    with listen(endpoint) as server, connect(endpoint) as client, \
            FmuPlant(single_wheel_rig_fmu, 1e-3) as plant:
        client.send(b"hello")
        assert server.recv(1.0) == b"hello"
        ticks = CompiledTicks.for_run(plant, client, 4, 3, 1e-3, 1.0)
        assert isinstance(ticks, CompiledTicks), ticks
        rows = np.zeros((5, ticks.n_columns + 1))
        with pytest.raises(ValueError, match="wrong shape"):
            ticks.run(0, np.zeros((5, 4)), rows, np.zeros((5, 4), dtype=np.int64))
