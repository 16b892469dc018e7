"""TerRA (Section 3.6) and Bekker-Wong (Section 3.5.2) in SingleWheelRig.fmu.

TerRA: the FMU against the independent scipy reference of
``terramechanics_reference`` (DOP853), then one test per model requirement of
Section 3.6.1 on the Section 3.6.3 rig run, each with its numeric criterion.
Bekker-Wong: drawbar pull and normal force at prescribed slip and sinkage,
and the static sinkage under a load, against scipy.integrate.quad of (3.35).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from cosim.core.plant import FmuPlant
from cosim.rover.single_wheel_rig import RigRun, plot_rig, rig_parameters, run_rig, slip_ratio

from support import single_wheel_rig_reference as rig
from support import terramechanics_reference as tr

STEP = 1e-3                     # s, communication step
TERRA = rig_parameters(1)       # the Section 3.6.3 rig on TerRA soil (kinks at 0.32 m and 0.86 m)
BEKKER = rig_parameters(2)
SOIL = tr.TerraParameters()
D_STAR = (16.67 * 9.81 / SOIL.k_s) ** (1 / SOIL.k_exp)   # m, minimum sinkage (3.52), 25.4 mm
SIGNALS = ("x", "vx", "omega", "v_sl", "sinkage", "sinkage_eff", "sinkage_nEff", "beta",
           "d_peak", "wheel.terra_layer", "tangential_speed", "F_N", "penetration", "wheel.terra_F_tr",
           "wheel.terra_F_res")


def rig_inputs(omega_cmd: float = 0.5, F_resist: float = 10.0, t_drive: float = 2.0):
    """The rig's inputs (T_cmd, omega_cmd, F_resist) per tick: rate command from t_drive on."""
    tick = int(round(t_drive / STEP))
    return lambda k: (0.0, omega_cmd if k >= tick else 0.0, F_resist)


def run_fmu(fmu, values: dict, seconds: float, inputs=rig_inputs(), names=SIGNALS) -> dict:
    """The named variables at ticks 0..n (one row per 1 ms), as arrays."""
    n = int(round(seconds / STEP))
    with FmuPlant(fmu, STEP, values) as plant:
        rows = np.empty((n + 1, len(names)))
        rows[0] = plant.get(names)
        for k in range(n):
            plant.set_inputs(inputs(k))
            plant.step(k)
            rows[k + 1] = plant.get(names)
    result = {name: rows[:, i] for i, name in enumerate(names)}
    result["time"] = np.arange(n + 1) * STEP
    return result


def slip(run: dict) -> np.ndarray:
    """Slip v_sl/(omega*r) in %, 0 while the rim is (nearly) at rest."""
    rim = run["omega"] * 0.125
    moving = np.abs(rim) > 1e-3
    return 100 * np.where(moving, run["v_sl"] / np.where(moving, rim, 1.0), 0.0)


def at(run: dict, t: float, name: str) -> float:
    return float(run[name][int(round(t / STEP))])


@pytest.fixture(scope="module")
def figure_39(single_wheel_rig_fmu):
    """The Section 3.6.3 run on TerRA: drop, 0.5 rad/s from 2 s, 10 N, kinks to 8 and 20 deg, 30 s."""
    return run_fmu(single_wheel_rig_fmu, TERRA, 30.0)


# --------------------------------------------------------------------- TerRA: reference

@pytest.mark.slow
def test_terra_matches_the_scipy_reference(single_wheel_rig_fmu):
    """FMU (RK4, 0.25 ms sub-steps) against DOP853 (rtol 1e-11) on the 30 s Section 3.6.3 run.

    Criteria (SI units): every state within 2e-4 over the run; from 0.5 s on (after
    the drop) positions and sinkages within 2e-5 m. The max-case of RK4 here is the
    drop (the hysteresis switches on the virgin curve); measured 1e-4 (d_peak at the
    impact), 9e-5 m/s (vx), after the drop <= 7e-6 m.
    """
    p = rig.RigParameters.from_fmu_parameters(TERRA)
    n = 30_000
    inputs = rig_inputs()
    fmu = run_fmu(single_wheel_rig_fmu, TERRA, n * STEP, inputs, names=tr.STATES)
    fmu_states = np.column_stack([fmu[s] for s in tr.STATES])
    start = tr.start_state(p, h_drop=0.05)
    assert np.array_equal(fmu_states[0], start)
    reference = tr.simulate(p, SOIL, start, n, STEP, inputs, rtol=1e-11, atol=1e-13)
    errors = np.abs(fmu_states - reference)
    worst = dict(zip(tr.STATES, errors.max(axis=0)))
    assert all(e <= 2e-4 for e in worst.values()), worst
    after_drop = errors[500:]
    for i, name in enumerate(tr.STATES):
        if name in ("x", "z", "d_nEff", "d_peak", "j_m"):
            assert after_drop[:, i].max() <= 2e-5, (name, after_drop[:, i].max())


