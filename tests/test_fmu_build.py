"""The FMU build: clear errors, staleness by build key, and the modelDescription repair."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus import toolchain
from fmus.rumoca_0_9_13 import c_patches, model_description
from fmus.build import build_fmu, fmu_guid
from fmus.build_error import BuildError

# every test here builds an FMU (rumoca, gcc)
pytestmark = pytest.mark.fmu

DECAY = """model Decay "x' = -x/tau"
  parameter Real tau(unit="s") = 2 "Time constant";
  Real x(unit="1", start=1, fixed=true) "Decaying state";
equation
  der(x) = -x/tau;
end Decay;
"""


def write_sources(directory: Path, files: dict[str, str]) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (directory / name).write_text(text)
    return directory


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args],
                          capture_output=True, text=True, cwd=Path(__file__).parents[1])


def test_syntax_error_names_file_and_line_without_traceback(tmp_path):
    broken = DECAY.replace("der(x) = -x/tau;", "der(x) = -x/ ;")
    sources = write_sources(tmp_path / "src", {"A_Other.mo": "package P\nend P;\n",
                                                "Decay.mo": broken})
    result = run_cli("build-fmu", "Decay", "--sources", str(sources), "--out", str(tmp_path))
    assert result.returncode == 2
    assert f"{sources / 'Decay.mo'}:5:" in result.stderr  # file:line of the bad equation
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "Decay.fmu").exists()


def test_unknown_variable_names_the_file(tmp_path):
    sources = write_sources(tmp_path, {"Decay.mo": DECAY.replace("der(x) = -x/tau;", "der(x) = -x/tau_typo;")})
    with pytest.raises(BuildError, match=r"Decay\.mo:5: .*tau_typo"):
        build_fmu("Decay", source_dir=sources, out_dir=tmp_path / "out")


def test_unknown_model_is_reported(tmp_path):
    sources = write_sources(tmp_path, {"Decay.mo": DECAY})
    result = run_cli("build-fmu", "Nope", "--sources", str(sources), "--out", str(tmp_path))
    assert result.returncode == 2 and "model 'Nope' not found" in result.stderr


def test_wrong_rumoca_version_is_refused(monkeypatch, tmp_path):
    monkeypatch.setattr(toolchain.metadata, "version", lambda name: "0.10.0")
    with pytest.raises(BuildError, match=r"rumoca 0\.10\.0 is installed.*pinned to 0\.9\.13"):
        build_fmu("Decay", source_dir=write_sources(tmp_path, {"Decay.mo": DECAY}),
                  out_dir=tmp_path / "out")


def test_missing_gcc_is_reported(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(BuildError, match="gcc was not found on PATH"):
        build_fmu("Decay", source_dir=write_sources(tmp_path, {"Decay.mo": DECAY}),
                  out_dir=tmp_path / "out")


def test_rebuild_only_when_the_sources_change(tmp_path):
    sources = write_sources(tmp_path / "src", {"Decay.mo": DECAY})
    fmu = build_fmu("Decay", source_dir=sources, out_dir=tmp_path)
    first_guid, first_mtime = fmu_guid(fmu), fmu.stat().st_mtime_ns
    assert build_fmu("Decay", source_dir=sources, out_dir=tmp_path) == fmu
    assert fmu.stat().st_mtime_ns == first_mtime  # not rewritten
    write_sources(sources, {"Decay.mo": DECAY.replace("= 2 ", "= 3 ")})
    build_fmu("Decay", source_dir=sources, out_dir=tmp_path)
    assert fmu_guid(fmu) not in (None, first_guid)
    with zipfile.ZipFile(fmu) as archive:
        assert fmu_guid(fmu) in archive.read("resources/build-info.json").decode()


def test_builds_of_one_model_at_once_each_leave_a_whole_fmu(tmp_path, monkeypatch):
    """Two builds of the same model into the same folder at the same time (a sweep's
    workers), made to write their archives at the same moment: both succeed, the FMU is
    whole, and no partial file is left behind."""
    import threading
    from fmus import build
    sources = write_sources(tmp_path / "src", {"Decay.mo": DECAY})
    both_writing = threading.Barrier(2, timeout=60)

    class MeetingZipFile(zipfile.ZipFile):
        def close(self):
            if self.mode == "w":
                both_writing.wait()
            super().close()
    monkeypatch.setattr(build.zipfile, "ZipFile", MeetingZipFile)
    errors: list[BaseException] = []

    def build_decay():
        try:
            build_fmu("Decay", source_dir=sources, out_dir=tmp_path / "out", force=True)
        except BaseException as err:
            errors.append(err)
    threads = [threading.Thread(target=build_decay) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    with zipfile.ZipFile(tmp_path / "out" / "Decay.fmu") as archive:
        assert archive.testzip() is None and "modelDescription.xml" in archive.namelist()
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["Decay.fmu"]


def test_project_fmus_carry_sources_and_build_info(single_wheel_rig_fmu):
    with zipfile.ZipFile(single_wheel_rig_fmu) as archive:
        names = set(archive.namelist())
    assert {"modelDescription.xml", "binaries/linux64/SingleWheelRig.so",
            "sources/cosim_runtime.c", "resources/build-info.json"} <= names


# --- model_description.repair on a hand-written rumoca-style description -------------

RUMOCA_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="old" numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="M"/>
  <CoSimulation modelIdentifier="M"/>
  <LogCategories><Category name="logAll"/></LogCategories>
  <ModelVariables>
    <ScalarVariable name="q[1]" valueReference="0" causality="local" variability="continuous" initial="exact">
      <Real start="[0.5, 0.7]" unit="m"/></ScalarVariable>
    <ScalarVariable name="q[2]" valueReference="1" causality="local" variability="continuous" initial="exact">
      <Real start="[0.5, 0.7]" unit="m"/></ScalarVariable>
    <ScalarVariable name="der(q[1])" valueReference="2" causality="local" variability="continuous">
      <Real/></ScalarVariable>
    <ScalarVariable name="der(q[2])" valueReference="3" causality="local" variability="continuous">
      <Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="4" causality="parameter" variability="fixed" initial="exact" description="stiffness">
      <Real start="2.0" unit="N/m"/></ScalarVariable>
    <ScalarVariable name="k2" valueReference="5" causality="parameter" variability="fixed" initial="exact">
      <Real start="4.0" unit="N/m"/></ScalarVariable>
    <ScalarVariable name="__pre__.r[1]" valueReference="6" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs/></ModelStructure>
</fmiModelDescription>
"""


