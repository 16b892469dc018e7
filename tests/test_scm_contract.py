"""SCM (fmus/scm): the evaluate/commit contract for RK4 stages, determinism,
sparse storage, geometry invariances and the height sources."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fmus.scm.binding import KinkedProfile, Soil, Terrain, WheelState
from support.scm_reference import run_rig

R, B = 0.125, 0.110
MASS, LOAD = 16.67, 16.67 * 9.81


def rolling(x, t, slip=0.2, v=0.1, sink=0.025, axis=(0.0, 1.0, 0.0)):
    omega = v / ((1 - slip) * R)
    return WheelState(centre=(x, 0.0, R - sink), axis=axis, angle=omega * t,
                      velocity=(v, 0.0, 0.0), omega=(0.0, omega, 0.0))


def fresh(**kw):
    terrain = Terrain(cell=kw.pop("cell", 0.01), flat=0.0, soil=kw.pop("soil", Soil()), **kw)
    terrain.add_wheel(R, B, n_grousers=12, grouser_height=0.01)
    return terrain


def advance(terrain, n=50, dt=2.5e-4, v=0.1):
    for k in range(n):
        t = (k + 1) * dt
        terrain.commit([rolling(v * t, t)], t)
    return n * dt


def test_evaluate_is_pure():
    """Evaluations at any stage points change nothing: the same call gives the
    same result, the stored nodes and the committed time stay, and a terrain
    that was evaluated many times commits bit-identically to one that was not."""
    a, b = fresh(), fresh()
    t = advance(a)
    advance(b)
    before = a.nodes()
    first = a.evaluate(0, rolling(0.1 * t + 1e-4, t + 1e-4), t + 1e-4)
    for k in range(20):
        a.evaluate(0, rolling(0.1 * t + 1e-5 * k, t + 1e-5 * k, sink=0.02 + 1e-4 * k), t + 1e-5 * k)
    again = a.evaluate(0, rolling(0.1 * t + 1e-4, t + 1e-4), t + 1e-4)
    assert first.force.tobytes() == again.force.tobytes()
    assert first.torque.tobytes() == again.torque.tobytes()
    assert a.nodes().tobytes() == before.tobytes()
    assert a.committed_time == t
    t2 = t + 2.5e-4
    a.commit([rolling(0.1 * t2, t2)], t2)
    b.commit([rolling(0.1 * t2, t2)], t2)
    assert a.nodes().tobytes() == b.nodes().tobytes()


def test_evaluate_before_and_after_commit_agree():
    """commit(state, t) stores the trial that evaluate(state, t) used, so the
    wrench at the same state and time is the same before and after the commit
    (to round-off: after it the elastic trial K (s - s_pl) re-evaluates the
    Bekker stress sigma_B = K (sigma_B/K) with one rounding, relative 1e-12)."""
    terrain = fresh(soil=Soil())
    t = advance(terrain)
    t2 = t + 2.5e-4
    state = rolling(0.1 * t2, t2)
    before = terrain.evaluate(0, state, t2)
    terrain.commit([state], t2)
    after = terrain.evaluate(0, state, t2)
    scale = np.linalg.norm(before.force)
    assert before.n_contact == after.n_contact > 50
    np.testing.assert_allclose(after.force, before.force, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(after.torque, before.torque, rtol=0, atol=1e-12 * scale * R)


def test_commit_returns_the_wrench_evaluate_gave_just_before_it():
    """The end-of-step wrench that commit returns (the next RK4 step's k1) is
    bit for bit what evaluate gives at the same state and time before the
    commit, for each of two wheels (one with grousers, bulldozing on)."""
    terrain = Terrain(cell=0.01, flat=0.0, soil=Soil(), bulldozing=True)
    terrain.add_wheel(R, B, n_grousers=12, grouser_height=0.01)
    terrain.add_wheel(R, B)
    for k in range(40):
        t = (k + 1) * 2.5e-4
        states = [rolling(0.1 * t, t), dataclasses.replace(rolling(0.1 * t, t, slip=0.4), centre=(0.1 * t - 0.7, 0.0, R - 0.03))]
        before = [terrain.evaluate(w, s, t) for w, s in enumerate(states)]
        returned = terrain.commit(states, t)
        for a, b in zip(before, returned):
            assert a.force.tobytes() == b.force.tobytes()
            assert a.torque.tobytes() == b.torque.tobytes()
            assert (a.sinkage, a.area, a.n_contact, a.n_visited) == (b.sinkage, b.area, b.n_contact, b.n_visited)
    assert returned[0].n_contact > 50 and returned[1].n_contact > 50


def test_shear_trial_depends_on_slip_times_elapsed_time_only():
    """j_trial = j_committed + v_slip (t - t_committed): a wheel pressed into the
    soil and committed at rest, then sliding (no rotation) at v for dt shears as
    far as one sliding at 2 v for dt/2 (node damping off, so that the normal
    stress does not depend on the speed), to the rounding of v*dt (relative
    1e-12). The shear resists the sliding, grows with j, and with j = 1 m >> k
    reaches the Mohr-Coulomb limit (3.33) of the patch, c A + tan(phi) F_z (each
    node's shear acts along its rim tangent on the rim area A_h/cos(zeta), so
    its horizontal part is tau A_h): within 0.2 % (measured 0.03 %; the rest is
    the vertical part of the shear on the unloading rear of the patch)."""
    soil = Soil(R_damping=0.0)
    terrain = Terrain(cell=0.01, flat=0.0, soil=soil)
    terrain.add_wheel(R, B)
    rest = WheelState(centre=(0.0, 0.0, R - 0.02))
    terrain.commit([rest], 1.0)

    def slide(v, dt):
        return terrain.evaluate(0, dataclasses.replace(rest, velocity=(v, 0.0, 0.0)), 1.0 + dt)

    a, b = slide(0.01, 0.2), slide(0.02, 0.1)
    np.testing.assert_allclose(a.force, b.force, rtol=1e-12)
    fx = [-slide(0.01, dt).force[0] for dt in (0.0, 0.01, 0.1, 1.0, 10.0, 100.0)]
    assert abs(fx[0]) < 1e-9                       # no slip yet: no shear
    assert np.all(np.diff(fx) > 0)
    saturated = slide(0.01, 100.0)
    limit = soil.cohesion * saturated.area + math.tan(soil.phi) * saturated.force[2]
    assert abs(fx[-1] / limit - 1.0) < 2e-3


def test_same_inputs_give_bit_identical_outputs():
    """Two terrains driven by the same rig run (grousers, bulldozing on) give
    bit-identical forces, trajectories and soil states."""
    runs, nodes = [], []
    for _ in range(2):
        terrain = Terrain(cell=0.01, flat=0.0, soil=Soil(), bulldozing=True)
        terrain.add_wheel(R, B, n_grousers=12, grouser_height=0.01)
        runs.append(run_rig(terrain, mass=MASS, load=LOAD, t_end=0.5, dt=1e-3, z0=R, v_x=0.1,
                            omega_y=1.0, damper=1000.0))
        nodes.append(terrain.nodes())
    assert runs[0].force.tobytes() == runs[1].force.tobytes()
    assert runs[0].torque.tobytes() == runs[1].torque.tobytes()
    assert runs[0].z.tobytes() == runs[1].z.tobytes()
    assert nodes[0].tobytes() == nodes[1].tobytes()


def test_only_the_contact_patch_is_stored_and_the_cost_follows_it():
    """Without bulldozing a commit stores exactly the nodes in contact; the
    nodes visited are the wheel's footprint, the same far from the origin
    (x = 1000 m) as near it."""
    terrain = Terrain(cell=0.01, flat=0.0)
    terrain.add_wheel(R, B)
    state = WheelState(centre=(0.0, 0.0, R - 0.02))
    w = terrain.evaluate(0, state, 0.0)
    assert len(terrain.nodes()) == 0
    terrain.commit([state], 0.0)
    assert len(terrain.nodes()) == w.n_contact
    far = WheelState(centre=(1000.0, -500.0, R - 0.02))
    wf = terrain.evaluate(0, far, 0.0)
    assert wf.n_visited == w.n_visited and wf.n_contact == w.n_contact
    np.testing.assert_allclose(wf.force, w.force, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("yaw_deg", [30.0, 45.0])
def test_load_does_not_depend_on_the_wheel_heading(yaw_deg):
    """A wheel pressed 2 cm into flat soil with its axis turned by the yaw angle
    carries the same load as one aligned with the grid: within 0.3 % at 0.5 cm
    (measured 0.07-0.08 %: the side edges cut the cells obliquely, and the
    edge weight is exact only for an axis along a grid line), and the force
    has no horizontal part beyond 1e-3 of the load."""
    terrain = Terrain(cell=0.005, flat=0.0)
    terrain.add_wheel(R, B)
    aligned = terrain.evaluate(0, WheelState(centre=(0.0, 0.0, R - 0.02)), 0.0)
    yaw = math.radians(yaw_deg)
    turned = terrain.evaluate(0, WheelState(centre=(0.0, 0.0, R - 0.02),
                                            axis=(-math.sin(yaw), math.cos(yaw), 0.0)), 0.0)
    assert abs(turned.force[2] / aligned.force[2] - 1) < 3e-3
    assert np.hypot(*turned.force[:2]) < 1e-3 * aligned.force[2]


def test_grouser_pointing_down_sinks_by_its_height():
    """With grouser 0 pointing straight down (angle 0) under a node line, the
    deepest node is the grouser tip: sinkage = r + h - z_c (to round-off);
    turned by half the grouser pitch the tip leaves that node line."""
    terrain = Terrain(cell=0.01, flat=0.0)
    terrain.add_wheel(R, B, n_grousers=12, grouser_height=0.01)
    state = WheelState(centre=(0.0, 0.0, R - 0.02))
    w = terrain.evaluate(0, state, 0.0)
    assert abs(w.sinkage - 0.03) < 1e-12
    w_half = terrain.evaluate(0, dataclasses.replace(state, angle=math.pi / 12), 0.0)
    assert w_half.sinkage < 0.03 - 1e-4


def test_height_sources():
    """The built-in kinked profile equals Terrain.height of fmus/modelica/Terrain.mo
    (written out here in numpy); an array is indexed (j - j0, i - i0) and clamped
    at its edges; a Python callable is called at the node positions."""
    prof = KinkedProfile(alpha_0=0.0, alpha_1=math.radians(10), alpha_2=0.0,
                         x_kink1=0.5, x_kink2=2.0, w_kink=0.2)
    terrain = Terrain(cell=0.01, kinked=prof)

    def ramp(s, w):
        u = s / w
        return 0.5 * (s + w * (np.logaddexp(u, -u) - math.log(2)) + w * math.log(2))

    t1 = math.tan(prof.alpha_1)
    for i in (-10, 0, 50, 75, 150, 199, 300):
        x = 0.01 * i
        expected = t1 * ramp(x - 0.5, 0.2) - t1 * ramp(x - 2.0, 0.2)
        assert abs(terrain.node(i, 3)["h0"] - expected) < 1e-12
    arr = np.arange(12.0).reshape(3, 4) * 0.01            # ny = 3, nx = 4
    t_arr = Terrain(cell=0.02, height_array=(arr, -2, 5))
    assert t_arr.node(-2, 5)["h0"] == arr[0, 0]
    assert t_arr.node(1, 7)["h0"] == arr[2, 3]
    assert t_arr.node(-9, 100)["h0"] == arr[2, 0]         # clamped
    t_fn = Terrain(cell=0.02, origin=(1.0, 2.0), height=lambda x, y: 0.1 * x - 0.2 * y)
    assert abs(t_fn.node(3, -1)["h0"] - (0.1 * 1.06 - 0.2 * 1.98)) < 1e-15


def test_invalid_inputs_are_refused():
    terrain = Terrain(cell=0.01, flat=0.0)
    terrain.add_wheel(R, B)
    with pytest.raises(ValueError):
        terrain.evaluate(0, WheelState(centre=(0.0, 0.0, math.nan)), 0.0)
    with pytest.raises(ValueError):
        terrain.evaluate(0, WheelState(centre=(0.0, 0.0, R), axis=(0.0, 0.0, 1.0)), 0.0)
    with pytest.raises(ValueError):
        terrain.evaluate(1, WheelState(centre=(0.0, 0.0, R)), 0.0)
    with pytest.raises(ValueError):
        terrain.commit([], 0.0)                           # one wheel registered
    with pytest.raises(ValueError):
        terrain.add_wheel(-0.1, B)
    with pytest.raises(ValueError):
        Terrain(cell=0.0, flat=0.0)
    with pytest.raises(ValueError):
        Terrain(cell=0.01, flat=0.0, soil=Soil(k_janosi=0.0))