@pytest.mark.slow
def test_terra_rk4_converges_on_the_reference_and_runs_at_1_ms(single_wheel_rig_fmu):
    """Halving the RK4 sub-step twice (0.5 ms -> 0.125 ms) shrinks the error against DOP853 at
    least 4 times (x, vx, d_nEff over 12 s); at the dissertation's 1 ms step the run stays
    within 1e-3 of the reference (stable, same behaviour)."""
    p = rig.RigParameters.from_fmu_parameters(TERRA)
    n = 12_000
    reference = tr.simulate(p, SOIL, tr.start_state(p, h_drop=0.05), n, STEP, rig_inputs(),
                            rtol=1e-11, atol=1e-13)
    names = ("x", "vx", "d_nEff")
    columns = [tr.STATES.index(s) for s in names]
    errors = {}
    for substep in (1e-3, 5e-4, 1.25e-4):
        run = run_fmu(single_wheel_rig_fmu, {**TERRA, "cosim.substep": substep}, n * STEP, names=names)
        errors[substep] = np.array([np.abs(run[s] - reference[:, c]).max() for s, c in zip(names, columns)])
    assert np.all(errors[5e-4] / errors[1.25e-4] >= 4), errors
    assert np.all(errors[1e-3] <= 1e-3), errors[1e-3]


@pytest.mark.slow
def test_terra_fmu_and_reference_make_the_same_rk4_steps(single_wheel_rig_fmu):
    """The same fixed RK4 (1 ms, one step per tick) in numpy and in the FMU agree to 1e-9:
    the Modelica and the reference equations are the same, to round-off, over 12 s."""
    p = rig.RigParameters.from_fmu_parameters(TERRA)
    n = 12_000
    fmu = run_fmu(single_wheel_rig_fmu, {**TERRA, "cosim.substep": 1e-3}, n * STEP, names=tr.STATES)
    ours = tr.rk4(p, SOIL, tr.start_state(p, h_drop=0.05), n, STEP, rig_inputs(), substeps=1)
    errors = np.abs(np.column_stack([fmu[s] for s in tr.STATES]) - ours).max(axis=0)
    assert np.all(errors <= 1e-9), dict(zip(tr.STATES, errors))


# ------------------------------------------------------- TerRA: Section 3.6.1 requirements

def test_plastic_sinkage_stays_while_the_wheel_stands(single_wheel_rig_fmu):
    """Plastic sinkage: dropped from 50 mm and left standing (no drive, 10 N) for 60 s.

    Criteria: the plastic sinkage d_pl = d_peak - Delta_el (3.46) is at least 1.3 d*
    (the drop compacted the soil beyond the static sinkage d* = 25.4 mm); from 10 s to
    60 s (the resistance PI law has settled the 10 N) d_peak and the sinkage change by
    less than 1e-9 m. Measured: d_pl = 37.4 mm, changes below 1e-12 m.
    """
    run = run_fmu(single_wheel_rig_fmu, TERRA, 60.0, rig_inputs(omega_cmd=0.0))
    plastic = run["d_peak"] - run["wheel.terra_layer"]
    assert plastic[10_000] >= 1.3 * D_STAR, (plastic[10_000], D_STAR)
    assert np.ptp(run["d_peak"][10_000:]) < 1e-9
    assert np.ptp(run["sinkage"][10_000:]) < 1e-9