@pytest.fixture
def repaired() -> ET.Element:
    text = model_description.repair(
        RUMOCA_XML, guid="key123", calculated_parameters=frozenset({"k2"}),
        calculated_starts=frozenset({"q[2]"}), declared_outputs=frozenset({"q"}), substep_vr=7)
    return ET.fromstring(text)


def variable(root: ET.Element, name: str) -> ET.Element:
    return next(v for v in root.iter("ScalarVariable") if v.get("name") == name)


def test_repair_sets_guid_and_cosimulation_only(repaired):
    assert repaired.get("guid") == "key123"
    assert repaired.find("ModelExchange") is None and repaired.find("CoSimulation") is not None


def test_repair_fixes_starts_derivatives_and_causality(repaired):
    q1, q2 = variable(repaired, "q[1]"), variable(repaired, "q[2]")
    assert q1[0].get("start") == "0.5" and q1.get("causality") == "output"
    assert q2.get("initial") == "calculated" and "start" not in q2[0].attrib
    assert variable(repaired, "der(q[2])")[0].get("derivative") == "2"
    k2 = variable(repaired, "k2")
    assert k2.get("causality") == "calculatedParameter" and "start" not in k2[0].attrib
    assert variable(repaired, "__pre__.r[1]").get("causality") == "local"
    k = variable(repaired, "k")
    assert k.get("description") == "stiffness" and k[0].get("unit") == "N/m"  # kept


