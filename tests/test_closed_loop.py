"""Closed loops on the RoverPlant: ICR and ATC2 on the nominal scenario, and the demo's steps."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cosim.analysis.metrics import compute_metrics
from cosim.core.orchestrator import run_scenario
from cosim.core.scenario import load_scenario

# every test here runs the RoverPlant FMU
pytestmark = pytest.mark.fmu

REPO = Path(__file__).parents[1]
NOMINAL = REPO / "scenarios" / "nominal.toml"


@pytest.mark.slow
def test_demo_steps_run_on_a_shortened_scenario(tmp_path):
    """``make demo``'s job (three runs and the report) on 1 s of the nominal scenario."""
    out = tmp_path / "demo"
    result = subprocess.run([sys.executable, "-m", "cosim.cli", "demo", "--out", str(out),
                             "--stop-time", "1"], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr
    for run in ("atc2", "atc2-rho0", "icr"):
        record = json.loads((out / run / "run.json").read_text())
        assert record["status"] == "completed" and record["metrics"]["segments"]
    html = (out / "report" / "index.html").read_text()
    assert html.count("<img") >= 8 and "dissertation" in html
    assert f"report: {out / 'report' / 'index.html'}" in result.stdout


@pytest.fixture(scope="module")
def nominal_runs(tmp_path_factory):
    """The full nominal scenario (200 s) with ICR, with ATC2 and with ATC2 at rho = 0
    (least-squares allocation), each over ZeroMQ with the controller in its own process;
    their metrics on the 90-200 s window (Section 5.2.3) and per phase (c: the turn,
    110-160 s)."""
    out = tmp_path_factory.mktemp("nominal")
    runs = {}
    for name, params in (("icr", "{}"), ("atc2", "{}"), ("atc2-rho0", "{optimize=false}")):
        scenario = load_scenario(NOMINAL, [f'controller.name="{name.split("-")[0]}"',
                                           f"controller.params={params}"])
        from fmus.build import build_fmu
        outcome = run_scenario(scenario, build_fmu("RoverPlant"), out / name, transport="zmq")
        assert outcome.status == "completed", outcome.reason
        runs[name] = compute_metrics(outcome.out_dir, (90.0, 200.0))
    return runs


@pytest.mark.slow
def test_icr_tracks_the_nominal_scenario_leaning_on_its_integrator(nominal_runs):
    """ICR over ZeroMQ: v_x error on the slope below 1 mm/s RMS (measured 0.32 mm/s);
    the integrator carries a large share of the command in x (Figure 5.4b: measured 46 %)."""
    window = nominal_runs["icr"]["segments"]["window"]
    assert window["v_x.err_rms"] < 1e-3 and window["v_y.err_rms"] < 1e-3
    assert window["integrator_share.x"] > 0.3


@pytest.mark.slow
def test_atc2_tracks_better_than_icr_with_little_integrator(nominal_runs):
    """ATC2 over ZeroMQ: v_x and v_y errors on the slope below ICR's (measured 0.004 vs
    0.32 mm/s and 0.015 vs 0.30 mm/s RMS), integrator share in x and y below 5 %
    (measured 0.3 %; Figure 5.4a); steering angles at the end within 10 deg of the
    dissertation's about 63 deg in magnitude (measured 58-63 deg)."""
    atc2, icr = (nominal_runs[c]["segments"]["window"] for c in ("atc2", "icr"))
    assert atc2["v_x.err_rms"] < icr["v_x.err_rms"] and atc2["v_y.err_rms"] < icr["v_y.err_rms"]
    assert atc2["integrator_share.x"] < 0.05 and atc2["integrator_share.y"] < 0.05
    end = np.abs(nominal_runs["atc2"]["end"]["delta_end"])
    assert np.all(np.abs(end - 63.0) < 10.0)


@pytest.mark.slow
def test_atc2_spreads_the_traction_usage_less_than_least_squares_in_the_turn(nominal_runs):
    """The dissertation's claim for the traction optimization (Figure 5.6, nominal scenario,
    the turn 110-160 s): the spread max_i zeta_i - min_i zeta_i of the traction usage (5.6),
    from the plant's contact forces, is smaller with ATC2's optimized null-space forces
    (4.47) than with the least-squares allocation (rho = 0), in its mean and its maximum
    over the turn (the optimizer minimizes the largest usage, so the maximum spread must
    not grow)."""
    atc2, rho0 = (nominal_runs[c]["segments"]["c"] for c in ("atc2", "atc2-rho0"))
    assert atc2["zeta.spread_mean"] < rho0["zeta.spread_mean"]
    assert atc2["zeta.spread_max"] < rho0["zeta.spread_max"]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "Figure 5.6: ATC2 keeps the traction spread within 6 % in the turn; measured 10.6 % mean "
    "and 11.4 % max over 110-160 s (the allocated forces' own spread, diag atc2.zeta, is the "
    "same: 10.5 / 11.4 %), so it is the allocation on the reconstructed geometry, not the "
    "plant; unresolved"))