@pytest.mark.slow
def test_slip_sinkage_grows_with_slip(single_wheel_rig_fmu):
    """Slip-sinkage: on level ground a larger pull (5, 20, 40 N) needs more slip, and more
    slip digs deeper.

    Criteria at 40 s: slip and non-effective sinkage strictly increase with the pull, and
    the non-effective sinkage at the largest slip is at least 4 times that at the smallest
    (measured slip 12.8 / 22.6 / 41.5 %, d_nEff 0.63 / 1.98 / 5.32 mm).
    """
    level = {**TERRA, "x_kink1": 1e3, "x_kink2": 2e3}
    slips, slip_sinkage = [], []
    for pull in (5.0, 20.0, 40.0):
        run = run_fmu(single_wheel_rig_fmu, level, 40.0, rig_inputs(F_resist=pull),
                      names=("omega", "v_sl", "sinkage_nEff"))
        slips.append(slip(run)[-1])
        slip_sinkage.append(run["sinkage_nEff"][-1])
    assert np.all(np.diff(slips) > 0) and np.all(np.diff(slip_sinkage) > 0), (slips, slip_sinkage)
    assert slip_sinkage[-1] >= 4 * slip_sinkage[0], slip_sinkage


def test_a_stalled_wheel_sinks_at_the_slip_sinkage_rate(figure_39):
    """Slip-sinkage (3.51) on the stalled wheel (Section 3.6.3 run, 25-29 s, v ~ 0, so no
    outward rate): d(d_nEff)/dt = k_sls,max*(1 - d/k_sls,0)*|v_sl| within 2 %."""
    t = figure_39["time"]
    window = (t >= 25) & (t <= 29)
    rate = np.gradient(figure_39["sinkage_nEff"], STEP)[window]
    d = figure_39["sinkage"][window]
    expected = SOIL.k_sls_max * (1 - d / SOIL.k_sls_0) * np.abs(figure_39["v_sl"][window])
    assert np.max(np.abs(rate / expected - 1)) <= 0.02


def test_a_moving_wheel_sheds_excess_sinkage(figure_39):
    """Dynamic sinkage: once the wheel moves (from about 2.6 s) it drives out of its dip.

    Criteria: the effective sinkage's excess over d* at 8 s is at most half that at 2 s
    (measured 38.2 -> 29.6 mm, excess 12.8 -> 4.2 mm); the slip-sinkage built up while
    the wheel spun in place (2-3 s) is shed to a tenth by 4 s (measured 1.8 -> 0.03 mm).
    """
    excess = lambda t: at(figure_39, t, "sinkage_eff") - D_STAR
    assert excess(8.0) <= 0.5 * excess(2.0), (excess(2.0), excess(8.0))
    t = figure_39["time"]
    spun = figure_39["sinkage_nEff"][(t >= 2) & (t <= 3)].max()
    assert spun >= 1e-3, spun                    # it did build up
    assert at(figure_39, 4.0, "sinkage_nEff") <= 0.1 * spun


def test_the_drop_holds_the_wheel_until_its_traction_surplus_reaches_3_64(figure_39):
    """Slip and traction force, resistance: after the drop the wheel spins at high slip before
    the built-up traction overcomes the resistance of its deep rut (Figure 3.9 at 2-3 s).

    Criteria from the model's laws, not from the run: the rut holds the wheel while the
    traction surplus F_tr - F_resist is below the passive earth pressure (3.64),
    F_res,max = b_res rho g d^2 K^2 / 2 (c = 0, K = tan(pi/4 + phi/2), d the total sinkage,
    computed here): up to the first tick t_b where the surplus reaches it the resistance
    (3.65), (3.66) is below its limit and follows the surplus, so the carriage only creeps;
    from t_b on the resistance reaches its limit (1e-9), the wheel breaks away and its speed
    at least doubles within 0.2 s. By 3 s it rolls at below 20 % slip: the steady analysis of the
    rig's soil gives 16 % on level ground (SingleWheelRig.mo, Section 3.6.3 parameters).
    Measured: t_b = 2.50 s, creep 9-14 mm/s before, 57 mm/s at 2.7 s, 12.3 % at 3 s."""
    t = figure_39["time"]
    K = np.tan(np.pi / 4 + np.radians(28.0) / 2)
    passive = 0.5 * 1500.0 * 9.81 * figure_39["penetration"] ** 2 * K ** 2
    surplus = figure_39["wheel.terra_F_tr"] - 10.0
    driving = t >= 2.0
    t_b = t[driving][np.argmax(surplus[driving] >= passive[driving])]
    assert 2.0 < t_b < 3.0
    held = driving & (t < t_b)
    assert np.all(np.abs(figure_39["wheel.terra_F_res"][held]) < passive[held])
    after = (t >= t_b) & (t < t_b + 0.2)
    assert np.max(figure_39["wheel.terra_F_res"][after] / passive[after]) > 1 - 1e-9, "saturated"
    assert at(figure_39, t_b + 0.2, "tangential_speed") > 2 * at(figure_39, t_b, "tangential_speed")
    assert slip(figure_39)[3000] < 20