def test_repair_adds_substep_units_and_structure(repaired):
    substep = variable(repaired, "cosim.substep")
    assert substep.get("valueReference") == "7" and substep[0].get("start") == "0.00025"
    units = {u.get("name") for u in repaired.find("UnitDefinitions")}
    assert units == {"m", "N/m", "s"}
    structure = repaired.find("ModelStructure")
    assert [u.get("index") for u in structure.find("Outputs")] == ["1", "2"]
    assert [u.get("index") for u in structure.find("Derivatives")] == ["3", "4"]
    assert {u.get("index") for u in structure.find("InitialUnknowns")} == {"2", "3", "4", "6"}


# --- evaluation order: rumoca puts equations that read a derivative alias last ----------

ORDER = """model Order "x'' + 0.4 x' + 4 x = 0 with the damping force read before rumoca computes it"
  Real x(unit="m", start=1, fixed=true) "Position";
  Real v(unit="m/s", start=0, fixed=true) "Velocity";
  Real a(unit="m/s2") "Acceleration, reads the damping term";
  Real damping(unit="m/s2") "Damping term 0.4 v (reads a derivative alias)";
equation
  der(x) = v;
  a = -4*x - damping;
  damping = 0.4*v;
  der(v) = a;
end Order;
"""


def test_stale_evaluation_order_is_counted_and_repaired(tmp_path):
    """rumoca evaluates ``a`` before ``damping``; the build finds that two passes are
    needed and the FMU then matches the analytic damped oscillator to 1e-9."""
    import numpy as np
    from cosim.core.plant import FmuPlant
    fmu = build_fmu("Order", source_dir=write_sources(tmp_path / "src", {"Order.mo": ORDER}),
                    out_dir=tmp_path)
    with zipfile.ZipFile(fmu) as archive:
        assert "#define COSIM_ALGEBRAIC_PASSES 2" in archive.read("sources/Order_fmu.c").decode()
    with FmuPlant(fmu, 1e-3) as plant:
        x = []
        for tick in range(3000):
            plant.step(tick)
            x.append(plant.get(["x"])[0])
    t = np.arange(1, 3001) * 1e-3
    zeta_w, w_d = 0.2, np.sqrt(4 - 0.04)
    exact = np.exp(-zeta_w * t) * (np.cos(w_d * t) + zeta_w / w_d * np.sin(w_d * t))
    assert np.max(np.abs(np.array(x) - exact)) < 1e-9


# --- C text patches of rumoca's output: each one checks that it applied -----------------

def test_every_c_patch_applies_to_rumoca_output_and_changes_it(tmp_path):
    """On the C code rumoca writes for a model, each patch's pattern occurs as often as
    the patch expects, and applying it changes the text."""
    from fmus.rumoca_0_9_13.compile import compile_model
    from fmus.sources import CompilationUnit
    unit = CompilationUnit.from_directory(write_sources(tmp_path, {"Decay.mo": DECAY}))
    c_source = compile_model(unit, "Decay").c_source
    for patch in c_patches.PATCHES:
        assert c_source.count(patch.pattern) == patch.count, patch.name
        assert patch.apply(c_source, "Decay.mo") != c_source


@pytest.mark.parametrize("patch", c_patches.PATCHES, ids=lambda p: p.name)
def test_a_c_patch_whose_pattern_does_not_match_raises(tmp_path, patch):
    """A C text in which the pattern was changed (as another rumoca version might write
    it), or occurs twice: BuildError naming the patch and its pattern, not a silent no-op."""
    from fmus.rumoca_0_9_13.compile import compile_model
    from fmus.sources import CompilationUnit
    unit = CompilationUnit.from_directory(write_sources(tmp_path, {"Decay.mo": DECAY}))
    c_source = compile_model(unit, "Decay").c_source
    doctored = c_source.replace(patch.pattern, patch.pattern.replace("m)", "m) ", 1))
    assert doctored != c_source
    for text in (doctored, c_source + patch.pattern):
        with pytest.raises(BuildError) as err:
            patch.apply(text, "Decay.mo")
        message = str(err.value)
        assert message.startswith("Decay.mo: ") and f"C patch '{patch.name}'" in message
        assert repr(patch.pattern) in message
    with pytest.raises(BuildError, match=f"C patch '{patch.name}'"):
        c_patches.patch_c_source(doctored, "Decay.mo")


