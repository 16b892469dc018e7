"""SCM (fmus/scm): a driven wheel rolling over the grid.

The rig (tests/support/scm_reference.py): carriage 16.67 kg under 9.81 m/s^2, towed
at 0.1 m/s along +x, the wheel (r 0.125 m, b 0.110 m, spin axis +y) turned at
omega = v/((1 - i) r) for the slip i (3.38); vertical motion free and damped
by 1000 N.s/m against the inertial frame (no force at a steady height). RK4 at
2 ms with the soil evaluated at the stage points and committed per step. The
wheel starts on the surface at x = 0; the figures are averages over x in
[0.25, 0.4] m, after the sinkage transient.

The Bekker-Wong references (scipy quadrature of (3.32)-(3.35)) are run with
the node damping R = 0 in the SCM: R is Chrono's addition and has no
counterpart in (3.35) (at 0.1 m/s it adds support at the front of the patch,
4 % less sinkage). Two references: the printed model (shear length (3.40), no
rear patch), for the trends; and the continuum limit of the SCM's own node law
(the shear length a soil node accumulates, and the elastic rear of the patch),
derived from the kinematics and integrated by scipy, which the grid converges
to.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fmus.scm.binding import Soil, Terrain
from support.scm_reference import rolling_state, run_rig, shear_length_node

R, B = 0.125, 0.110
MASS = 16.67
LOAD = MASS * 9.81
SPEED = 0.1
SOIL = Soil()
SOIL_UNDAMPED = dataclasses.replace(SOIL, R_damping=0.0)
WINDOW = (0.25, 0.40)
SLIPS = (0.0, 0.2, 0.4, 0.6)


def drive(terrain: Terrain, slip: float, *, x0=0.0, t0=0.0, travel=0.45, z0=R, dt=2e-3, angle0=0.0):
    omega = SPEED / ((1.0 - slip) * R)
    return run_rig(terrain, mass=MASS, load=LOAD, t_end=travel / SPEED, dt=dt, x0=x0,
                   z0=z0, v_x=SPEED, omega_y=omega, damper=1000.0, t0=t0, angle0=angle0)


def steady(run, lo=WINDOW[0], hi=WINDOW[1]):
    """(sinkage below z = 0, F_x, M_y, F_z) averaged over the window."""
    sel = (run.x >= lo) & (run.x <= hi)
    return (float(np.mean(R - run.z[sel])), float(np.mean(run.force[sel, 0])),
            float(np.mean(run.torque[sel, 1])), float(np.mean(run.force[sel, 2])))


@pytest.fixture(scope="module")
def sweep():
    out = {}
    for slip in SLIPS:
        terrain = Terrain(cell=0.01, flat=0.0, soil=SOIL_UNDAMPED)
        terrain.add_wheel(R, B)
        out[slip] = steady(drive(terrain, slip))
    return out


def continuum(slip):
    """The steady state SCM tends to as the grid is refined: (3.32)-(3.35) with
    the shear length of a soil node (support.scm_reference.shear_length_node) and the
    elastic rear of the patch (the soil behind the deepest point unloads with
    K; 0.5 cm long here)."""
    return rolling_state(LOAD, slip, R, B, SOIL_UNDAMPED, shear_length_node, elastic_rear=True)


def test_slip_sweep_against_the_continuum_bekker_wong_reference(sweep):
    """At 1 cm against continuum(): sinkage within 4 %, drawbar pull within 3 %
    of the load, shear moment within 3 % of load * r (measured: sinkage
    2.1-2.7 % deeper, drawbar pull 1.4-2.2 % of W lower, moment within 0.9 %
    of W r: the 1 cm grid barely resolves the 0.5 cm elastic rear)."""
    for slip, (d, fx, my, fz) in sweep.items():
        d_ref, fx_ref, my_ref = continuum(slip)
        assert abs(fz - LOAD) < 0.01 * LOAD
        assert abs(d - d_ref) < 0.04 * d_ref, (slip, d, d_ref)
        assert abs(fx - fx_ref) < 0.03 * LOAD, (slip, fx, fx_ref)
        assert abs(my - my_ref) < 0.03 * LOAD * R, (slip, my, my_ref)


def test_rolling_converges_to_the_continuum_reference_as_the_grid_is_refined(sweep):
    """At 20 % slip, 2 cm -> 1 cm -> 0.5 cm: the sinkage error falls (measured
    +3.5 %, +2.5 %, -0.4 %) and at 0.5 cm sinkage is within 1 %, drawbar pull
    within 1 % of the load (measured 0.6 N = 0.4 %) and the moment within
    0.5 % of load * r (measured 0.04 N.m)."""
    d_ref, fx_ref, my_ref = continuum(0.2)
    errors = {}
    for cell in (0.02, 0.005):
        terrain = Terrain(cell=cell, flat=0.0, soil=SOIL_UNDAMPED)
        terrain.add_wheel(R, B)
        errors[cell] = steady(drive(terrain, 0.2))
    errors[0.01] = sweep[0.2]
    e = {cell: abs(v[0] - d_ref) / d_ref for cell, v in errors.items()}
    assert e[0.005] < e[0.01] < e[0.02]
    d, fx, my, _ = errors[0.005]
    assert e[0.005] < 0.01
    assert abs(fx - fx_ref) < 0.01 * LOAD
    assert abs(my - my_ref) < 0.005 * LOAD * R


def test_slip_sweep_follows_the_printed_bekker_wong_trend(sweep):
    """Against (3.32)-(3.35) with the rim's shear length (3.40) as printed: the
    same trends (drawbar pull and drive torque rise, sinkage falls with slip),
    sinkage within 6 % at every slip (measured 1.2-5.5 %), and drawbar pull within
    10 % at i = 0.4, where the two shear lengths give the same pull (the
    node-j reference without the elastic rear is within 3 % of the printed
    one there; SCM measured +3.5 %). Elsewhere they differ by design: (3.40) is the slip of a rim point
    over its contact time, SCM's j the shear of a soil node over its own (the
    dissertation, end of 3.5.2: j "would need to be a state of the soil"); the
    node's j is larger at high slip (factor 1/(1 - i)), so SCM pulls more at
    i = 0.6 (measured 57.7 N against 45.9 N), and the vertical soil flow brakes
    the rim at i = 0, so SCM pulls less there (-86 N against -9 N)."""
    ref = {slip: rolling_state(LOAD, slip, R, B, SOIL_UNDAMPED) for slip in SLIPS}
    fx = [sweep[s][1] for s in SLIPS]
    d = [sweep[s][0] for s in SLIPS]
    my = [sweep[s][2] for s in SLIPS]
    assert np.all(np.diff(fx) > 0) and np.all(np.diff([ref[s][1] for s in SLIPS]) > 0)
    assert np.all(np.diff(d) < 0) and np.all(np.diff([ref[s][0] for s in SLIPS]) < 0)
    assert np.all(np.diff(my) < 0) and np.all(np.diff([ref[s][2] for s in SLIPS]) < 0)
    for slip in SLIPS:
        assert abs(sweep[slip][0] - ref[slip][0]) < 0.06 * ref[slip][0], slip
    node_04 = rolling_state(LOAD, 0.4, R, B, SOIL_UNDAMPED, shear_length_node)[1]
    assert abs(node_04 - ref[0.4][1]) < 0.03 * ref[0.4][1]
    assert abs(sweep[0.4][1] - ref[0.4][1]) < 0.10 * ref[0.4][1]
    assert sweep[0.6][1] > ref[0.6][1] and sweep[0.0][1] < ref[0.0][1]


@pytest.fixture(scope="module")
def two_passes():
    """Two passes at 20 % slip over the same path (default soil, damping on):
    the first pass, the rut's depth on the centre line in the window after it,
    and the second pass."""
    terrain = Terrain(cell=0.01, flat=0.0, soil=SOIL)
    terrain.add_wheel(R, B)
    first = drive(terrain, 0.2)
    rut = np.mean([terrain.node(i, 0)["s_pl"] for i in range(25, 41)])
    second = drive(terrain, 0.2, t0=first.t[-1] + 0.1)
    return first, rut, second


def test_second_pass_in_the_rut_sinks_less_and_meets_less_resistance(two_passes):
    """Motion resistance = thrust - drawbar pull = -M_y/r - F_x (the drive torque
    over r minus the net forward force). The first pass sinks 2.9 cm into
    virgin soil; in its rut the second pass sinks a further 0.8 cm (measured:
    the rut floor, compacted to the Bekker stress of its depth, is reloaded
    elastically up to the Bekker curve and then yields again: the load is
    carried by a shorter patch at a higher stress), and the resistance drops
    from 44 N to 26 N while the drawbar pull rises from -12 N to +4 N.
    Bounds: further sinkage below half the first, resistance below 70 % of
    the first."""
    first, rut, second = two_passes
    d1, fx1, my1, _ = steady(first)
    d2, fx2, my2, _ = steady(second)
    res1, res2 = -my1 / R - fx1, -my2 / R - fx2
    assert d1 > 0.02
    assert abs(rut - d1) < 0.01 * d1              # the rut is the first pass's sinkage
    assert 0.0 < d2 - rut < 0.5 * d1
    assert res2 < 0.7 * res1
    assert fx2 > fx1


def test_rut_depth_is_the_plastic_sinkage_of_the_node_law(two_passes):
    """After the first pass (checked before the second rolled: the second pass's
    reloading only adds), each centre-line node's plastic sinkage is what the
    node law leaves from the deepest the rim went at that node over the commits,
    s_max - sigma_B(s_max)/K = s_max (1 - (k_c/b + k_phi)/K) for n = 1, with
    s_max from the wheel's committed poses: z_low = z_c - sqrt(r^2 - (x - x_c)^2).
    Checked on a fresh single pass; equal to 1e-10 m (round-off)."""
    terrain = Terrain(cell=0.01, flat=0.0, soil=SOIL)
    terrain.add_wheel(R, B)
    run = drive(terrain, 0.2, travel=0.3)
    k_b = SOIL.bekker_modulus(B)
    checked = 0
    for i in range(2, 28):
        x = i * 0.01
        dx = x - run.x
        near = np.abs(dx) < R
        s_max = np.max(-(run.z[near] - np.sqrt(R * R - dx[near] ** 2)))
        expected = s_max * (1.0 - k_b / SOIL.K_elastic)
        assert abs(terrain.node(i, 0)["s_pl"] - expected) < 1e-10, x
        checked += 1
    assert checked == 26
    # and the rut is as deep as the wheel sank, less the elastic layer
    # (k_c/b + k_phi)/K = 0.4 % of it, within 1 %
    d, *_ = steady(run, 0.15, 0.25)
    assert abs(terrain.node(20, 0)["s_pl"] - d) < 1e-2 * d


def test_bulldozing_conserves_the_soil_volume():
    """With bulldozing on, the volume compacted each commit is raised on the
    rut's lateral rims, which then erode towards the angle of repose (35 deg):
    the soil volume above the initial surface stays 0 to round-off (each
    commit adds the volume in n_rim equal parts and erosion moves equal and
    opposite heights; bound 1e-10 of the displaced volume for the ~1500
    commits, measured 4e-16), the rims stand above the initial surface outside
    the wheel's width but not as walls (below 4 cm: without erosion the rut's
    cross-section would pile up 16 cm high on two cell-wide columns); without
    bulldozing the volume lost is the compacted volume. (Bulldozing changes
    the pass: with it the wheel runs 2.0 cm deep instead of 2.85 cm; not
    validated against a reference.)"""
    results = {}
    for bulldozing in (False, True):
        terrain = Terrain(cell=0.01, flat=0.0, soil=SOIL, bulldozing=bulldozing)
        terrain.add_wheel(R, B)
        drive(terrain, 0.2, travel=0.3)
        nodes = terrain.nodes()
        compacted = 1e-4 * float(np.sum(nodes["s_pl"]))
        raised = 1e-4 * float(np.sum(nodes["h_ref"] - nodes["h0"]))
        results[bulldozing] = (terrain.volume_change(), compacted, raised, nodes)
    v_off, comp_off, raised_off, _ = results[False]
    assert raised_off == 0.0
    assert abs(v_off + comp_off) < 1e-12 * comp_off
    v_on, comp_on, raised_on, nodes = results[True]
    assert comp_on > 1e-4                       # a real rut: > 0.1 l displaced
    assert abs(v_on) < 1e-10 * comp_on
    rise = nodes["h_ref"] - nodes["s_pl"] - nodes["h0"]
    outside = np.abs(nodes["j"]) * 0.01 > B / 2
    assert 5e-3 < np.max(rise[outside]) < 0.04


def test_grousers_give_a_force_ripple_at_the_grouser_passing_frequency():
    """12 grousers of 1 cm. The slip is chosen so that the wheel advances exactly
    5 cells per grouser period T_g = 2 pi/(12 omega) (1 - i = 60 cell/(2 pi r),
    i = 0.236; T_g = 0.5 s at 0.1 m/s), so grousers and grid repeat together and
    3 periods of F_x make an exact Fourier window: the strongest line of the
    spectrum is the grouser frequency 1/T_g = 2 Hz (not the smooth wheel's
    grid line v/cell = 10 Hz), and the ripple's standard deviation is more than
    5 times the smooth wheel's (measured 34 N against 2.2 N)."""
    cell = 0.01
    slip = 1.0 - 12 * 5 * cell / (2 * math.pi * R)
    omega = SPEED / ((1.0 - slip) * R)
    period = 2 * math.pi / (12 * omega)
    n = int(round(3 * period / 1e-3))
    stds, peaks = {}, {}
    for grousers in (0, 12):
        terrain = Terrain(cell=cell, flat=0.0, soil=SOIL)
        terrain.add_wheel(R, B, n_grousers=grousers, grouser_height=0.01 if grousers else 0.0)
        run = drive(terrain, slip, travel=0.40, dt=1e-3)
        fx = run.force[-n:, 0] - np.mean(run.force[-n:, 0])
        spec = np.abs(np.fft.rfft(fx))
        freq = np.fft.rfftfreq(n, d=1e-3)
        stds[grousers] = float(np.std(fx))
        peaks[grousers] = freq[np.argmax(spec)]
    assert abs(peaks[12] - 1.0 / period) < 1e-9
    assert abs(peaks[0] - SPEED / cell) < 1e-9
    assert stds[12] > 5 * stds[0]