@pytest.mark.parametrize("slope_deg", [0, 8])
def test_slip_and_sinkage_converge(single_wheel_rig_fmu, slope_deg):
    """Convergence on 0 deg and on 8 deg (the wheel meets the 8 deg kink at about 9 s), 80 s.

    Criteria: the changes of slip and total sinkage over 60-80 s are at most 0.2 %-points
    and 0.05 mm, and at most 0.6 times those over 40-60 s (a decaying transient, not a
    drift). Measured on 0 deg: 0.05 %-points, 0.005 mm (ratio 0.55); on 8 deg: 0.12,
    0.023 mm (0.50). The slow tail comes from (3.61), (3.62): j_m grows without bound
    and x_m lags its ramp by T_xm*v, which fades like 1/t.
    """
    values = {**TERRA, "x_kink2": 1e3} if slope_deg else {**TERRA, "x_kink1": 1e3, "x_kink2": 2e3}
    run = run_fmu(single_wheel_rig_fmu, values, 80.0, names=("omega", "v_sl", "sinkage", "beta"))
    assert abs(np.rad2deg(run["beta"][-1]) - slope_deg) < 1e-6
    s, d = slip(run), run["sinkage"]
    for signal, limit in ((s, 0.2), (1e3 * d, 0.05)):
        late = abs(signal[80_000] - signal[60_000])
        early = abs(signal[60_000] - signal[40_000])
        assert late <= limit and late <= 0.6 * early, (late, early)


def test_on_20_deg_slip_reaches_100_percent_and_the_wheel_stops(figure_39):
    """Embedding: the 20 deg kink (met at about 22 s) needs more traction than the soil gives;
    slip-sinkage raises the resistance until the wheel stalls.

    Criteria: from 25 s on slip >= 99 % and |v_t| <= 2 mm/s, at 30 s |v_t| <= 1 mm/s; the
    wheel gets less than 2 cm past the kink; the sinkage grows during the stall. Measured:
    slip >= 99.998 %, |v_t| <= 6e-5 m/s, x = 0.868 m (kink at 0.86 m), sinkage 44 -> 60 mm.
    """
    t = figure_39["time"]
    stalled = t >= 25
    assert slip(figure_39)[stalled].min() >= 99
    assert np.abs(figure_39["tangential_speed"][stalled]).max() <= 2e-3
    assert abs(figure_39["tangential_speed"][-1]) <= 1e-3
    assert figure_39["x"][-1] < TERRA["x_kink2"] + 0.02
    assert np.all(np.diff(figure_39["sinkage"][stalled]) > 0)


def test_no_drift_under_constant_conditions(single_wheel_rig_fmu):
    """Convergence (standing): dropped, held by the resistance PI law (3.65) against the
    10 N for 60 s. Criteria: from 10 s to 60 s the position moves less than 1e-9 m and the
    normal force stays at m*g within 1e-9 relative. Measured 4e-13 m, 1e-12."""
    run = run_fmu(single_wheel_rig_fmu, TERRA, 60.0, rig_inputs(omega_cmd=0.0), names=("x", "F_N"))
    assert np.ptp(run["x"][10_000:]) < 1e-9
    assert np.allclose(run["F_N"][10_000:], 16.67 * 9.81, rtol=1e-9)


# ------------------------------------------------------------------------- Bekker-Wong

BW = tr.BekkerParameters()
R_WHEEL = 0.125


