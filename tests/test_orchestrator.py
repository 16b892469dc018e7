"""The lockstep orchestrator: exactness, determinism across transports, and failures."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.core.orchestrator import run_scenario
from cosim.core.plant import FmuPlant
from cosim.core.scenario import load_scenario
from cosim.core.transport import free_endpoint

# every test here steps an FMU (the single-wheel rig) through the orchestrator
pytestmark = pytest.mark.fmu

REPO = Path(__file__).parents[1]
RIG = REPO / "scenarios" / "rig_openloop.toml"
FAULTS = Path(__file__).parent / "support" / "lockstep_faults.py"


def run(tmp_path: Path, fmu: Path, *overrides: str, transport: str = "inproc",
        attach: str | None = None, name: str = "run"):
    scenario = load_scenario(RIG, list(overrides))
    return run_scenario(scenario, fmu, tmp_path / name, transport=transport, attach=attach)


def table(outcome) -> dict[str, np.ndarray]:
    data = pq.read_table(outcome.out_dir / "results.parquet")
    return {name: data.column(name).to_numpy() for name in data.column_names}


def run_json(outcome) -> dict:
    return json.loads((outcome.out_dir / "run.json").read_text())


def test_lockstep_run_equals_stepping_the_plant_directly(tmp_path, single_wheel_rig_fmu):
    """Row k holds the outputs at t_k and the command applied over [t_k, t_k+1), bit for bit."""
    outcome = run(tmp_path, single_wheel_rig_fmu, "duration=3.0")
    assert (outcome.status, outcome.last_tick, outcome.exit_code) == ("completed", 2999, 0)
    rows = table(outcome)
    assert np.array_equal(rows["tick"], np.arange(3000))
    assert np.array_equal(rows["time"], np.arange(3000) * 1e-3)
    scenario = load_scenario(RIG)
    with FmuPlant(single_wheel_rig_fmu, 1e-3, scenario.plant.parameters) as plant:
        direct = np.empty((3000, len(plant.output_names)))
        for tick in range(3000):
            direct[tick] = plant.outputs()
            plant.set_inputs([0.0, 0.5 if tick >= 2000 else 0.0, 10.0])
            plant.step(tick)
        names = plant.output_names
    assert np.array_equal(np.column_stack([rows[n] for n in names]), direct)
    assert np.array_equal(rows["omega_cmd"], np.where(np.arange(3000) >= 2000, 0.5, 0.0))
    assert np.all(rows["F_resist"] == 10.0)


def test_results_carry_units_and_run_json(tmp_path, single_wheel_rig_fmu):
    outcome = run(tmp_path, single_wheel_rig_fmu, "duration=0.5", "output.csv=true")
    schema = pq.read_schema(outcome.out_dir / "results.parquet")
    assert schema.field("F_N").metadata[b"unit"] == b"N"
    assert schema.field("ref.v_x.d1").metadata[b"unit"] == b"m/s2"
    record = run_json(outcome)
    assert record["status"] == "completed" and record["last_tick"] == 499
    assert record["fmu"]["guid"] and record["versions"]["fmpy"] == "0.3.32"
    assert record["timing"]["rtf_total"] > 0 and "p99_us" in record["timing"]["plant"]
    csv_lines = (outcome.out_dir / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 501 and csv_lines[0].startswith("tick,time[s],x[m]")


@pytest.mark.slow   # the ICR run over every transport below is the fast set's check
@pytest.mark.parametrize("transport, udp_poll", [("zmq", "block"), ("zmq-ipc", "block"),
                                                 ("udp", "block"), ("udp", "busy"), ("shm", "block")])
def test_every_transport_gives_bit_identical_results(tmp_path, single_wheel_rig_fmu, transport,
                                                     udp_poll):
    reference = table(run(tmp_path, single_wheel_rig_fmu, "duration=2.5", name="inproc"))
    outcome = run(tmp_path, single_wheel_rig_fmu, "duration=2.5", f'bus.udp_poll="{udp_poll}"',
                  transport=transport, name=transport)
    assert outcome.status == "completed", outcome.reason
    rows = table(outcome)
    assert rows.keys() == reference.keys()
    for name, values in reference.items():
        assert values.tobytes() == rows[name].tobytes(), name


def test_udp_endpoints_get_the_scenario_poll_mode_unless_they_choose():
    from cosim.core.controller_link import _with_udp_poll
    assert _with_udp_poll("udp://127.0.0.1:5000", "busy") == "udp://127.0.0.1:5000?poll=busy"
    assert _with_udp_poll("udp://h:1?linger=0", "block") == "udp://h:1?linger=0&poll=block"
    assert _with_udp_poll("udp://h:1?poll=block", "busy") == "udp://h:1?poll=block"
    assert _with_udp_poll("shm://x", "busy") == "shm://x"


def start_faulty_controller(mode: str, tick: int, kind: str = "zmq") -> tuple[str, subprocess.Popen]:
    endpoint = free_endpoint(kind)
    process = subprocess.Popen([sys.executable, str(FAULTS), endpoint, mode, str(tick)], cwd=REPO)
    return endpoint, process


@pytest.fixture(scope="module")
def clean_rig_run(tmp_path_factory, single_wheel_rig_fmu):
    """The 2 s rig run that the fault tests abort, in-process and without a fault."""
    outcome = run(tmp_path_factory.mktemp("clean"), single_wheel_rig_fmu, "duration=2.0")
    assert outcome.status == "completed", outcome.reason
    return table(outcome)


@pytest.mark.parametrize("kind", ["zmq", pytest.param("udp", marks=pytest.mark.slow),
                                  pytest.param("shm", marks=pytest.mark.slow)])
@pytest.mark.parametrize("mode, reason", [
    ("die", "tick 700: no command frame within 2 s: controller at"),
    ("hang", "tick 700: no command frame within 2 s: controller at"),
    ("wrong-tick", "tick 700: out-of-order command frame: expected tick 700, got tick 701"),
    ("short", "tick 700: malformed command frame"),
    ("error", "tick 700: the controller failed on purpose"),
])
def test_faulty_controller_aborts_and_keeps_every_completed_tick(tmp_path, single_wheel_rig_fmu,
                                                                  clean_rig_run, mode, reason, kind):
    """A controller that fails at tick 700: the run aborts with the reason, and the 700 kept
    rows equal the first 700 rows of the clean run bit for bit in every column (not only the
    tick column), over ZeroMQ, UDP and shared memory."""
    endpoint, process = start_faulty_controller(mode, 700, kind)
    try:
        outcome = run(tmp_path, single_wheel_rig_fmu, "duration=2.0", transport=kind,
                      attach=endpoint)
    finally:
        process.kill()
        process.wait()
    assert (outcome.status, outcome.last_tick, outcome.exit_code) == ("aborted", 699, 1)
    assert outcome.reason.startswith(reason), outcome.reason
    rows = table(outcome)
    assert np.array_equal(rows["tick"], np.arange(700))
    assert rows.keys() == clean_rig_run.keys()
    for name, values in clean_rig_run.items():
        assert values[:700].tobytes() == rows[name].tobytes(), name
    record = run_json(outcome)
    assert record["status"] == "aborted" and record["last_tick"] == 699 and record["rows"] == 700
    assert record["tick_loop"].startswith("compiled" if kind in ("shm", "udp") else "python")


@pytest.mark.parametrize("transport", ["inproc", "shm"])
def test_non_finite_plant_output_is_named(tmp_path, single_wheel_rig_fmu, transport):
    """An infinite force input from t = 0.3 s makes the states non-finite in that step, in
    the Python loop and in the compiled one (shm): the same reason, the 300 rows before."""
    outcome = run(tmp_path, single_wheel_rig_fmu, "duration=1.0",
                  'controller.params.commands.F_resist=[[0.0, 10.0], [0.3, inf]]',
                  transport=transport)
    assert outcome.status == "aborted" and outcome.last_tick == 299, outcome.reason
    assert outcome.reason.startswith("fmi2DoStep failed at tick 300")
    assert "not finite: x, " in outcome.reason and "vx" in outcome.reason
    record = run_json(outcome)
    assert record["rows"] == 300
    assert record["tick_loop"].startswith("compiled" if transport in ("shm", "udp") else "python")


def cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                          text=True, cwd=REPO, **kwargs)


@pytest.mark.slow
def test_cli_run_completes_over_zmq(tmp_path):
    result = cli("run", str(RIG), "--stop-time", "0.5", "--out", str(tmp_path / "r"))
    assert result.returncode == 0, result.stderr
    assert "rig_openloop with openloop: completed" in result.stdout
    assert pq.read_table(tmp_path / "r" / "results.parquet").num_rows == 500


@pytest.mark.slow
def test_cli_user_errors_exit_2_in_one_line(tmp_path):
    result = cli("run", str(RIG), "--set", "duration=-1", "--out", str(tmp_path / "r"))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"{RIG}: duration: -1: Input should be greater than 0" in result.stderr
    assert not (tmp_path / "r").exists()  # refused before any FMU was loaded
    result = cli("run", str(RIG), "--set", "controller.params.commands.F_push=[[0.0, 1.0]]",
                 "--transport", "inproc", "--out", str(tmp_path / "m"))
    assert result.returncode == 2 and "schema mismatch" in result.stderr
    assert "'F_push' is not a plant input" in result.stderr
    result = cli("run", str(RIG), "--set", "plant.parameters.k_typo=1", "--out", str(tmp_path / "p"))
    assert result.returncode == 2 and "has no parameter(s) k_typo" in result.stderr
    assert result.stderr.startswith(f"rover-cosim: error: {RIG}: ")


def test_plant_parameters_the_rover_refuses_are_one_line_naming_the_file(tmp_path):
    """A start pose solved on the plant: an unknown parameter and one outside the FMU's range
    are each one line with the scenario file, the field and the value, exit 2."""
    nominal = REPO / "scenarios" / "nominal.toml"
    for setting, said in (("plant.parameters.nonexistent=1",
                           "RoverPlant.fmu has no parameter(s) nonexistent (plant.parameters)"),
                          ("plant.parameters.K_lock=-1",
                           "plant.parameters: the plant refuses them: parameter K_lock = -1: "
                           "outside its range [0, inf]")):
        result = cli("run", str(nominal), "--stop-time", "0.01", "--set", setting,
                     "--out", str(tmp_path / "r"))
        assert result.returncode == 2
        assert result.stderr == f"rover-cosim: error: {nominal}: {said}\n", result.stderr


def test_endpoint_in_use_is_a_user_error():
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        result = cli("controller", "serve", "--endpoint", f"udp://127.0.0.1:{port}")
    assert result.returncode == 2 and f"127.0.0.1:{port}" in result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.slow
def test_ctrl_c_flushes_and_exits_130(tmp_path):
    out = tmp_path / "r"
    # SIGINT back to its default in the child: a suite started in the background (a shell's
    # `cmd &`) passes SIGINT on ignored, and Python then installs no KeyboardInterrupt for it
    process = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(RIG),
                                "--stop-time", "600", "--out", str(out)], cwd=REPO,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not _session_open(out):
        time.sleep(0.2)
    time.sleep(1.5)              # the loop is running: rows to keep
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=30)
    assert process.returncode == 130, stderr
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "aborted" and record["reason"] == "interrupted"
    rows = pq.read_table(out / "results.parquet").num_rows
    assert rows == record["last_tick"] + 1 > 0


def _session_open(out: Path) -> bool:
    """run.json says the run is going and the controller session is open (frame sizes known)."""
    try:
        record = json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        return False
    return record["status"] == "running" and "frame_bytes" in record


def test_ctrl_c_before_the_session_opens_is_recorded(tmp_path, single_wheel_rig_fmu, monkeypatch):
    """An interrupt while the controller session opens: run.json says aborted/interrupted, exit
    130, and no controller process is left behind."""
    from cosim.core import lockstep, orchestrator
    spawned = []

    def interrupted_handshake(self, *args, **kwargs):
        spawned.append(args[2].process)
        raise KeyboardInterrupt
    monkeypatch.setattr(lockstep.Lockstep, "__init__", interrupted_handshake)
    scenario = load_scenario(RIG, ["duration=0.1"])
    outcome = orchestrator.run_scenario(scenario, single_wheel_rig_fmu, tmp_path / "i", transport="zmq")
    assert (outcome.status, outcome.reason, outcome.exit_code) == ("aborted", "interrupted", 130)
    assert json.loads((tmp_path / "i" / "run.json").read_text())["reason"] == "interrupted"
    assert spawned[0].poll() is not None, "the controller process was stopped"


def test_realtime_paces_to_the_wall_clock(tmp_path, single_wheel_rig_fmu):
    scenario = load_scenario(RIG, ["duration=0.4"])
    start = time.perf_counter()
    outcome = run_scenario(scenario, single_wheel_rig_fmu, tmp_path / "rt", transport="inproc",
                           realtime=True)
    assert time.perf_counter() - start >= 0.4 and outcome.status == "completed"
    timing = run_json(outcome)["timing"]
    assert timing["rtf_total"] <= 1.0 + 1e-6 and timing["overruns"] >= 0


def _through_lossy_relay(seed: int, run_attached):
    """``run_attached(endpoint)`` against a controller process listening on UDP behind a relay
    that drops 5 % of datagrams each way (``seed``); the run's outcome and the relay."""
    from cosim.core.transport import parse_endpoint
    from support.lossy_udp_proxy import LossyProxy
    server = free_endpoint("udp")
    controller = subprocess.Popen([sys.executable, "-m", "cosim.cli", "controller", "serve",
                                   "--endpoint", server], cwd=REPO)
    proxy = LossyProxy(parse_endpoint(server).port, drop=0.05, seed=seed)
    proxy.start()
    try:
        return run_attached(proxy.endpoint), proxy
    finally:
        proxy.stop()
        controller.wait(10)