def test_the_build_key_covers_the_compiler_workarounds():
    """The key hashes every module of fmus/rumoca_0_9_13 (a changed workaround rebuilds)."""
    from fmus import build
    moved = set(Path(c_patches.__file__).parent.glob("*.py"))
    assert len(moved) >= 7 and moved <= set(build.build_code())


def test_the_gcc_call_does_not_hide_warnings(tmp_path, monkeypatch):
    """A warning in the C code fails the build with gcc's message (no -w)."""
    from fmus import build
    monkeypatch.setattr(build, "patch_c_source",
                        lambda c, where: c + "\nstatic int cosim_warn(int *p) { return p; }\n")
    with pytest.raises(BuildError, match=r"(?s)Decay\.mo:1: .*\[-Werror=int-conversion\]"):
        build_fmu("Decay", source_dir=write_sources(tmp_path, {"Decay.mo": DECAY}),
                  out_dir=tmp_path / "out")


# --- reduced passes: each evaluation runs only the statements it needs ------------------

REDUCED = """model Reduced "A damped oscillator driven by an input force, with output-only energy and power"
  parameter Real k(unit="N/m") = 4 "Stiffness per unit mass";
  parameter Real d(unit="N.s/m") = 0.4 "Damping per unit mass";
  input Real F(unit="N", start = 0) "Force per unit mass";
  output Real energy_out(unit="J") "Energy per unit mass";
  output Real power_out(unit="W") "Power of the force per unit mass";
  Real x(unit="m", start = 1, fixed = true) "Position";
  Real v(unit="m/s", start = 0, fixed = true) "Velocity";
  Real spring(unit="N") "Spring force: the states only";
  Real total(unit="N") "Total force: states and input";
  Real energy(unit="J") "Energy: read by no derivative";
  Real power(unit="W") "Power of the force: input, read by no derivative";
equation
  spring = -k*x;
  total = spring - d*v + F;
  der(x) = 1.0*v;
  der(v) = 1.0*total;
  energy = 0.5*k*x^2 + 0.5*v^2;
  power = F*v;
  energy_out = 1.0*energy;
  power_out = 1.0*power;
end Reduced;
"""


def _unreduced(c_source: str, input_vrs: frozenset[int]):
    """What the build did before the reduced passes: a full pass at every evaluation but
    the RK4 stages k2..k4, and rumoca's second pass after the derivatives."""
    from fmus.rumoca_0_9_13.reduced_passes import ReducedPasses, _fallback_functions
    return ReducedPasses(_fallback_functions(), -1, -1, -1, False, True, "unreduced (test)")