@pytest.mark.parametrize("d0", [0.015, 0.025, 0.04])
def test_bekker_wong_drawbar_pull_versus_slip_matches_quad(single_wheel_rig_fmu, d0):
    """(3.35) through the FMU: the wheel set at sinkage d0, rim speed 1 m/s and the slip i
    (v = (1 - i) m/s); F_x and F_N at t = 0 against scipy.integrate.quad of (3.35) with
    (3.32)-(3.34), (3.36), (3.40). Criterion: 1e-3 relative (measured <= 1e-5)."""
    for i_slip in (0.0, 0.1, 0.3, 0.5, 0.7, 0.8):
        values = {**BEKKER, "h_drop": -d0, "omega_start": 1.0 / R_WHEEL, "vx_start": 1.0 - i_slip}
        with FmuPlant(single_wheel_rig_fmu, STEP, values) as plant:
            F_N, F_x, d = plant.get(["F_N", "F_x", "sinkage"])
        assert d == pytest.approx(d0, rel=1e-12)
        F_z_ref, F_x_ref = tr.bekker_forces(BW, R_WHEEL, d0, i_slip)
        assert F_x == pytest.approx(F_x_ref, rel=1e-3), (i_slip, F_x, F_x_ref)
        assert F_N == pytest.approx(F_z_ref, rel=1e-3), (i_slip, F_N, F_z_ref)


@pytest.mark.parametrize("m_load", [8.0, 16.67, 30.0])
def test_bekker_wong_sinkage_versus_load_matches_quad(single_wheel_rig_fmu, m_load):
    """The wheel released at rest on the ground finds its sinkage by its own vertical dynamics
    (3 s); at rest there is no shear (tau = 0), so the first row of (3.35) equals the load.
    Criterion: sinkage within 1e-3 relative of the root of quad's F_z(d0) = m*g."""
    values = {**BEKKER, "m_load": m_load, "h_drop": 0.0}
    run = run_fmu(single_wheel_rig_fmu, values, 3.0, rig_inputs(omega_cmd=0.0, F_resist=0.0),
                  names=("sinkage", "F_N", "x"))
    p = tr.BekkerParameters()
    load = m_load * 9.81
    no_shear = lambda d0: tr.bekker_forces(p, R_WHEEL, d0, 0.0, shear=False)[0] - load
    expected = brentq(no_shear, 1e-4, 0.1, xtol=1e-12)
    assert run["sinkage"][-1] == pytest.approx(expected, rel=1e-3)
    assert run["F_N"][-1] == pytest.approx(load, rel=1e-6)
    assert abs(run["x"][-1]) < 1e-12


@pytest.mark.slow
def test_bekker_wong_rig_run_matches_the_scipy_reference(single_wheel_rig_fmu):
    """The Bekker-Wong rig (drop, 0.5 rad/s from 2 s, 10 N) for 5 s against DOP853 with numpy's
    Gauss-Legendre nodes. Criterion: every state within 1e-4 (SI); measured 1.2e-5 (vz)."""
    p = rig.RigParameters.from_fmu_parameters(BEKKER)
    n = 5000
    fmu = run_fmu(single_wheel_rig_fmu, BEKKER, n * STEP, names=tr.STATES[:6])
    reference = tr.simulate(p, BW, tr.start_state(p, h_drop=0.05), n, STEP, rig_inputs(),
                            rtol=1e-11, atol=1e-13)
    errors = np.abs(np.column_stack([fmu[s] for s in tr.STATES[:6]]) - reference[:, :6]).max(axis=0)
    assert np.all(errors <= 1e-4), dict(zip(tr.STATES, errors))


# ------------------------------------------------------------------------ the rig job

def test_rig_run_and_figure_with_terra(single_wheel_rig_fmu, tmp_path):
    """run_rig with contact_model 1 selects the soil rig (kinks at 0.32 m and 0.86 m) and the
    plot has the Figure 3.9 panels (slip, effective and non-effective sinkage)."""
    frame = run_rig(single_wheel_rig_fmu, RigRun(duration=3.0), parameters={"contact_model": 1})
    assert frame.attrs["contact_model"] == 1
    assert {"sinkage_eff", "sinkage_nEff"} <= set(frame.columns)
    assert frame["sinkage_nEff"].max() > 0
    assert np.allclose(frame["sinkage_eff"] + frame["sinkage_nEff"], frame["sinkage"], atol=1e-15)
    assert slip_ratio(frame).max() > 0.7
    path = plot_rig(frame, tmp_path / "rig.png")
    assert path.stat().st_size > 10_000
    synthesis = run_rig(single_wheel_rig_fmu, RigRun(duration=0.5))
    assert synthesis.attrs["contact_model"] == 0
    assert np.all(synthesis["sinkage_nEff"] == 0)
    assert np.array_equal(synthesis["sinkage_eff"], synthesis["sinkage"])