@pytest.mark.slow
def test_udp_with_5_percent_loss_is_bit_identical_to_zeromq(tmp_path, single_wheel_rig_fmu):
    """A relay drops 5 % of datagrams each way: resends cost time, never a step or a tick."""
    reference = table(run(tmp_path, single_wheel_rig_fmu, "duration=2.0", transport="zmq",
                          name="zmq"))
    outcome, proxy = _through_lossy_relay(11, lambda endpoint: run(
        tmp_path, single_wheel_rig_fmu, "duration=2.0", transport="udp", attach=endpoint,
        name="udp-lossy"))
    assert outcome.status == "completed", outcome.reason
    assert proxy.dropped["request"] > 50 and proxy.dropped["reply"] > 50, proxy.dropped
    rows = table(outcome)
    for name, values in reference.items():
        assert values.tobytes() == rows[name].tobytes(), name


# ---------------------------------------------------------------- a controller that reads its sensors
NOMINAL = REPO / "scenarios" / "nominal.toml"
ICR_SHORT = ['controller.name="icr"', "controller.params={}", "duration=1.0", "trajectory.tau=0.1",
             "trajectory.steps=[{t = 0.0, v_x = 0.03, v_y = 0.01, w_z = 0.03}]"]


def icr_run(tmp_path: Path, fmu: Path, transport: str, name: str, attach: str | None = None,
            extra: tuple = ()):
    scenario = load_scenario(NOMINAL, ICR_SHORT + list(extra))
    return run_scenario(scenario, fmu, tmp_path / name, transport=transport, attach=attach)


