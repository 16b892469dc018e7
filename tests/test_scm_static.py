"""SCM (fmus/scm): a wheel loaded on flat virgin soil, against Bekker-Wong.

The reference is the first row of (3.35) with tau = 0 over the symmetric patch
of a wheel pressed vertically (scipy quadrature, tests/support/scm_reference.py),
solved for the sinkage under the load. SCM's node law loads virgin soil on the
Bekker curve (3.32) of the total sinkage, so on a fine grid the two agree;
what remains is the grid's quadrature of the patch.

The rig: 16.67 kg (a sixth of the 100 kg rover, SingleWheelRig.m_load) under
9.81 m/s^2, released with the rim touching the surface; a carriage damper of
1000 N.s/m keeps the descent overdamped on the Bekker branch (stiffness about
1.5 W/d = 1.25e4 N/m at the static sinkage: damping ratio 1000/(2 sqrt(1.25e4 *
16.67)) = 1.1), so the wheel does not overshoot into the soil (an overshoot
leaves a deeper rut: plastic sinkage stays). At rest the damper exerts no
force, so the final sinkage is the soil's alone.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmus.scm.binding import Soil, Terrain, WheelState
from support.scm_reference import run_rig, static_load, static_sinkage

R, B = 0.125, 0.110          # wheel radius and width [m] (issue 12)
MASS = 16.67                 # kg
LOAD = MASS * 9.81           # N
SOIL = Soil()                # Chrono's Curiosity/Viper demo soil


def settle(cell: float, x0: float = 0.0, t_end: float = 1.6):
    terrain = Terrain(cell=cell, flat=0.0, soil=SOIL)
    terrain.add_wheel(R, B)
    run = run_rig(terrain, mass=MASS, load=LOAD, t_end=t_end, dt=1e-3, x0=x0, z0=R,
                  v_x=0.0, omega_y=0.0, damper=1000.0)
    return terrain, run


@pytest.fixture(scope="module")
def sinkage_errors():
    d_ref = static_sinkage(LOAD, R, B, SOIL)
    errors = {}
    for cell in (0.02, 0.01, 0.005):
        _, run = settle(cell)
        # equilibrium reached: the soil carries the load (residual < 0.1 %)
        assert abs(run.force[-1, 2] - LOAD) < 1e-3 * LOAD
        assert abs(run.vz[-1]) < 1e-6
        errors[cell] = (R - run.z[-1] - d_ref) / d_ref
    return d_ref, errors


def test_static_sinkage_matches_bekker_wong_within_5_percent_at_1cm(sinkage_errors):
    d_ref, errors = sinkage_errors
    assert 0.015 < d_ref < 0.025          # about 2 cm for this soil and load
    assert abs(errors[0.01]) < 0.05       # issue 12: within 5 % at the 1 cm grid
    # measured: -0.08 % at 1 cm


def test_static_sinkage_converges_as_the_grid_is_refined(sinkage_errors):
    _, errors = sinkage_errors
    # 2 cm -> 1 cm -> 0.5 cm: the error shrinks at each refinement (measured
    # -0.63 %, -0.08 %, -0.05 %) and is below 0.1 % at 0.5 cm
    assert abs(errors[0.01]) < abs(errors[0.02])
    assert abs(errors[0.005]) < abs(errors[0.01])
    assert abs(errors[0.005]) < 1e-3


@pytest.mark.parametrize("cell", [0.02, 0.01, 0.005, 0.0025])
def test_grid_load_is_a_converging_quadrature_of_the_bekker_integral(cell):
    """The load carried on virgin soil at a prescribed sinkage (one evaluation, no
    dynamics) is the grid's midpoint quadrature of the Bekker patch integral:
    its error falls with the cell size; bound 1.2 cell/r (measured 0.97 % at
    2 cm, 0.11 % at 1 cm, 0.07 % at 0.5 cm, 0.01 % at 0.25 cm)."""
    d0 = static_sinkage(LOAD, R, B, SOIL)
    terrain = Terrain(cell=cell, flat=0.0, soil=SOIL)
    terrain.add_wheel(R, B)
    w = terrain.evaluate(0, WheelState(centre=(0.0, 0.0, R - d0)), 0.0)
    ref = static_load(d0, R, B, SOIL)
    assert abs(w.force[2] / ref - 1.0) < 1.2 * cell / R
    assert abs(w.force[0]) < 1e-9 and abs(w.force[1]) < 1e-9   # symmetric patch
    assert len(terrain.nodes()) == 0          # an evaluation stores nothing


def test_wheel_at_rest_does_not_drift():
    """Settled off a grid line (x0 = 3 mm: the patch is not symmetric on the grid,
    so the normal stresses have a net horizontal part, 0.42 N here), then free
    to move in x and z with the wheel locked. The shear displacement takes up
    that imbalance like a spring (Janosi-Hanamoto in j: tangent stiffness about
    tan(phi) W / k = 6.4e3 N/m, so some 6e-5 m of travel; no horizontal damper
    on the rig, the wheel then oscillates about its rest point by < 1e-7 m).
    There is no creep: the wheel stays within 1e-4 m of where it was released,
    over the last 0.5 s the trend of x is below 1e-8 m/s and z moves by less
    than 5e-9 m (the elastic layer sigma/K is 1e-4 m), and the soil state does
    not change."""
    terrain, settled = settle(0.01, x0=0.003)
    run = run_rig(terrain, mass=MASS, load=LOAD, t_end=1.0, dt=1e-3, x0=0.003,
                  z0=settled.z[-1], v_x=None, omega_y=0.0, damper=1000.0, t0=settled.t[-1])
    half = len(run.t) // 2
    assert np.max(np.abs(run.x - 0.003)) < 1e-4
    assert np.ptp(run.x[half:]) < 2e-7
    assert abs(np.polyfit(run.t[half:], run.x[half:], 1)[0]) < 1e-8
    assert np.ptp(run.z[half:]) < 5e-9
    assert np.ptp(run.force[half:, 2]) < 1e-5 * LOAD
    before = terrain.nodes()
    run_rig(terrain, mass=MASS, load=LOAD, t_end=0.1, dt=1e-3, x0=run.x[-1], z0=run.z[-1],
            v_x=None, omega_y=0.0, damper=1000.0, t0=run.t[-1])
    after = terrain.nodes()
    assert len(before) == len(after)
    np.testing.assert_allclose(after["s_pl"], before["s_pl"], rtol=0, atol=1e-12)