def test_atc2_traction_spread_in_the_turn_is_within_6_percent(nominal_runs):
    """Figure 5.6 (dissertation): ATC2's traction spread stays within 6 % during the turn."""
    assert nominal_runs["atc2"]["segments"]["c"]["zeta.spread_max"] <= 0.06


def test_same_seed_same_results_other_seed_other_terrain(tmp_path):
    """scenarios/uneven.toml: the scenario seed sets the plant's unevenness seed; the same
    seed gives bit-identical results, another seed another terrain under the wheels."""
    from fmus.build import build_fmu
    fmu = build_fmu("RoverPlant")

    def run(seed: int, name: str) -> dict[str, np.ndarray]:
        scenario = load_scenario(REPO / "scenarios" / "uneven.toml", ["duration=0.5", f"seed={seed}"])
        outcome = run_scenario(scenario, fmu, tmp_path / name, transport="inproc")
        assert outcome.status == "completed", outcome.reason
        table = pq.read_table(outcome.out_dir / "results.parquet")
        return {n: table.column(n).to_numpy() for n in table.column_names}

    first, again, other = run(1, "a"), run(1, "b"), run(2, "c")
    assert all(first[n].tobytes() == again[n].tobytes() for n in first)
    assert not np.array_equal(first["terrain_height[1]"], other["terrain_height[1]"])


@pytest.fixture(scope="module")
def terra_runs(tmp_path_factory):
    """scenarios/nominal_terra.toml (the nominal scenario on TerRA soil, 200 s) with ICR, with
    ATC2 and with ATC2 and its drive-force observer, each controller in its own process over shm."""
    from fmus.build import build_fmu
    out = tmp_path_factory.mktemp("terra")
    runs = {}
    for name, params in (("icr", "{}"), ("atc2", "{}"), ("atc2-observer", "{drive_force_observer=true}")):
        controller = name.split("-")[0]
        scenario = load_scenario(REPO / "scenarios" / "nominal_terra.toml",
                                 [f'controller.name="{controller}"', f"controller.params={params}"])
        runs[name] = run_scenario(scenario, build_fmu("RoverPlant"), out / name, transport="shm")
    return runs


@pytest.mark.slow
def test_nominal_scenario_on_terra_completes_with_both_controllers(terra_runs):
    """Issue 6: both runs complete all 200 000 ticks. ICR, a kinematic controller, tracks on
    the soil it was not designed for as on the synthesis model (v_x error on the slope below
    1 mm/s RMS, measured 0.31 mm/s; integrator share in x measured 42 %). ATC2 tracks the
    level and kink part (10-60 s: v_x error below 2 mm/s RMS, measured 0.97 mm/s, with its
    integrator carrying the TerRA resistance that its synthesis model lacks); from about 62 s
    a lateral oscillation grows (the modelled longitudinal forces are a quarter of the real
    ones; see the next test), so no bound is asserted on its slope window."""
    for name, outcome in terra_runs.items():
        assert outcome.status == "completed", (name, outcome.reason)
        assert outcome.last_tick == 199_999
    icr = compute_metrics(terra_runs["icr"].out_dir, (90.0, 200.0))["segments"]["window"]
    assert icr["v_x.err_rms"] < 1e-3 and icr["integrator_share.x"] > 0.3
    atc2 = compute_metrics(terra_runs["atc2"].out_dir, (10.0, 60.0))["segments"]["window"]
    assert atc2["v_x.err_rms"] < 2e-3


@pytest.mark.slow
def test_drive_force_observer_keeps_atc2_stable_on_terra(terra_runs):
    """ATC2 with ``drive_force_observer`` on the same TerRA run: the wheel level regulates the
    real longitudinal forces (the bias reaches 36 N on a rear wheel), the lateral oscillation
    does not appear, and on the slope (90-200 s) v_x and v_y errors stay below 1 mm/s RMS
    (measured 0.39 and 0.41 mm/s; without the observer 31 and 49 mm/s) with integrator shares
    in x and y below 5 % (measured 1.2 % and 1.4 %, as on the synthesis soil, Figure 5.4a)."""
    window = compute_metrics(terra_runs["atc2-observer"].out_dir, (90.0, 200.0))["segments"]["window"]
    assert window["v_x.err_rms"] < 1e-3 and window["v_y.err_rms"] < 1e-3
    assert window["integrator_share.x"] < 0.05 and window["integrator_share.y"] < 0.05