@pytest.fixture(scope="module")
def icr_reference(tmp_path_factory, rover_plant_fmu):
    """1 s of the RoverPlant with the ICR controller in-process: forward, sideways and turning
    from t = 0 (the reference filter at tau = 0.1 s), so every command depends on the sensors."""
    outcome = icr_run(tmp_path_factory.mktemp("icr"), rover_plant_fmu, "inproc", "inproc")
    assert outcome.status == "completed", outcome.reason
    rows = table(outcome)
    commands = np.column_stack([rows[f"omega_cmd[{i}]"] for i in range(1, 7)]
                               + [rows[f"delta_cmd[{i}]"] for i in range(1, 7)])
    assert np.ptp(commands[500:], axis=0).min() > 0, "every command moves with the sensors"
    return rows


@pytest.mark.parametrize("transport, udp_poll", [("zmq", "block"), ("zmq-ipc", "block"),
                                                 ("udp", "block"), ("udp", "busy"), ("shm", "block")])
def test_icr_on_the_rover_plant_is_bit_identical_over_every_transport(tmp_path, rover_plant_fmu,
                                                                      icr_reference, transport, udp_poll):
    """The ICR controller uses its sensor frame (unlike ``openloop``): a garbled, stale or
    reordered sensor value changes the commands and with them every later row. Over each
    transport, with the controller in its own process, the table equals the in-process run
    bit for bit (sensors, reference, commands, diagnostics)."""
    outcome = icr_run(tmp_path, rover_plant_fmu, transport, transport, extra=(f'bus.udp_poll="{udp_poll}"',))
    assert outcome.status == "completed", outcome.reason
    assert run_json(outcome)["tick_loop"].startswith("compiled" if transport in ("shm", "udp") else "python")
    rows = table(outcome)
    assert rows.keys() == icr_reference.keys()
    for name, values in icr_reference.items():
        assert values.tobytes() == rows[name].tobytes(), name


