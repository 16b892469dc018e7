"""SingleWheelRig.fmu against FMI validation, static equilibrium and a scipy reference."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from cosim.core.plant import FmuPlant
from cosim.rover.single_wheel_rig import RIG_PARAMETERS

from support import single_wheel_rig_reference as ref

STATES = ["x", "z", "vx", "vz", "omega", "xi"]
STEP = 1e-3  # s, communication step


def run_fmu(fmu, parameters: dict, n_ticks: int, inputs) -> np.ndarray:
    """States at ticks 0..n_ticks, inputs ``(T_cmd, omega_cmd, F_resist)`` per tick."""
    with FmuPlant(fmu, STEP, parameters) as plant:
        assert plant.input_names == ("T_cmd", "omega_cmd", "F_resist")
        states = np.empty((n_ticks + 1, len(STATES)))
        states[0] = plant.get(STATES)
        for tick in range(n_ticks):
            plant.set_inputs(inputs(tick))
            plant.step(tick)
            states[tick + 1] = plant.get(STATES)
    return states


def reference_start(p: ref.RigParameters, x_start: float = 0.0) -> np.ndarray:
    return np.array([x_start, ref.equilibrium_height(p, x_start), 0, 0, 0, 0])


def test_passes_fmpy_validation(single_wheel_rig_fmu):
    assert validate_fmu(str(single_wheel_rig_fmu)) == []


def test_simulate_fmu_holds_static_equilibrium(single_wheel_rig_fmu):
    """fmpy's own driver runs the FMU; on flat ground at rest F_N = m g (to 1e-9 rel.)."""
    result = simulate_fmu(str(single_wheel_rig_fmu), stop_time=2.0, step_size=STEP,
                          output=["z", "vz", "F_N", "sinkage"])
    p = ref.RigParameters()
    assert np.allclose(result["F_N"], p.m_load * p.g, rtol=1e-9)
    assert np.max(np.abs(result["z"] - ref.equilibrium_height(p))) < 1e-12
    assert np.allclose(result["sinkage"], p.m_load * p.g / p.k_s, rtol=1e-9)


def test_dependent_start_height_follows_load_and_start_position(single_wheel_rig_fmu):
    """z_start depends on m_load, x_start and the terrain: set before init, it follows."""
    values = {"m_load": 20.0, "x_start": 0.45, "x_kink1": 0.40, "alpha_1": np.deg2rad(8.0)}
    p = ref.RigParameters.from_fmu_parameters(values)
    with FmuPlant(single_wheel_rig_fmu, STEP, values) as plant:
        z0, z_start = plant.get(["z", "z_start"])
    # 1e-12 m: the two log-cosh formulations differ by round-off only
    assert z0 == pytest.approx(ref.equilibrium_height(p, 0.45), abs=1e-12)
    assert z_start == z0


def test_rate_servo_over_both_kinks_matches_reference(single_wheel_rig_fmu):
    """The rig run (servo 0.5 rad/s from 2 s, 10 N, kinks 8/20 deg) for 20 s.

    Issue bar: max state error <= 1e-6 (SI units) at 1 ms communication steps.
    """
    values = dict(RIG_PARAMETERS)
    p = ref.RigParameters.from_fmu_parameters(values)
    n_ticks = 20_000
    inputs = lambda k: (0.0, 0.5 if k >= 2000 else 0.0, 10.0)
    fmu_states = run_fmu(single_wheel_rig_fmu, values, n_ticks, inputs)
    ref_states = ref.simulate(p, reference_start(p), n_ticks, STEP, inputs)
    assert fmu_states[-1, 0] > 0.55, "the run must reach the second kink"
    errors = np.max(np.abs(fmu_states - ref_states), axis=0)
    assert np.all(errors <= 1e-6), dict(zip(STATES, errors))


def test_torque_input_with_limit_on_a_slope_matches_reference(single_wheel_rig_fmu):
    """Torque mode from a start on the 8 deg slope; the 40 N m step is limited to 30 N m."""
    values = {"drive_mode": 0.0, "x_kink1": -1.0, "alpha_1": np.deg2rad(8.0), "x_start": 0.2}
    p = ref.RigParameters.from_fmu_parameters(values)
    schedule = [(0, 0.0), (1000, 5.0), (3000, -3.0), (4000, 40.0)]  # (tick, N m)
    inputs = lambda k: ([T for k0, T in schedule if k >= k0][-1], 0.0, 2.0)
    fmu_states = run_fmu(single_wheel_rig_fmu, values, 6000, inputs)
    ref_states = ref.simulate(p, reference_start(p, 0.2), 6000, STEP, inputs)
    errors = np.max(np.abs(fmu_states - ref_states), axis=0)
    assert np.all(errors <= 1e-6), dict(zip(STATES, errors))
    assert ref.drive_torque(p, ref_states[-1], 40.0, 0.0) == 30.0


def test_rk4_error_falls_with_the_fourth_power_of_the_substep(single_wheel_rig_fmu):
    """Convergence order of the runtime's RK4 on a smooth run (torque 5 N m, no limit hit).

    With y_h the states for sub-step h, |y_h - y_h/2| / |y_h/2 - y_h/4| -> 2**4 = 16
    for a fourth-order method; accepted 12..20. (The servo run is not smooth: the
    torque limit puts kinks into the right-hand side.)
    """
    inputs = lambda k: (5.0, 0.0, 2.0)
    runs = [run_fmu(single_wheel_rig_fmu, {"drive_mode": 0.0, "cosim.substep": h}, 1000, inputs)
            for h in (1e-3, 5e-4, 2.5e-4)]
    coarse = np.max(np.abs(runs[0] - runs[1]), axis=0)
    fine = np.max(np.abs(runs[1] - runs[2]), axis=0)
    vx, omega = STATES.index("vx"), STATES.index("omega")
    for i in (vx, omega):
        assert 12 < coarse[i] / fine[i] < 20, (STATES[i], coarse[i], fine[i])
