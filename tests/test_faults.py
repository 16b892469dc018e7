"""Actuator faults (issue 14; beyond the dissertation): the scenario's ``[[faults]]`` and
RoverPlant's fault parameters.

Validation goes through the command line as a user meets it: each bad entry is exit 2
and one stderr line naming file, field and value. The physics is the FMU alone
(``cosim.core.plant.FmuPlant`` on fmpy, no controller, constant commands, the scenarios'
0.5 ms RK4 sub-step), each against a reference derived here from the lock's parameters
(K_lock = 1e5 N m/rad, D_lock = 1200 N m s/rad, I_drive = 5.40, I_steer = 2.28 kg m2,
fmus/modelica/RoverPlant.mo) or an exact identity of the fault's definition.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.core.orchestrator import start_parameters
from cosim.core.plant import FmuPlant
from cosim.core.scenario import ScenarioError, load_scenario
from cosim.rover.faults import fault_parameters

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("rover-cosim")
DT, SUBSTEP = 1e-3, 5e-4
K_LOCK, D_LOCK, I_DRIVE, I_STEER = 1e5, 1200.0, 5.40, 2.28
T0 = 0.2                      # s, start of the faults of the physics tests
K0 = round(T0 / DT)           # its tick


# --- validation through the command line

SCENARIO = '''name = "faulty"
duration = 1.0
[plant]
model = "RoverPlant"
[controller]
name = "openloop"
'''

BAD = [  # (the [[faults]] tables, field, value as printed, words of the message)
    ('wheel = 2\nactuator = "drive"\nkind = "jammed"', "faults[1].kind", "'jammed'",
     "not a fault kind"),
    ('wheel = 2\nactuator = "steering"\nkind = "blocked"', "faults[1].kind", "'blocked'",
     "a steering that locks is 'stuck'"),
    ('wheel = 2\nactuator = "drive"\nkind = "stuck"', "faults[1].kind", "'stuck'",
     "a drive that locks is 'blocked'"),
    ('wheel = 2\nactuator = "drive"\nkind = "scaled"', "faults[1].factor", None,
     "kind 'scaled' needs a factor"),
    ('wheel = 2\nactuator = "drive"\nkind = "no_torque"\nfactor = 0.5', "faults[1].factor", "0.5",
     "applies to kind 'scaled' only"),
    ('wheel = 7\nactuator = "drive"\nkind = "no_torque"', "faults[1].wheel", "7", "not a wheel"),
    ('wheel = "LM"\nactuator = "drive"\nkind = "no_torque"\n\n[[faults]]\nwheel = 2\n'
     'actuator = "drive"\nkind = "blocked"\nstart = 3.0', "faults[2].actuator", "'drive'",
     "wheel 2 (LM) has a drive fault already (faults[1])"),
    ('wheel = 2\nactuator = "drive"\nkind = "no_torque"\ncolour = "red"', "faults[1].colour",
     "'red'", "unknown key"),
    ('wheel = 2\nactuator = "drive"\nkind = "no_torque"\nstart = -1.0', "faults[1].start", "-1.0",
     "must be >= 0"),
    ('wheel = 1\nactuator = "drive"\nkind = "scaled"\nfactor = -0.5', "faults[1].factor", "-0.5",
     "must be >= 0"),
    ('wheel = 1\nactuator = "drive"\nkind = "no_torque"\nangle = 0.1', "faults[1].angle", "0.1",
     "applies to kind 'stuck' only"),
]


def _cli_error(path: Path, *extra: str) -> str:
    result = subprocess.run([str(CLI), "run", str(path), "--stop-time", "0.01", *extra],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    return lines[0]


@pytest.mark.parametrize("faults, field, value, words", BAD,
                         ids=["unknown-kind", "blocked-steering", "stuck-drive", "scaled-no-factor",
                              "factor-for-no_torque", "wheel-7", "duplicate", "unknown-key",
                              "negative-start", "negative-factor", "angle-not-stuck"])
def test_a_bad_fault_is_one_line_naming_file_field_and_value(tmp_path, faults, field, value, words):
    path = tmp_path / "faulty.toml"
    path.write_text(SCENARIO + "\n[[faults]]\n" + faults + "\n")
    line = _cli_error(path)
    expected = f"rover-cosim: error: {path}: {field}: " + (f"{value}: " if value else "")
    assert line.startswith(expected), line
    assert words in line, line


def test_faults_on_the_rig_are_refused(tmp_path):
    """SingleWheelRig's profile has no fault parameters: ``[[faults]]`` names the models
    that take them."""
    text = (REPO / "scenarios" / "rig_openloop.toml").read_text()
    path = tmp_path / "rig.toml"
    path.write_text(text + '\n[[faults]]\nwheel = 1\nactuator = "drive"\nkind = "no_torque"\n')
    line = _cli_error(path)
    assert line.startswith(f"rover-cosim: error: {path}: faults[1]: plant.model 'SingleWheelRig' "
                           "takes no actuator faults"), line
    assert "apply to RoverPlant" in line


def test_faults_on_the_command_line(tmp_path):
    path = tmp_path / "faulty.toml"
    path.write_text(SCENARIO)
    line = _cli_error(path, "--set", 'faults=[{wheel="RX", actuator="drive", kind="no_torque"}]')
    assert line.startswith(f"rover-cosim: error: {path}: faults[1].wheel: 'RX': not a wheel"), line


def test_fault_parameters_by_kind():
    """The tables as the plant's parameters: codes 1 no torque, 2 blocked / stuck at its own
    angle, 3 scaled, 4 stuck at a given angle; names or numbers for the wheels."""
    assert fault_parameters([
        {"wheel": "RM", "actuator": "drive", "kind": "no_torque", "start": 120},
        {"wheel": 2, "actuator": "drive", "kind": "blocked"},
        {"wheel": "LF", "actuator": "drive", "kind": "scaled", "factor": 0.25, "start": 1.5},
        {"wheel": 1, "actuator": "steering", "kind": "stuck", "start": 60.0, "angle": -0.1},
        {"wheel": "RF", "actuator": "steering", "kind": "stuck", "start": 3},
        {"wheel": "LR", "actuator": "steering", "kind": "scaled", "factor": 2, "start": 0.5},
        {"wheel": "RR", "actuator": "steering", "kind": "no_torque", "start": 7}]) == {
        "drive_fault[5]": 1.0, "drive_fault_time[5]": 120.0,
        "drive_fault[2]": 2.0, "drive_fault_time[2]": 0.0,
        "drive_fault[1]": 3.0, "drive_fault_time[1]": 1.5, "drive_fault_factor[1]": 0.25,
        "steer_fault[1]": 4.0, "steer_fault_time[1]": 60.0, "steer_fault_angle[1]": -0.1,
        "steer_fault[6]": 2.0, "steer_fault_time[6]": 3.0,
        "steer_fault[3]": 3.0, "steer_fault_time[3]": 0.5, "steer_fault_factor[3]": 2.0,
        "steer_fault[4]": 1.0, "steer_fault_time[4]": 7.0}


@pytest.mark.parametrize("name, wheel, prefix, code, start", [
    ("fault_drive", 5, "drive", 1.0, 120.0), ("fault_steer", 1, "steer", 4.0, 60.0)])
def test_the_fault_scenarios(rover_plant_fmu, name, wheel, prefix, code, start):
    """The two scenario files: the nominal one plus their fault, set over the plant's
    parameters."""
    scenario = load_scenario(REPO / "scenarios" / f"{name}.toml")
    nominal = load_scenario(REPO / "scenarios" / "nominal.toml")
    assert scenario.plant == nominal.plant and scenario.trajectory == nominal.trajectory
    assert scenario.controller == nominal.controller
    parameters = fault_parameters(scenario.faults)
    assert parameters[f"{prefix}_fault[{wheel}]"] == code
    assert parameters[f"{prefix}_fault_time[{wheel}]"] == start
    if name == "fault_steer":
        assert parameters["steer_fault_angle[1]"] == pytest.approx(np.deg2rad(10.0), abs=1e-16)


# --- physics with the FMU alone

def run_plant(fmu: Path, parameters: dict, commands: dict, stop_time: float, names: list[str]):
    """Times and ``names`` at every 1 ms communication point, constant ``commands``."""
    with FmuPlant(fmu, DT, {"cosim.substep": SUBSTEP, **parameters}) as plant:
        u = np.zeros(len(plant.input_names))
        for name, value in commands.items():
            u[plant.input_names.index(name)] = value
        rows = [plant.get(names)]
        for k in range(round(stop_time / DT)):
            plant.set_inputs(u)
            plant.step(k)
            rows.append(plant.get(names))
    return np.arange(len(rows)) * DT, np.array(rows)


def unit_velocity_response_peak(inertia: float) -> float:
    """max over t of h(t), I h'' + D h' + K h = 0, h(0) = 0, h'(0) = 1: the largest
    deflection of the lock per unit of the axis rate at its start, (e^(l1 t) - e^(l2 t))/(l1 - l2)."""
    l1, l2 = np.roots([inertia, D_LOCK, K_LOCK]).astype(complex)
    t = np.linspace(0.0, 0.2, 200001)
    return float(np.max(np.real((np.exp(l1 * t) - np.exp(l2 * t)) / (l1 - l2))))


def test_no_torque_drive(rover_plant_fmu):
    """(a) From t0 no torque reaches the axis: T_drive_axis is exactly 0 while T_drive, the
    actuator's (unlimited here) torque, equals the 10 N m command. The wheel then only feels
    the ground, I_drive*omega' = -r*F_x (3.27) (synthesis contact): each step's change of
    omega equals -dt*r*F_x/I_drive by the trapezoid rule to 1e-7 rad/s (its error; measured
    1.3e-8), where the actuator's 10 N m would add dt*10/I_drive = 1.9e-3 rad/s. Pushed by
    wheel 1, it rolls on with the rover."""
    names = ["T_drive[2]", "T_drive_axis[2]", "omega[2]", "F_c_x[2]", "T_drive_axis[1]", "T_drive[1]"]
    t, y = run_plant(rover_plant_fmu, {"drive_fault[2]": 1, "drive_fault_time[2]": T0},
                     {"T_drive_cmd[2]": 10.0, "T_drive_cmd[1]": 10.0}, 1.0, names)
    T, T_axis, omega, F_x = y[:, 0], y[:, 1], y[:, 2], y[:, 3]
    assert np.array_equal(T_axis[:K0], T[:K0])                 # before: the actuator's torque
    assert np.all(T_axis[K0 + 1:] == 0.0)
    assert np.max(omega[K0:]) < 2 / 3                          # below the rate where 10 N m is limited
    assert np.all(T[K0 + 1:] == 10.0)
    r = 0.125
    change = np.diff(omega[K0 + 1:]) + DT / I_DRIVE * r * (F_x[K0 + 2:] + F_x[K0 + 1:-1]) / 2
    assert np.max(np.abs(change)) < 1e-7
    assert np.array_equal(y[:, 4], y[:, 5])                    # the other wheel: no fault


def test_blocked_drive(rover_plant_fmu):
    """(b) A blocked drive under a 20 N m command. The lock (damping ratio
    D/(2 sqrt(K I)) = 0.82) starts with the axis rate omega0 = omega(t0); its rotation since
    t0 (the integral of the recorded omega, not the lock's state) stays below
    omega0*h_max + (T_cmd + |r F_x|max)/K*(1 + overshoot 1.1 %), h_max the peak of the
    unit-velocity response; the lock's deflection is (T_cmd - r F_x)/K at the end; the
    rate decays with exp(-D/(2I) t): after 0.1 s below 1e-4 rad/s (free decay 1.4e-5, the
    rest follows the slowly changing load), at the end below 1e-5."""
    names = ["omega[2]", "T_drive[2]", "T_drive_axis[2]", "F_c_x[2]", "drive_lock[2]"]
    t, y = run_plant(rover_plant_fmu, {"drive_fault[2]": 2, "drive_fault_time[2]": T0},
                     {"T_drive_cmd[2]": 20.0}, 1.0, names)
    omega, T, T_axis, F_x, lock = y.T
    omega0, r = omega[K0], 0.125
    assert omega0 > 0.3                          # the wheel turns when it locks
    angle = np.concatenate([[0.0], np.cumsum((omega[K0 + 1:] + omega[K0:-1]) / 2 * DT)])
    load = float(np.max(np.abs(r * F_x[K0:])))
    bound = omega0 * unit_velocity_response_peak(I_DRIVE) + (20.0 + load) / K_LOCK * 1.011
    assert np.max(np.abs(angle)) < bound, (np.max(np.abs(angle)), bound)
    # the static deflection: the lock carries the command against the ground's torque; the
    # trapezoid over the recorded 1 ms omega follows the lock's state to 5e-5 rad (its error
    # over the 136 1/s transient)
    static = (T[-1] - r * F_x[-1]) / K_LOCK
    assert lock[-1] == pytest.approx(static, rel=1e-4)
    assert abs(angle[-1] - lock[-1]) < 5e-5
    # the axis torque: the actuator's plus the lock's, which at rest balances the ground
    assert T_axis[-1] == pytest.approx(r * F_x[-1], abs=1e-3)
    assert np.all(T[K0 + 100:] == 20.0)           # at rest the actuator gives its command
    assert np.max(np.abs(omega[K0 + 100:])) < 1e-4 and abs(omega[-1]) < 1e-5


def test_scaled_drive(rover_plant_fmu):
    """(c) Scaled by 0.5: T_drive_axis = 0.5*T_drive exactly (a power of two) from t0."""
    names = ["T_drive[3]", "T_drive_axis[3]"]
    t, y = run_plant(rover_plant_fmu, {"drive_fault[3]": 3, "drive_fault_time[3]": T0,
                                       "drive_fault_factor[3]": 0.5},
                     {"T_drive_cmd[3]": 25.0}, 1.0, names)
    assert np.array_equal(y[K0 + 1:, 1], 0.5 * y[K0 + 1:, 0])
    assert np.array_equal(y[:K0, 1], y[:K0, 0])
    assert np.min(np.abs(y[K0 + 1:, 0])) > 5.0


def test_stuck_steering_at_its_angle(rover_plant_fmu):
    """(d) Stuck at its own angle under the stall torque, 24 N m: the steering, turning at
    delta_dot0 = delta_dot(t0) when it locks, stays within delta_dot0*h_max (the overdamped
    lock's unit-velocity peak) + (24 + T_res_max)/K of delta(t0), plus delta_dot0*h for the
    sub-step in which the switch falls; it settles at 24/K from the lock's set point."""
    names = ["delta[1]", "delta_dot[1]", "T_steer[1]", "T_steer_axis[1]", "steer_lock_set[1]"]
    t, y = run_plant(rover_plant_fmu, {"steer_fault[1]": 2, "steer_fault_time[1]": T0},
                     {"T_steer_cmd[1]": 24.0}, 1.0, names)
    delta, rate, T, T_axis, set_point = y.T
    rate0 = rate[K0]
    assert rate0 > 0.2                          # at the rate limit 0.24 rad/s when it locks
    bound = rate0 * (unit_velocity_response_peak(I_STEER) + SUBSTEP) + 25.0 / K_LOCK
    assert np.max(np.abs(delta[K0:] - delta[K0])) < bound
    assert abs(delta[-1] - delta[K0]) < 24.0 / K_LOCK + rate0 * SUBSTEP
    assert delta[-1] - set_point[-1] == pytest.approx(24.0 / K_LOCK, rel=1e-9)
    assert abs(set_point[-1] - delta[K0]) < rate0 * SUBSTEP
    assert np.all(T[K0 + 50:] == 24.0) and abs(rate[-1]) < 1e-12


def test_stuck_steering_at_a_given_angle(rover_plant_fmu):
    """(d) Stuck at 0.3 rad from t0 = 0.2 s, without a command: the lock's set point moves
    from delta(t0) = 0 at rate_steer_max = 0.24 rad/s, so the steering reaches it at
    t0 + 0.3/0.24 = 1.45 s; within 1e-3 rad of it by then to 0.02 s (the set point's
    final approach, tau_lock = 0.01 s, and the lock's lag, 1/104 s); it moves at the rate
    limit in between (to 1e-3 of it) and holds to 1e-5 rad from 1.5 s."""
    names = ["delta[1]", "delta_dot[1]", "T_steer[1]"]
    target, rate_max = 0.3, 0.24
    t, y = run_plant(rover_plant_fmu, {"steer_fault[1]": 4, "steer_fault_time[1]": T0,
                                       "steer_fault_angle[1]": target}, {}, 2.5, names)
    delta, rate, T = y.T
    assert delta[K0] == 0.0 and np.all(T == 0.0)
    reached = t[np.argmax(np.abs(delta - target) < 1e-3)]
    expected = T0 + abs(target - delta[K0]) / rate_max
    assert abs(reached - expected) < 0.02, (reached, expected)
    moving = (t > T0 + 0.1) & (t < expected - 0.1)
    assert np.max(np.abs(rate[moving] - rate_max)) < 1e-3 * rate_max
    assert np.max(np.abs(delta[t >= 1.5] - target)) < 1e-5
    assert abs(delta[-1] - target) < 1e-9


def test_faults_off_are_bit_identical(rover_plant_fmu):
    """(e) Fault codes 0 on every wheel and axis, with every other fault parameter away from
    its default, step bit for bit as the FMU with the fault parameters at their defaults,
    under commands on all axes (a few of them torque-limited)."""
    with FmuPlant(rover_plant_fmu, DT) as plant:
        names = list(plant.output_names)
    off = {}
    for i in range(1, 7):
        off |= {f"drive_fault[{i}]": 0, f"drive_fault_time[{i}]": 0.1 * i,
                f"drive_fault_factor[{i}]": 0.3, f"steer_fault[{i}]": 0,
                f"steer_fault_time[{i}]": 0.05 * i, f"steer_fault_factor[{i}]": 0.7,
                f"steer_fault_angle[{i}]": 0.2}
    commands = {f"T_drive_cmd[{i}]": 5.0 * i for i in range(1, 7)}
    commands |= {f"T_steer_cmd[{i}]": (-1) ** i * 4.0 * i for i in range(1, 7)}
    _, default = run_plant(rover_plant_fmu, {}, commands, 0.5, names)
    _, zeros = run_plant(rover_plant_fmu, off, commands, 0.5, names)
    assert np.array_equal(default, zeros)
    assert np.array_equal(default[:, [names.index(f"T_drive_axis[{i}]") for i in range(1, 7)]],
                          default[:, [names.index(f"T_drive[{i}]") for i in range(1, 7)]])
    assert np.array_equal(default[:, [names.index(f"T_steer_axis[{i}]") for i in range(1, 7)]],
                          default[:, [names.index(f"T_steer[{i}]") for i in range(1, 7)]])


def test_equilibrium_start_with_faults_from_zero(rover_plant_fmu):
    """The equilibrium start solves the rest state with the faults set: a blocked drive and
    stuck steerings from t = 0 give the same start as without faults (the lock states start
    at 0, the set points at delta_start), and the rover stays at rest."""
    faults = ('faults=[{wheel=1, actuator="drive", kind="blocked"}, '
              '{wheel=4, actuator="steering", kind="stuck"}, '
              '{wheel=6, actuator="steering", kind="stuck", angle=0.0}]')
    scenario = load_scenario(REPO / "scenarios" / "nominal.toml", [faults])
    nominal = load_scenario(REPO / "scenarios" / "nominal.toml")
    with_faults = start_parameters(scenario, rover_plant_fmu)
    without = start_parameters(nominal, rover_plant_fmu)
    assert with_faults == without | fault_parameters(scenario.faults)
    names = ["r_0[1]", "r_0[2]", "r_0[3]", "omega[1]", "delta[4]", "delta[6]"]
    _, y = run_plant(rover_plant_fmu, with_faults, {}, 0.5, names)
    assert np.max(np.abs(y - y[0])) < 1e-9


def test_a_fault_the_scenario_refuses_raises_scenario_error():
    with pytest.raises(ScenarioError, match=r"faults\[1\]\.kind: 'jammed': not a fault kind"):
        load_scenario(REPO / "scenarios" / "nominal.toml",
                      ['faults=[{wheel=1, actuator="drive", kind="jammed"}]'])


# --- closed loop

@pytest.mark.slow
def test_closed_loop_drive_fault_in_run_json(tmp_path, rover_plant_fmu):
    """fault_drive.toml, 2 s with compiled ICR in process and the fault moved to 1 s: the
    run completes, run.json records the fault, the right middle axis gets no torque from
    1 s while its motor reports one."""
    out = tmp_path / "run"
    result = subprocess.run(
        [str(CLI), "run", str(REPO / "scenarios" / "fault_drive.toml"), "--controller", "icr",
         "--transport", "inproc", "--stop-time", "2", "--out", str(out),
         "--set", "controller.params.compiled=true",
         "--set", 'faults=[{wheel="RM", actuator="drive", kind="no_torque", start=1.0}]'],
        capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    record = json.loads((out / "run.json").read_text())
    assert record["scenario"]["faults"] == [{"wheel": "RM", "actuator": "drive",
                                             "kind": "no_torque", "start": 1.0}]
    assert record["plant_parameters"]["drive_fault[5]"] == 1.0
    assert record["plant_parameters"]["drive_fault_time[5]"] == 1.0
    table = pq.read_table(out / "results.parquet", columns=["time", "T_drive[5]", "T_drive_axis[5]",
                                                            "T_drive[2]", "T_drive_axis[2]"])
    frame = table.to_pandas()
    after = frame["time"] > 1.0 + 1e-9
    assert (frame.loc[after, "T_drive_axis[5]"] == 0.0).all()
    assert (frame.loc[after, "T_drive[5]"].abs() > 0).any()
    assert (frame["T_drive_axis[2]"] == frame["T_drive[2]"]).all()