def _trajectory(fmu: Path, forces: np.ndarray, stiffness_change: tuple[int, float]) -> np.ndarray:
    """Every variable after each 1 ms step with the force ``forces[tick]``; at tick
    ``stiffness_change[0]`` the parameter k is set to ``stiffness_change[1]``."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    description = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    every = sorted(vr.values())
    unzipped = extract(str(fmu))
    fmu_slave = FMU2Slave(guid=description.guid, unzipDirectory=unzipped,
                          modelIdentifier="Reduced", instanceName="reduced")
    fmu_slave.instantiate()
    fmu_slave.setupExperiment(startTime=0.0)
    fmu_slave.setReal([vr["cosim.substep"]], [5e-4])
    fmu_slave.enterInitializationMode()
    fmu_slave.exitInitializationMode()
    rows = []
    for tick, force in enumerate(forces):
        if tick == stiffness_change[0]:
            fmu_slave.setReal([vr["k"]], [stiffness_change[1]])
        fmu_slave.setReal([vr["F"]], [float(force)])
        fmu_slave.doStep(currentCommunicationPoint=tick * 1e-3, communicationStepSize=1e-3)
        rows.append(fmu_slave.getReal(every))
    fmu_slave.terminate()
    fmu_slave.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    return np.array(rows)


def test_reduced_passes_give_the_values_of_full_passes_bit_for_bit(tmp_path, monkeypatch):
    """Reduced has 6 statements in compute_algebraics; the derivatives read spring and
    total (the stage pass), of which only total depends on the input (the input pass).
    Driven by a random force, with k changed mid-run (a parameter: the next step may not
    use the input pass), every variable after every step equals, bit for bit, that of
    the same model built without reduced passes."""
    from fmus import build
    sources = write_sources(tmp_path / "src", {"Reduced.mo": REDUCED})
    reduced = build_fmu("Reduced", source_dir=sources, out_dir=tmp_path / "reduced")
    with zipfile.ZipFile(reduced) as archive:
        c_text = archive.read("sources/Reduced_fmu.c").decode()
    assert "compute_algebraics: 6 statements, stage pass 2, input pass 1 */" in c_text
    stage = c_text[c_text.index("static void compute_algebraics_stage("):]
    stage = stage[:stage.index("\n}\n")]
    assert "spring = " in stage and "= spring;" not in stage   # read by total only, not stored
    assert "= total;" in stage                                 # read by der(v): stored
    assert "#define COSIM_REDUCED_PASSES 1" in c_text and "#define COSIM_TRAILING_PASS 0" in c_text
    monkeypatch.setattr(build, "reduced_passes", _unreduced)
    full = build_fmu("Reduced", source_dir=sources, out_dir=tmp_path / "full")
    with zipfile.ZipFile(full) as archive:
        assert "#define COSIM_REDUCED_PASSES 0" in archive.read("sources/Reduced_fmu.c").decode()
    forces = np.random.default_rng(3).normal(0.0, 2.0, 3000)
    a = _trajectory(reduced, forces, (1500, 9.0))
    b = _trajectory(full, forces, (1500, 9.0))
    assert np.all(np.abs(a[:, 0]) > 0) and a.shape[1] >= 12
    assert a.tobytes() == b.tobytes()
    # the change of k is felt: the trajectory differs from one without it
    assert _trajectory(reduced, forces, (-1, 0.0)).tobytes() != a.tobytes()


def test_reduced_passes_fall_back_to_the_full_pass_on_code_they_do_not_cover(tmp_path):
    """A line of compute_algebraics that is no statement, store or declaration (here a
    loop), a model with event indicators, or derivative code that reads an algebraic by
    name instead of by slot: every pass is the full one, and the fallback says why."""
    from fmus.rumoca_0_9_13.compile import compile_model
    from fmus.rumoca_0_9_13.reduced_passes import reduced_passes
    from fmus.sources import CompilationUnit
    unit = CompilationUnit.from_directory(write_sources(tmp_path, {"Reduced.mo": REDUCED}))
    c_source = compile_model(unit, "Reduced").c_source
    assert reduced_passes(c_source, frozenset()).reduced
    marker = "    /* Evaluate algebraic variables"
    looped = c_source.replace(marker, "    for (int i = 0; i < 1; i++) { }\n" + marker, 1)
    passes = reduced_passes(looped, frozenset())
    assert not passes.reduced and "does not recognize" in passes.fallback
    assert "compute_algebraics_stage(ModelInstance* m) { compute_algebraics(m); }" in passes.c_functions
    events = c_source.replace("#define N_EVENT_INDICATORS 0", "#define N_EVENT_INDICATORS 1", 1)
    assert "N_EVENT_INDICATORS > 0" in reduced_passes(events, frozenset()).fallback
    reset = "    memset(m->xdot, 0, sizeof(m->xdot));\n"
    by_name = c_source.replace(reset, reset + "\tdouble __r99 = spring;\n", 1)   # not by slot
    assert by_name != c_source
    assert "compute_derivatives has a line" in reduced_passes(by_name, frozenset()).fallback


# --- gcc's flags: a faster encoding, the same results ------------------------------------

def test_optimisation_flags_add_avx_only_where_the_cpu_has_it(tmp_path):
    """-mavx follows the 'flags' line of /proc/cpuinfo; fused multiply-adds are always off."""
    with_avx, without = tmp_path / "avx", tmp_path / "sse"
    with_avx.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx avx2 fma\n")
    without.write_text("processor\t: 0\nflags\t\t: fpu sse2 sse4_1 avx512_bf16\n")
    assert toolchain.optimisation_flags(str(with_avx)) == ("-O2", "-ffp-contract=off", "-mavx")
    assert toolchain.optimisation_flags(str(without)) == ("-O2", "-ffp-contract=off")
    assert toolchain.optimisation_flags(str(tmp_path / "absent")) == ("-O2", "-ffp-contract=off")


def _rebuilt_without_avx(fmu: Path, out: Path, monkeypatch) -> Path:
    """A copy of ``fmu`` whose binary gcc compiled from the FMU's own sources with the
    flags of a CPU without AVX."""
    from fmus import build
    monkeypatch.setattr(toolchain, "optimisation_flags", lambda: ("-O2", "-ffp-contract=off"))
    sources = out / "sources"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(sources, [n for n in archive.namelist() if n.startswith("sources/")])
    binary = out / "plain.so"
    c_files = [p for p in sorted((sources / "sources").glob("*.c")) if p.name != "cosim_runtime.c"
               and p.name.endswith(("_fmu.c", "scm.c"))]
    build._gcc(toolchain.gcc_path(), c_files, binary, fmu.name)
    copy = out / fmu.name
    so_name = f"binaries/linux64/{fmu.stem}.so"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(copy, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            dst.writestr(item, binary.read_bytes() if item.filename == so_name else src.read(item))
    return copy


def test_the_avx_build_of_the_rover_plant_steps_bit_for_bit_like_a_build_without(
        rover_plant_fmu, tmp_path, monkeypatch):
    """The project's RoverPlant.fmu (gcc -mavx on this CPU) and the same sources compiled
    without -mavx, driven alike over 1.5 s across the kink with a swerving steering
    command, TerRA on two wheels, Bekker-Wong on two, the synthesis law on two: every
    output after every step is the same double."""
    from cosim.core.plant import FmuPlant
    from cosim.rover.equilibrium_start import equilibrium_parameters
    if "-mavx" not in toolchain.optimisation_flags():
        pytest.skip("this CPU has no AVX: the build adds no -mavx")
    plain = _rebuilt_without_avx(rover_plant_fmu, tmp_path, monkeypatch)
    models = {"contact_model[1]": 1.0, "contact_model[2]": 1.0,
              "contact_model[3]": 2.0, "contact_model[4]": 2.0}
    start = equilibrium_parameters(rover_plant_fmu, x=-1.25, parameters={"terrain": 1} | models)
    start |= {"drive_mode": 1, "steer_mode": 1}
    runs = []
    for fmu in (rover_plant_fmu, plain):
        with FmuPlant(fmu, 1e-3, start) as plant:
            rate = np.array([n.startswith("omega_cmd") for n in plant.input_names], float)
            steer = np.array([n.startswith("delta_cmd") for n in plant.input_names], float)
            rows = []
            for tick in range(1500):
                wave = np.sin(2 * np.pi * tick / 700)
                plant.set_inputs((0.3 + 0.05 * wave) * rate + 0.2 * wave * steer)
                plant.step(tick)
                rows.append(plant.outputs())
            runs.append(np.array(rows))
    assert rate.sum() == 6 and steer.sum() == 6
    assert np.ptp(runs[0], axis=0).max() > 0.01            # the rover moved
    assert runs[0].tobytes() == runs[1].tobytes()