@pytest.mark.slow
def test_icr_over_udp_with_5_percent_loss_is_bit_identical(tmp_path, rover_plant_fmu, icr_reference):
    """A relay drops 5 % of datagrams each way between the orchestrator and an ICR controller
    process: resends cost time, never a sensor value, a step or a tick."""
    outcome, proxy = _through_lossy_relay(5, lambda endpoint: icr_run(
        tmp_path, rover_plant_fmu, "udp", "udp-lossy", attach=endpoint))
    assert outcome.status == "completed", outcome.reason
    assert proxy.dropped["request"] > 20 and proxy.dropped["reply"] > 20, proxy.dropped
    rows = table(outcome)
    for name, values in icr_reference.items():
        assert values.tobytes() == rows[name].tobytes(), name


def test_the_compiled_loop_keeps_the_python_loop_s_files_and_metrics(tmp_path, rover_plant_fmu):
    """ICR on the RoverPlant over shm for 2.3 s (blocks of 1000 ticks and a partial one),
    keeping every 7th tick: the compiled loop's results.parquet is the Python loop's byte for
    byte (the Python loop forced by an observer that takes no blocks), its metrics equal."""
    class TickByTick:
        def start(self, columns, dt, n_ticks): ...
        def tick(self, tick, row, plant_ns, round_trip_ns, controller_ns): ...
        def end(self, status, reason, last_tick): ...

    from cosim.core import orchestrator
    extra = ["duration=2.3", "output.every=7"]
    compiled = icr_run(tmp_path, rover_plant_fmu, "shm", "compiled", extra=extra)
    in_order = orchestrator._in_order
    orchestrator._in_order = lambda *observers: in_order(*observers) + (TickByTick(),)
    try:
        python = icr_run(tmp_path, rover_plant_fmu, "shm", "python", extra=extra)
    finally:
        orchestrator._in_order = in_order
    records = run_json(compiled), run_json(python)
    assert records[0]["tick_loop"] == "compiled (cosim/core/native/compiled_ticks.c)"
    assert records[1]["tick_loop"] == "python (observed tick by tick: TickByTick)"
    assert records[0]["rows"] == records[1]["rows"] == len(range(0, 2300, 7))
    files = [(o.out_dir / "results.parquet").read_bytes() for o in (compiled, python)]
    assert files[0] == files[1]
    assert records[0]["metrics"] == records[1]["metrics"] and records[0]["metrics"]
    timing = records[0]["timing"]
    assert timing["rtf_total"] > 0 and timing["plant"]["p50_us"] > 0
    assert len(timing["rtf_rolling"]) == 2