# --------------------------------------------------------------------- TerRA: analytic limits
def test_terra_stall_on_20_deg_meets_full_shear_traction_and_the_passive_resistance_3_64(single_wheel_rig_fmu):
    """A wheel on a uniform 20 deg slope (the rig run's soil, 10 N resisting force), its servo at
    0.5 rad/s from 2 s, stalls in its rut and spins in place; over 7-8 s (v_t ~ 0, slip 100 %):

    * traction at full shear: (3.63) tends to F_N tan(phi) (c = 0) as the shear length j_m
      grows and the shear point x_m falls to 0: 1 - share = exp(-u) + (x_m/x_e)(g(u) - exp(-u))
      with u = |j_m|/k_j and g(u) = (1 - exp(-u))/u <= 1, so |F_tr/(F_N tan(phi)) - 1| <=
      exp(-|j_m|/k_j) + x_m/x_e from the FMU's states (1.6e-3 falling to 6e-4 here), plus the traction
      tanh(v_sl/k_v) of (3.66), 1 - tanh(12.5) = 3e-11;
    * the passive earth pressure (3.64) with c = 0: F_res,max = b_res rho g d^2 K^2 / 2,
      K = tan(pi/4 + phi/2), d the total sinkage (1e-12 relative);
    * the wheel stalls because its rut holds it: the resistance that keeps the carriage in
      place, the traction surplus over the load, F_tr - (F_N sin(beta) + F_resist)/cos(beta)
      (static balance along the slope to m |v_x'|/cos(beta), the carriage sinking at 0.1 mm/s^2;
      twice that for the finite-difference v_x'), is below F_res,max (3.64)."""
    values = {**TERRA, "alpha_0": np.deg2rad(20.0), "x_kink1": 1e3, "x_kink2": 2e3}
    names = ("vx", "v_sl", "F_N", "F_x", "beta", "penetration", "wheel.terra_F_tr", "wheel.terra_F_res",
             "wheel.terra_F_res_max", "j_m", "x_m", "wheel.terra_length", "tangential_speed")
    run = run_fmu(single_wheel_rig_fmu, values, 8.0, inputs=rig_inputs(0.5, 10.0, 2.0), names=names)
    window = run["time"] >= 7.0
    w = {n: run[n][window] for n in names}
    assert np.max(np.abs(w["tangential_speed"])) < 1e-4 and np.min(w["v_sl"]) > 0.06, "stalled, spinning"
    tan_phi = np.tan(np.radians(28.0))                      # phi = 28 deg, c = 0 (loose dry sand)
    full_shear = w["F_N"] * tan_phi
    bound = np.exp(-np.abs(w["j_m"]) / 0.04) + w["x_m"] / w["wheel.terra_length"] + 1e-10
    assert np.all(np.abs(w["wheel.terra_F_tr"] / full_shear - 1) <= bound)
    assert np.max(bound) < 2e-3, "the limit is reached (within 0.2 %)"
    K = np.tan(np.pi / 4 + np.radians(28.0) / 2)
    passive = 1.0 * 0.5 * 1500.0 * 9.81 * w["penetration"] ** 2 * K ** 2
    assert np.allclose(w["wheel.terra_F_res_max"], passive, rtol=1e-12, atol=0)
    holding = w["wheel.terra_F_tr"] - (w["F_N"] * np.sin(w["beta"]) + 10.0) / np.cos(w["beta"])
    accel = np.abs(np.gradient(run["vx"], STEP)[window])
    assert np.all(np.abs(w["wheel.terra_F_res"] - holding) <= 2 * 16.67 * accel / np.cos(w["beta"]) + 1e-9)
    assert np.all((0 < holding) & (holding < w["wheel.terra_F_res_max"]))
