"""RoverPlant.fmu with the soil contact models per wheel: TerRA (contact_model = 1,
Section 3.6) and Bekker-Wong (contact_model = 2, Section 3.5.2), alone and mixed
with the synthesis model (0), against independent references:

* at rest on TerRA, each normal force against the virgin curve k_s*d^k_exp (3.44)
  written here (analytic);
* at rest on Bekker-Wong, each sinkage against the root of scipy.integrate.quad's
  (3.35) at that wheel's load (``terramechanics_reference``);
* a straight drive on TerRA against the single-wheel rig (``SingleWheelRig.fmu``
  with contact_model = 1, already checked against its scipy reference in
  ``test_terramechanics.py``) at each wheel's load;
* the equilibrium start (``cosim.rover.equilibrium_start``) for every model and a mix; the
  scenario's ``contact_model`` field; an invalid value refused.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from cosim.core.orchestrator import start_parameters
from cosim.core.plant import FmuPlant, PlantError
from cosim.rover.equilibrium_start import StartError, equilibrium_parameters
from cosim.core.scenario import ScenarioError, load_scenario

from support import rover_plant_reference as ref
from support.rover_plant_runs import STEP, ports, run
from support import terramechanics_reference as tr

SCENARIOS = Path(__file__).parents[1] / "scenarios"
MP = ref.lumped_mass_properties()
M_TOTAL = MP.m_body + float(np.sum(MP.m_bogie))
G = 9.81
R_WHEEL = 0.125
SOIL = tr.TerraParameters()
BEKKER = tr.BekkerParameters()
MIX = (1, 1, 2, 2, 0, 0)
WHEEL_RATE = 0.24                # rad/s: 0.03 m/s rim speed, the nominal scenario's speed


def models(values) -> dict[str, float]:
    values = [values] * 6 if np.isscalar(values) else values
    return {f"contact_model[{i}]": float(v) for i, v in enumerate(values, start=1)}


SERVO_DRIVE = np.zeros(24)       # the 24 inputs: torques 0, wheel rates WHEEL_RATE, steering 0 (servos on)
SERVO_DRIVE[12:18] = WHEEL_RATE


# ---------------------------------------------------------------- equilibrium start, every model
@pytest.mark.parametrize("contact", [0, 1, 2, MIX], ids=["synthesis", "terra", "bekker", "mix"])
def test_released_at_rest_the_rover_neither_drops_nor_drifts(rover_plant_fmu, contact):
    """The start of cosim.rover.equilibrium_start at the origin of flat ground, released at rest, 2 s:
    an equilibrium start stays where it is, so the rover frame origin moves by less than
    1e-9 m (vertically and horizontally; measured <= 1.2e-16 m and 2.3e-15 m) and the
    normal forces sum to m*g within 1e-9 relative at every tick (measured <= 1.6e-13).
    cosim.rover.equilibrium_start bounds the residual forces by 1e-9 N (1e-14 m on k_s = 1e5 N/m), so
    1e-9 is far above what a right start does and far below what a wrong one does (a 1 %
    load error on k_s = 1e5 N/m is a 0.1 mm drop); every wheel stays in contact."""
    start = equilibrium_parameters(rover_plant_fmu, parameters=models(contact))
    out = run(rover_plant_fmu, start, 2000, ports("F_c_N") + ports("r_0", 3))
    normal, position = out[:, :6], out[:, 6:9]
    assert np.max(np.abs(position[:, 2] - position[0, 2])) < 1e-9
    assert np.max(np.abs(position[:, :2] - position[0, :2])) < 1e-9
    assert np.max(np.abs(normal.sum(axis=1) / (M_TOTAL * G) - 1)) < 1e-9
    assert np.all(normal > 0)


def test_rest_on_terra_is_on_the_virgin_curve_and_compacted(rover_plant_fmu):
    """At rest on TerRA each wheel's normal force is the virgin curve k_s*d^k_exp (3.44) at
    its sinkage output (1e-6 relative; the elastic layer carries F_peak exactly when
    d_peak = d_eff, (3.45)-(3.47)); the soil starts plastically compacted, d_peak = d_eff
    = d with d_nEff = 0 (1e-12 m), and after 2 s at rest the sinkage has not grown
    (1e-9 m; a start with uncompacted soil would creep along the virgin curve)."""
    start = equilibrium_parameters(rover_plant_fmu, parameters=models(1))
    record = ports("F_c_N") + ports("sinkage") + ports("sinkage_eff") + ports("sinkage_nEff") + ports("d_peak")
    out = run(rover_plant_fmu, start, 2000, record)
    normal, d, d_eff, d_nEff, d_peak = (out[:, 6 * k:6 * k + 6] for k in range(5))
    virgin = SOIL.k_s * d[0] ** SOIL.k_exp
    assert np.max(np.abs(normal[0] / virgin - 1)) < 1e-6
    assert np.max(np.abs(normal[-1] / (SOIL.k_s * d[-1] ** SOIL.k_exp) - 1)) < 1e-6
    assert np.max(np.abs(d_peak[0] - d[0])) < 1e-12 and np.max(np.abs(d_eff[0] - d[0])) < 1e-12
    assert np.max(np.abs(d_nEff)) < 1e-12
    assert np.max(np.abs(d[-1] - d[0])) < 1e-9
    assert np.all((d[0] > 0.02) & (d[0] < 0.03)), "about d* = 25.4 mm under a sixth of the rover"
    assert np.allclose(start["terra_d_peak_start[1]"], d[0, 0], rtol=0, atol=1e-12)


def test_rest_on_bekker_wong_matches_the_quadrature_of_3_35(rover_plant_fmu):
    """At rest on Bekker-Wong there is no shear (the rolling factor and the slip are 0), so
    the first row of (3.35) carries the load: each wheel's sinkage is within 1e-3 relative
    of the root of scipy.integrate.quad's F_z(d) = F_N at that wheel's load (measured
    3.2e-7, the 16-point Gauss-Legendre rule), and the loads add up to m*g (1e-9)."""
    start = equilibrium_parameters(rover_plant_fmu, parameters=models(2))
    with FmuPlant(rover_plant_fmu, STEP, start) as plant:
        normal, d = plant.get(ports("F_c_N")), plant.get(ports("sinkage"))
    assert normal.sum() == pytest.approx(M_TOTAL * G, rel=1e-9)
    for load, sinkage in zip(normal, d):
        expected = brentq(lambda d0: tr.bekker_forces(BEKKER, R_WHEEL, d0, 0.0, shear=False)[0] - load,
                          1e-4, 0.1, xtol=1e-12)
        assert sinkage == pytest.approx(expected, rel=1e-3)


def test_mixed_start_has_each_model_at_its_sinkage(rover_plant_fmu):
    """{1, 1, 2, 2, 0, 0}: the TerRA wheels on their virgin curve (1e-6), the Bekker-Wong
    wheels at quad's sinkage (1e-3), the synthesis wheels at F_N/k_s (1e-9); only the
    TerRA wheels get a compacted start."""
    start = equilibrium_parameters(rover_plant_fmu, parameters=models(MIX))
    with FmuPlant(rover_plant_fmu, STEP, start) as plant:
        normal, d = plant.get(ports("F_c_N")), plant.get(ports("sinkage"))
    assert np.allclose(normal[:2], SOIL.k_s * d[:2] ** SOIL.k_exp, rtol=1e-6, atol=0)
    for load, sinkage in zip(normal[2:4], d[2:4]):
        expected = brentq(lambda d0: tr.bekker_forces(BEKKER, R_WHEEL, d0, 0.0, shear=False)[0] - load,
                          1e-4, 0.1, xtol=1e-12)
        assert sinkage == pytest.approx(expected, rel=1e-3)
    assert np.allclose(normal[4:], 1e5 * d[4:], rtol=1e-9, atol=0)
    assert [start[f"terra_d_peak_start[{i}]"] > 0 for i in range(1, 7)] == [True, True] + [False] * 4


# ---------------------------------------------------------------- straight drive on TerRA against the rig
@pytest.fixture(scope="module")
def terra_drive(rover_plant_fmu):
    """The rover on flat TerRA soil, released at rest, all wheel servos at WHEEL_RATE from
    t = 0, steering servos at 0, 30 s (the nominal scenario's sub-step of 0.5 ms)."""
    start = equilibrium_parameters(rover_plant_fmu, parameters=models(1))
    parameters = start | {"drive_mode": 1, "steer_mode": 1, "cosim.substep": 5e-4}
    record = ports("slip_velocity") + ports("omega") + ports("F_c_N") + ports("F_c_x") + ports("r_0", 3)
    out = run(rover_plant_fmu, parameters, 30_000, record, lambda tick: SERVO_DRIVE)
    return {"slip": out[:, :6] / (out[:, 6:12] * R_WHEEL + 1e-300), "F_N": out[:, 12:18],
            "F_x": out[:, 18:24], "r_0": out[:, 24:27]}


def rig_slip(rig_fmu, m_load: float, n_ticks: int) -> np.ndarray:
    """SingleWheelRig on flat TerRA soil under m_load, started at rest compacted (the rim at
    the static sinkage of the virgin curve, d_peak catching up within T_peak at unchanged
    force), its servo at WHEEL_RATE from t = 0, no resisting force; slip per tick."""
    static = (m_load * G / SOIL.k_s) ** (1 / SOIL.k_exp)
    values = {"contact_model": 1, "m_load": m_load, "h_drop": -static, "drive_mode": 1,
              "x_kink1": 1e3, "x_kink2": 2e3}
    with FmuPlant(rig_fmu, STEP, values) as rig:
        slip = np.empty(n_ticks + 1)
        slip[0] = 0.0
        for tick in range(n_ticks):
            rig.set_inputs([0.0, WHEEL_RATE, 0.0])
            rig.step(tick)
            v_sl, omega = rig.get(["v_sl", "omega"])
            slip[tick + 1] = v_sl / (omega * R_WHEEL)
    return slip


@pytest.mark.slow
def test_straight_drive_on_terra_reaches_a_steady_slip_and_moves_forward(terra_drive):
    """The rover drives straight (lateral and yaw drift below 1e-6), covers at least 0.7 m
    in 30 s (0.03 m/s rim speed at about 13 % slip: 0.78 m) and its slip settles: the
    change from 20 s to 30 s is below 0.2 %-points and below that from 5 s to 15 s
    (measured 0.10 and 0.53-0.59 %-points, slip 13.2 %, 0.78 m; a decaying tail, the T_xm/t tail of (3.61), (3.62) that the rig tests also show)."""
    slip, r_0 = 100 * terra_drive["slip"], terra_drive["r_0"]
    assert r_0[-1, 0] - r_0[0, 0] > 0.7
    assert abs(r_0[-1, 1] - r_0[0, 1]) < 1e-6
    late = np.abs(slip[30_000] - slip[20_000])
    early = np.abs(slip[15_000] - slip[5_000])
    assert np.all(late < 0.2) and np.all(late < early), (late, early)
    assert np.all((slip[30_000] > 5) & (slip[30_000] < 30))


@pytest.mark.slow
def test_straight_drive_slip_equals_the_single_wheel_rig_at_each_wheels_load(terra_drive, single_wheel_rig_fmu):
    """Each wheel's slip at 10 s and 30 s against SingleWheelRig (TerRA, the same soil set)
    carrying that wheel's static load (F_N at rest / g), the same wheel rate, no
    resisting force. Tolerance 0.5 %-points, from the two ways the rover wheel differs
    from the rig wheel: (i) it is not free of longitudinal force: the chassis makes
    the six F_x add up to 0 while the loads differ (front and middle 160 N, rear 170 N),
    leaving |F_x| <= 0.6 N per wheel, and the rig's slip changes by about 0.55 %-points
    per N of resisting force (measured with F_resist = F_x of the rover): up to 0.33
    %-points; (ii) d* (3.52) uses the rover's m_total/6 for every wheel, the rig its
    own load (0.3 mm apart), which moves the outward rate (3.53). Measured: 0.004-0.015
    %-points (the effects of (i) and (ii) mostly cancel: the traction (3.63) grows with
    the load like the normal force)."""
    loads = terra_drive["F_N"][0] / G
    assert np.ptp(loads) > 0.5, "the wheels carry different loads"
    rover = 100 * terra_drive["slip"]
    for i in sorted(set(range(6)), key=lambda k: loads[k])[::2]:   # one wheel of each load
        rig = 100 * rig_slip(single_wheel_rig_fmu, float(loads[i]), 30_000)
        for tick in (10_000, 30_000):
            assert abs(rover[tick, i] - rig[tick]) < 0.5, (i, tick, rover[tick, i], rig[tick])


# ---------------------------------------------------------------- mixed models, invalid values, scenario
def test_mixed_models_drive(rover_plant_fmu):
    """{1, 1, 2, 2, 0, 0} with the servos for 5 s: every output finite (FmuPlant checks),
    the rover moves forward (> 0.1 m), every wheel in contact; the TerRA states of the
    non-TerRA wheels stay at 0, and the synthesis wheels report sinkage_eff = sinkage and
    sinkage_nEff = 0 exactly."""
    start = equilibrium_parameters(rover_plant_fmu, parameters=models(MIX))
    parameters = start | {"drive_mode": 1, "steer_mode": 1, "cosim.substep": 5e-4}
    record = (ports("r_0", 3) + ports("F_c_N") + ports("sinkage") + ports("sinkage_eff")
              + ports("sinkage_nEff") + ports("d_peak") + ports("j_m") + ports("s_res"))
    out = run(rover_plant_fmu, parameters, 5000, record, lambda tick: SERVO_DRIVE)
    assert out[-1, 0] - out[0, 0] > 0.1
    normal, d, d_eff, d_nEff = (out[:, 3 + 6 * k:9 + 6 * k] for k in range(4))
    d_peak, j_m, s_res = (out[:, 27 + 6 * k:33 + 6 * k] for k in range(3))
    assert np.all(normal > 0)
    assert np.all(d_peak[:, 2:] == 0) and np.all(j_m[:, 2:] == 0) and np.all(s_res[:, 2:] == 0)
    assert np.all(j_m[-1, :2] > 0), "the TerRA wheels shear the soil"
    assert np.array_equal(d_eff[:, 2:], d[:, 2:]) and np.all(d_nEff[:, 2:] == 0)


@pytest.mark.parametrize("value", [4, -1, 2.5])
def test_a_contact_model_other_than_0_to_3_is_refused(rover_plant_fmu, value):
    """The FMU refuses it at initialization, naming parameter and value; the equilibrium
    start names it ..."""
    with pytest.raises(PlantError, match=rf"contact_model\[4\] = {value:g}: "):
        FmuPlant(rover_plant_fmu, STEP, models((1, 1, 1, value, 1, 1)))
    with pytest.raises(StartError, match=rf"contact_model\[4\] = {value:g}: not a contact model"):
        equilibrium_parameters(rover_plant_fmu, parameters=models((1, 1, 1, value, 1, 1)))


def test_the_scenario_sets_the_contact_model_per_wheel(tmp_path, rover_plant_fmu):
    """... and so does the scenario, with file, field and value; a scalar applies to all
    wheels, a list of six per wheel; the orchestrator's start parameters carry the
    models and the compacted TerRA start."""
    nominal = SCENARIOS / "nominal.toml"
    terra = load_scenario(SCENARIOS / "nominal_terra.toml")
    assert {terra.plant.parameters[f"contact_model[{i}]"] for i in range(1, 7)} == {1.0}
    mixed = load_scenario(nominal, ["plant.parameters.contact_model=[1, 1, 2, 2, 0, 0]"])
    assert [mixed.plant.parameters[f"contact_model[{i}]"] for i in range(1, 7)] == list(map(float, MIX))
    parameters = start_parameters(mixed, rover_plant_fmu)
    assert parameters["contact_model[3]"] == 2.0
    assert parameters["terra_d_peak_start[1]"] > 0.02 and parameters["terra_d_peak_start[3]"] == 0.0
    for override, field, shown in (("4", "contact_model", "4"), ("[1, 1, 4, 1, 1, 1]", "contact_model", "[1, 1, 4, 1, 1, 1]"),
                                   ("[1, 1]", "contact_model", "[1, 1]")):
        with pytest.raises(ScenarioError) as err:
            load_scenario(nominal, [f"plant.parameters.contact_model={override}"])
        assert f"{nominal}: plant.parameters.{field}: {shown}: " in str(err.value)
    path = tmp_path / "s.toml"
    path.write_text(nominal.read_text().replace('[plant.parameters]\n', '[plant.parameters]\n"contact_model[2]" = 7\n'))
    with pytest.raises(ScenarioError, match=r"s.toml: plant.parameters.contact_model\[2\]: 7: 7 is not a contact model"):
        load_scenario(path)
