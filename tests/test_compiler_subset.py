"""The Modelica subset that rumoca 0.9.13 plus the fmus post-processing compiles correctly.

Every construct the project's models use is compiled in a tiny model of
``tests/modelica_subset`` and compared with an independent reference: an
analytic solution, or scipy's DOP853 at rtol = atol = 1e-12. The FMUs are
stepped as the project steps them (``cosim.core.plant.FmuPlant``, 1 ms
communication steps, the runtime's RK4 with its default 0.25 ms sub-step).

Tolerances: RK4's global error is about C*h^4 with h = 2.5e-4 s, measured
1e-13 to 2e-10 for these smooth models over a few seconds (the references
are good to about 1e-11). Smooth models are therefore held to 1e-8: a margin
of 50 or more that still catches any real defect (a wrong sign, a stale
parameter, a frozen branch or a forward-Euler step are all off by 1e-5 or
more). Models with a kink or an event get a tolerance derived in the test.

Constructs that compile but give wrong numbers are strict xfails
(``known_wrong/``): they fail loudly the day rumoca fixes them. Constructs
that must not compile (``loud_failure/``; one of them crashes rumoca) must
raise ``fmus.build_error.BuildError`` naming the offending .mo file.
"""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from cosim.core.plant import FmuPlant
from fmus.build import build_fmu
from fmus.build_error import BuildError

# every test here compiles the subset models into FMUs (rumoca, gcc)
pytestmark = pytest.mark.fmu

SUBSET_DIR = Path(__file__).resolve().parent / "modelica_subset"
LIB = "SubsetFunctionLib.mo"
STEP = 1e-3          # communication step (s)
SUBSTEP = 2.5e-4     # the runtime's default RK4 sub-step (s)
TOL = 1e-8           # smooth models, see the module docstring

# Model name -> its source files (relative to SUBSET_DIR), copied alone into one directory.
MODEL_FILES = {
    "SubsetOscillator": ("SubsetOscillator.mo",),
    "SubsetInputOutput": ("SubsetInputOutput.mo",),
    "SubsetAlgebraicChain": ("SubsetAlgebraicChain.mo",),
    "SubsetArrays": ("SubsetArrays.mo",),
    "SubsetDoublePendulum": ("SubsetDoublePendulum.mo",),
    "SubsetRotation": ("SubsetRotation.mo",),
    "SubsetFunctions": ("SubsetFunctions.mo", LIB),
    "SubsetModes": ("SubsetModes.mo",),
    "SubsetTimeSwitch": ("SubsetTimeSwitch.mo",),
    "SubsetEvents": ("SubsetEvents.mo",),
    "SubsetBouncingBall": ("SubsetBouncingBall.mo",),
    "SubsetFunctionIfWorkaround": ("SubsetFunctionIfWorkaround.mo", LIB),
    "WrongFunctionIfOutput": ("known_wrong/WrongFunctionIfOutput.mo", LIB),
    "WrongFunctionIfInDer": ("known_wrong/WrongFunctionIfInDer.mo", LIB),
    "WrongIfEquation": ("known_wrong/WrongIfEquation.mo",),
    "WrongIfEquationParameter": ("known_wrong/WrongIfEquationParameter.mo",),
    "WrongInitialEquation": ("known_wrong/WrongInitialEquation.mo",),
    "SubsetNegativeArrayLiteral": ("SubsetNegativeArrayLiteral.mo",),
    "SubsetComponents": ("SubsetComponents.mo", "SubsetUnits.mo", LIB),
}


# --- helpers

def _source_dir(root: Path, files: tuple[str, ...]) -> Path:
    for name in files:
        shutil.copy(SUBSET_DIR / name, root / Path(name).name)
    return root


@pytest.fixture(scope="session")
def fmu(tmp_path_factory):
    """``fmu(model)``: the model's FMU, built once per session from its own files only."""
    built: dict[str, Path] = {}

    def get(model: str) -> Path:
        if model not in built:
            root = _source_dir(tmp_path_factory.mktemp(model), MODEL_FILES[model])
            built[model] = build_fmu(model, source_dir=root, out_dir=root / "build")
        return built[model]
    return get


def simulate(fmu_path: Path, names: list[str], stop_time: float, parameters=None,
             inputs=None) -> tuple[np.ndarray, np.ndarray]:
    """Times and values of ``names`` at every 1 ms communication point from 0 to stop_time.

    ``inputs[k]`` (a sequence, one value per input port) is set before step k.
    """
    n = round(stop_time / STEP)
    with FmuPlant(fmu_path, STEP, parameters) as plant:
        rows = [plant.get(names)]
        for k in range(n):
            if inputs is not None:
                plant.set_inputs(inputs[k])
            plant.step(k)
            rows.append(plant.get(names))
    return np.arange(n + 1) * STEP, np.array(rows)


def reference(rhs, y0, t: np.ndarray, kinks=()) -> np.ndarray:
    """DOP853 (rtol = atol = 1e-12) solution of y' = rhs(t, y) at the times t, shape (len(t), n).

    ``kinks`` are functions g(t, y) whose zeros are kinks of rhs; the
    integration stops at each zero and restarts, so that no DOP853 step
    straddles a kink (its error estimate would not hold there).
    """
    events = []
    for g in kinks:
        event = (lambda tt, yy, g=g: g(tt, yy))
        event.terminal = True
        events.append(event)
    opts = dict(method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    out = np.empty((len(t), len(y0)))
    t0, y, t_end = float(t[0]), np.asarray(y0, float), float(t[-1])
    while True:
        sol = solve_ivp(rhs, (t0, t_end), y, events=events or None, **opts)
        assert sol.success, sol.message
        t1 = float(sol.t[-1])
        inside = (t >= t0) & (t <= t1)
        if inside.any():
            out[inside] = sol.sol(t[inside]).T
        if sol.status != 1 or t1 >= t_end:
            return out
        # Step just past the kink without event detection, so that the restart
        # does not find the same zero again.
        t2 = min(t1 + 1e-9, t_end)
        past = solve_ivp(rhs, (t1, t2), sol.y[:, -1], **opts)
        inside = (t > t1) & (t <= t2)
        if inside.any():
            out[inside] = past.sol(t[inside]).T
        t0, y = t2, past.y[:, -1]


def max_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


def record(name: str, error: float) -> None:
    """Print a measured error (visible with ``pytest -s`` / in the captured output)."""
    print(f"max error {name}: {error:.3e}")


# --- 1. oscillator

def damped_oscillator(t, mass, stiffness, damping, x0, v0):
    """Analytic underdamped solution of mass*x'' + damping*x' + stiffness*x = 0."""
    sigma = damping / (2 * mass)
    wd = math.sqrt(stiffness / mass - sigma ** 2)
    b = (v0 + sigma * x0) / wd
    decay = np.exp(-sigma * t)
    x = decay * (x0 * np.cos(wd * t) + b * np.sin(wd * t))
    v = decay * (v0 * np.cos(wd * t) - (sigma * b + wd * x0) * np.sin(wd * t))
    return x, v


@pytest.mark.parametrize("parameters, k2, x0", [
    ({}, 8.0, 0.3),
    ({"k": 3.0, "x_start": 0.1}, 6.0, 0.1),
], ids=["defaults", "k-and-x_start-set-before-init"])
def test_oscillator_dependent_parameter_and_start(fmu, parameters, k2, x0):
    """Implicit mass*der(v) = -k2*x - d*v with k2 = 2*k, vs the analytic solution; tolerance 1e-8.

    Setting k (and x_start) before initialization must reach the dependent
    parameter k2 (read back exactly) and the start of x.
    """
    t, y = simulate(fmu("SubsetOscillator"), ["x", "v", "k2"], 5.0, parameters)
    assert y[0, 2] == k2
    assert y[0, 0] == x0
    x, v = damped_oscillator(t, 2.0, k2, 0.4, x0, -0.5)
    error = max(max_error(y[:, 0], x), max_error(y[:, 1], v))
    record("oscillator", error)
    assert error < TOL


# --- 2. inputs, outputs

def test_input_output_piecewise_constant_input(fmu):
    """der(x) = -1.5*x + 2*u with u held per step, vs the exact per-step solution; tolerance 1e-8.

    The reference is exact for a piecewise constant input: x_{k+1} =
    x_k*exp(-a*dt) + (g*u_k/a)*(1 - exp(-a*dt)). Outputs: x (a state declared
    output) and y = x^2 + 3x.
    """
    path = fmu("SubsetInputOutput")
    with FmuPlant(path) as plant:
        assert plant.input_names == ("u",)
        assert set(plant.output_names) == {"x", "y"}
    n = 3000
    tk = np.arange(n) * STEP
    u = np.sin(2 * np.pi * 0.7 * tk) + np.where((np.arange(n) // 400) % 2 == 1, 0.8, -0.3)
    _, y = simulate(path, ["x", "y"], n * STEP, inputs=u[:, None])
    rate, gain, decay = 1.5, 2.0, math.exp(-1.5 * STEP)
    x = np.empty(n + 1)
    x[0] = 0.2
    for k in range(n):
        x[k + 1] = x[k] * decay + gain * u[k] / rate * (1 - decay)
    error = max(max_error(y[:, 0], x), max_error(y[:, 1], x ** 2 + 3 * x))
    record("input/output", error)
    assert error < TOL


# --- 3. algebraic chain

def test_algebraic_chain_and_implicit_form(fmu):
    """Reverse-ordered chain s1(s2(s3(v))) into mass*der(v) = -s1, vs DOP853; tolerance 1e-8."""
    t, y = simulate(fmu("SubsetAlgebraicChain"), ["x", "v", "s1", "s2", "s3"], 5.0)

    def rhs(_, z):
        x, v = z
        return [v, -(0.5 * math.sin(v) ** 2 + x) / 1.5]
    ref = reference(rhs, [1.0, 0.0], t)
    x, v = ref.T
    s3 = np.sin(v)
    expected = np.column_stack([x, v, 0.5 * s3 ** 2 + x, s3 ** 2, s3])
    error = max_error(y, expected)
    record("algebraic chain", error)
    assert error < TOL


# --- 4. arrays

ARRAY_A = np.array([[1.0, 0.5, 0.0], [0.2, 2.0, 0.3], [0.0, 0.4, 0.5]])
ARRAY_NAMES = [f"x[{i}]" for i in (1, 2, 3)] + [f"z[{i}]" for i in (1, 2, 3)] + ["total"]


@pytest.mark.parametrize("parameters", [
    {},
    {"x0[1]": 0.3, "x0[2]": 0.9, "x0[3]": 0.6, "A[2,2]": 3.0, "A[1,2]": 0.25,
     "decay[2]": 1.1},
], ids=["defaults", "array-parameters-set-before-init"])
def test_arrays(fmu, parameters):
    """der(x) = -A*x + b, for-loop der(z[i]) = -decay[i]*z[i] + i*x[i], total = sum; DOP853, 1e-8.

    b is an array comprehension {0.1*i}, decay a fill(0.7, n). Elements of
    the array parameters A, decay and x0 set before initialization must reach
    the dynamics and the start values x(0) = 2*x0 (checked exactly).
    """
    A = ARRAY_A.copy()
    x0 = np.array([0.5, 0.25, 0.125])
    decay = np.full(3, 0.7)
    for name, value in parameters.items():
        base, index = name.split("[")
        index = tuple(int(i) - 1 for i in index.rstrip("]").split(","))
        {"A": A, "x0": x0, "decay": decay}[base][index] = value
    b = 0.1 * np.arange(1, 4)
    weights = np.arange(1, 4)
    t, y = simulate(fmu("SubsetArrays"), ARRAY_NAMES, 4.0, parameters)
    assert list(y[0, :3]) == list(2 * x0)

    def rhs(_, s):
        x, z = s[:3], s[3:]
        return np.concatenate([-A @ x + b, -decay * z + weights * x])
    ref = reference(rhs, np.concatenate([2 * x0, np.zeros(3)]), t)
    expected = np.column_stack([ref, ref.sum(axis=1)])
    error = max_error(y, expected)
    record("arrays", error)
    assert error < TOL


def _model_description_starts(fmu_path: Path) -> dict[str, float]:
    with zipfile.ZipFile(fmu_path) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    return {v.get("name"): float(v[0].get("start")) for v in root.iter("ScalarVariable")
            if v[0].get("start") is not None}


def test_vector_parameter_starts_in_model_description(fmu):
    """Each element of a vector parameter carries its own start in modelDescription.xml (exact)."""
    path = fmu("SubsetArrays")
    starts = _model_description_starts(path)
    names = [f"{base}[{i}]" for base in ("b", "decay", "x0") for i in (1, 2, 3)
             if f"{base}[{i}]" in starts]
    assert {n.split("[")[0] for n in names} >= {"decay", "x0"}
    _, values = simulate(path, names, 0.0)
    assert [starts[n] for n in names] == list(values[0])


def test_matrix_parameter_starts_in_model_description(fmu):
    """Each element A[i,j] of a matrix parameter carries its own start in modelDescription.xml."""
    starts = _model_description_starts(fmu("SubsetArrays"))
    listed = np.array([[starts[f"A[{i},{j}]"] for j in (1, 2, 3)] for i in (1, 2, 3)])
    assert listed.tolist() == ARRAY_A.tolist()


def test_negative_elements_in_array_literals(fmu):
    """An array parameter {1.0, -0.5} and an array start {1.0, -0.25} build; analytic, 1e-8."""
    t, y = simulate(fmu("SubsetNegativeArrayLiteral"), ["x[1]", "x[2]"], 2.0)
    expected = np.column_stack([np.exp(t), -0.25 * np.exp(-0.5 * t)])
    assert max_error(y, expected) < TOL


# --- 5. double pendulum

PENDULUM = dict(m1=1.0, m2=0.7, l1=1.0, l2=0.8, g=9.81)


def pendulum_rhs(_, s):
    """Double pendulum in absolute angles: solve M(q)*qdd = h(q, qd) with numpy."""
    m1, m2, l1, l2, g = PENDULUM.values()
    q1, q2, w1, w2 = s
    cos_d, sin_d = math.cos(q1 - q2), math.sin(q1 - q2)
    mass = np.array([[(m1 + m2) * l1 ** 2, m2 * l1 * l2 * cos_d],
                     [m2 * l1 * l2 * cos_d, m2 * l2 ** 2]])
    h = np.array([-m2 * l1 * l2 * sin_d * w2 ** 2 - (m1 + m2) * g * l1 * math.sin(q1),
                  m2 * l1 * l2 * sin_d * w1 ** 2 - m2 * g * l2 * math.sin(q2)])
    return np.concatenate([[w1, w2], np.linalg.solve(mass, h)])


def pendulum_energy(s):
    m1, m2, l1, l2, g = PENDULUM.values()
    q1, q2, w1, w2 = s.T
    return (0.5 * (m1 + m2) * l1 ** 2 * w1 ** 2 + 0.5 * m2 * l2 ** 2 * w2 ** 2
            + m2 * l1 * l2 * np.cos(q1 - q2) * w1 * w2
            - (m1 + m2) * g * l1 * np.cos(q1) - m2 * g * l2 * np.cos(q2))


@pytest.fixture(scope="module")
def pendulum_run(fmu):
    return simulate(fmu("SubsetDoublePendulum"), ["q[1]", "q[2]", "qd[1]", "qd[2]", "energy"], 5.0)


def test_double_pendulum_vs_scipy(pendulum_run):
    """State-dependent mass matrix M(q)*der(qd) = h vs DOP853 over 5 s; tolerance 1e-8.

    The motion is strongly nonlinear (rod 1 starts at 1.2 rad), so errors
    grow with time; measured 2e-10 after 5 s.
    """
    t, y = pendulum_run
    ref = reference(pendulum_rhs, [1.2, -0.4, 0.0, 0.5], t)
    error = max_error(y[:, :4], ref)
    record("double pendulum states", error)
    assert error < TOL
    record("double pendulum energy variable", max_error(y[:, 4], pendulum_energy(ref)))
    assert max_error(y[:, 4], pendulum_energy(ref)) < TOL


def test_double_pendulum_conserves_energy(pendulum_run):
    """Without damping the model's energy variable stays at E(0) to 1e-9 J (|E| is about 13 J).

    RK4 is not symplectic, but its energy drift at h = 0.25 ms is of the
    order of its 1e-12 state error; 1e-9 J still catches a mass-matrix term
    of wrong sign or a stale state, which change E by 1e-2 J or more.
    """
    _, y = pendulum_run
    drift = max_error(y[:, 4], y[0, 4])
    record("double pendulum energy drift", drift)
    assert drift < 1e-9


# --- 6. rotation

def test_rotation_matrix_vs_scipy(fmu):
    """R = Rz*Ry*Rx inline vs Rotation.from_euler('ZYX'), rWorld = R*rBody (1e-12); pos (1e-8).

    The angles grow linearly, which RK4 integrates exactly, so R and rWorld
    are exact to rounding (1e-12 allows for 5000 steps of accumulation);
    pos, the integral of R*vBody, is compared with DOP853 at 1e-8.
    """
    names = ([f"R[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
             + [f"rWorld[{i}]" for i in (1, 2, 3)] + [f"pos[{i}]" for i in (1, 2, 3)])
    t, y = simulate(fmu("SubsetRotation"), names, 5.0)
    rates, start = np.array([0.3, 0.2, 0.5]), np.array([0.1, 0.2, 0.3])
    r_body, v_body = np.array([1.0, 2.0, 0.5]), np.array([1.0, 0.0, 0.2])

    def rotation(tt):
        roll, pitch, yaw = start + rates * tt
        return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    matrices = np.array([rotation(tt) for tt in t])
    error_r = max(max_error(y[:, :9], matrices.reshape(-1, 9)),
                  max_error(y[:, 9:12], matrices @ r_body))
    pos = reference(lambda tt, _: rotation(tt) @ v_body, np.zeros(3), t)
    error_pos = max_error(y[:, 12:], pos)
    record("rotation R, rWorld", error_r)
    record("rotation pos", error_pos)
    assert error_r < 1e-12
    assert error_pos < TOL


# --- 7. functions

def soft_spring(u, scale):
    s = u / scale
    return s - 0.5 if s > 1 else s + 0.5 if s < -1 else 0.5 * s * abs(s)


def smooth_ramp(s, w):
    return 0.5 * (s + w * math.log(math.cosh(s / w)) + w * math.log(2))


def smooth_mix(x, v):
    r2 = 1 + x ** 2
    return (math.tanh(2 * x) + math.sqrt(r2) + math.atan2(v, r2) + math.exp(-x ** 2)
            + math.log(r2) + math.tan(0.3 * x) + math.atan(v))


def power_sum(x, n):
    return sum(x ** i for i in range(1, n + 1))


def function_terms(x, v, scale=0.4, w=0.3, limit=0.6, n=3):
    """Python versions of the algebraic variables of SubsetFunctions."""
    return [soft_spring(x, scale), smooth_mix(x, v), smooth_ramp(x, w), power_sum(x, n),
            min(max(3 * x, -limit), limit),
            abs(v) + min(x, 0.2) + max(v, -0.1) + (x ** 2 if x > 0 else 0.0)]


FUNCTION_NAMES = ["x", "v", "spring", "mixed", "ramp", "powers", "clamped", "kinked"]


@pytest.fixture(scope="module", params=[1.0, 0.9], ids=["defaults", "x_start-0.9"])
def functions_run(fmu, request):
    x_start = request.param
    parameters = {} if x_start == 1.0 else {"x_start": x_start}
    t, y = simulate(fmu("SubsetFunctions"), FUNCTION_NAMES + ["v_start"], 10.0, parameters)
    return x_start, t, y


def test_function_values(functions_run):
    """Each function call equals its Python version on the FMU's own states; tolerance 1e-12.

    Covers if/elseif statements and protected variables (softSpring), a for
    loop (powerSum), nested calls (smoothRamp -> logCosh), tanh, sqrt,
    atan2, exp, log, tan, atan, and abs, min, max, smooth, noEvent.
    Same states in, so only rounding differs (values are of order 1).
    """
    _, _, y = functions_run
    expected = np.array([function_terms(x, v) for x, v in y[:, :2]])
    error = max_error(y[:, 2:8], expected)
    record("function values", error)
    assert error < 1e-12
    s = y[:, 0] / 0.4  # softSpring's normalised deflection: all three branches are visited
    assert (s > 1).any() and (s < -1).any() and (abs(s) <= 1).any()


def test_function_dynamics_and_binding(functions_run):
    """der(v) from the function terms, vs DOP853 over 10 s; tolerance 1e-8.

    The parameter binding v_start = smoothRamp(x_start - 0.8, w) must follow
    x_start set before initialization (1e-15). softSpring is C1 at its
    branch switches (the FMU does not locate them): the jump of its second
    derivative, 1/scale^2 = 6.25 1/m^2, costs about 6.25*v^2*h^3 = 1e-10 per
    switch (|v| < 1.2 m/s); measured below 1e-9 after 8 switches in 10 s,
    so 1e-8 holds.
    """
    x_start, t, y = functions_run
    v_start = smooth_ramp(x_start - 0.8, 0.3)
    assert abs(y[0, 8] - v_start) < 1e-15 and abs(y[0, 1] - v_start) < 1e-15

    def rhs(_, s):
        x, v = s
        spring, mixed, ramp, powers = function_terms(x, v)[:4]
        return [v, -spring - 0.2 * v + 0.05 * mixed - 0.3 * ramp + 0.05 * powers]
    scale = 0.4
    kinks = [lambda _, s: s[0] - scale, lambda _, s: s[0] + scale]
    ref = reference(rhs, [x_start, v_start], t, kinks)
    error = max_error(y[:, :2], ref)
    record("function dynamics", error)
    assert error < TOL


# --- 8. modes

def modes_rhs(mode):
    def rhs(_, s):
        phi, omega = s
        selected = 2.0 * (1.0 - omega) if mode == 1 else 0.5
        torque = min(max(selected, -0.8), 0.8)
        spring = 3.0 * (phi - 0.3) if phi > 0.3 else 0.0
        return [omega, torque - spring - 0.1 * omega]
    return rhs


@pytest.mark.parametrize("mode", [0, 1])
def test_integer_mode_switch_and_noevent_if(fmu, mode):
    """Integer mode set before init selects the drive; saturation and a one-sided spring.

    Reference: DOP853 restarted at the kinks (spring contact, torque limit).
    The kinks are C0 (slope jump J only) and are not located by the FMU
    (noEvent): RK4's quadrature over the sub-step straddling a kink is off
    by up to J*|omega|*h^2/24, i.e. 6e-9 rad/s for J = 3 1/s^2 and
    |omega| < 0.8 rad/s; allow 1e-7 for the 5 to 7 kink crossings in 10 s
    (measured 2e-9 to 6e-9: the errors partly cancel and decay). Outputs
    torque and spring_torque are inline noEvent if-expressions in output
    equations read by the derivative.
    """
    names = ["phi", "omega", "torque", "spring_torque"]
    t, y = simulate(fmu("SubsetModes"), names, 10.0, {"mode": mode})
    kinks = [lambda _, s: s[0] - 0.3]
    if mode == 1:
        kinks.append(lambda _, s: 2.0 * (1.0 - s[1]) - 0.8)
    ref = reference(modes_rhs(mode), [0.0, 0.0], t, kinks)
    phi, omega = ref.T
    selected = 2.0 * (1.0 - omega) if mode == 1 else np.full_like(omega, 0.5)
    expected = np.column_stack([phi, omega, np.clip(selected, -0.8, 0.8),
                                np.where(phi > 0.3, 3.0 * (phi - 0.3), 0.0)])
    error = max_error(y, expected)
    record(f"modes mode={mode}", error)
    assert error < 1e-7
    assert y[:, 3].max() > 0.1  # the spring engaged


# --- 8b. time switches: RoverPlant's actuator faults

def test_time_switched_integer_code_arrays(fmu):
    """SubsetTimeSwitch: four rotors under a 1 N m command whose axis torque a per-rotor
    Integer code switches at t_on = 0.3 s (noEvent if-elseif chains on the clock state
    der(fault_clock) = 1: ``time`` in an algebraic equation does not compile): 1 none, 2 a
    spring-damper lock on a state integrated from t_on, 3 half the command, 4 a lock whose set
    point moves to 0.2 rad at a saturated rate. Before t_on every rotor is at the exact
    phi = t^2/2, omega = t and the set point follows phi. The switch takes effect at the
    first RK4 stage at or after t_on (the k4 stage of the sub-step that ends at t_on, weight
    1/6): the state at t_on differs from the exact one by at most h/6*|delta rhs|, the jump of
    the right-hand side (measured: exactly that). From the FMU's state at t_on, DOP853 on the
    switched equations (restarted at the set point's saturation kink) must agree to 1e-7 (the
    lock is the stiffest mode, sqrt(400) = 20 rad/s; RK4's error stays far below that), code 4
    to the kink's bound below (measured 2e-14, 2e-11, 7e-14 and 5.6e-7)."""
    names = [f"{v}[{i}]" for i in range(1, 5) for v in ("phi", "omega", "lock", "set_point")]
    names += [f"torque_axis[{i}]" for i in range(1, 5)]
    t, y = simulate(fmu("SubsetTimeSwitch"), names, 1.5)
    state = y[:, :16].reshape(len(t), 4, 4)          # rotor, (phi, omega, lock, set_point)
    torque = y[:, 16:]
    before, at = t < 0.3 - 1e-12, int(round(0.3 / STEP))
    exact = np.stack([t ** 2 / 2, t, 0 * t, t ** 2 / 2], axis=-1)
    assert max_error(state[before], np.repeat(exact[before, None, :], 4, axis=1)) < 1e-12
    assert np.array_equal(torque[before], np.ones_like(torque[before]))
    # the jump of the right-hand side at t_on per rotor: omega' by 1, D*omega = 12, 0.5 and
    # D*(omega - rate_max) = 8 (the set point's rate by 0.2); it weighs h/6 in the k4 stage
    jump = np.array([1.0, 40 * 0.3, 0.5, 40 * 0.2])
    switch_error = np.max(np.abs(state[at, :, 1:] - exact[at, 1:]), axis=1)
    assert np.all(switch_error <= SUBSTEP / 6 * jump * (1 + 1e-9) + 1e-15), switch_error
    K, D, T, f, target, rate, tau = 400.0, 40.0, 1.0, 0.5, 0.2, 0.5, 0.02

    def rhs(code):
        def f_(_, s):
            phi, omega, lock, sp = s
            if code == 1:
                return [omega, 0.0, 0.0, omega]
            if code == 2:
                return [omega, T - K * lock - D * omega, omega, omega]
            if code == 3:
                return [omega, f * T, 0.0, omega]
            sr = float(np.clip((target - sp) / tau, -rate, rate))
            return [omega, T - K * (phi - sp) - D * (omega - sr), 0.0, sr]
        return f_

    # code 4: the set point's rate saturates; its slope jumps there by rate_max/tau = 25 rad/s2,
    # omega's by J = D*rate_max/tau = 1000 rad/s3: the RK4 sub-step across that kink errs by
    # O(h^2*J) (a quadrature rule over a kinked integrand), bounded here by h^2*J/16 = 3.9e-6
    kink_tol = SUBSTEP ** 2 * D * rate / tau / 16
    after = t[at:]
    for rotor, code in enumerate((1, 2, 3, 4)):
        kinks = [lambda _, s: target - s[3] - rate * tau] if code == 4 else []
        ref = reference(rhs(code), state[at, rotor], after, kinks)
        error = max_error(state[at:, rotor], ref)
        record(f"time switch code {code}", error)
        assert error < (kink_tol if code == 4 else 1e-7), (code, error)
    assert np.all(torque[at + 1:, 0] == 0.0)                       # none: exactly 0
    assert np.all(torque[at + 1:, 2] == 0.5)                       # scaled: exactly half
    lock_torque = T - K * state[at:, 1, 2] - D * state[at:, 1, 1]
    assert max_error(torque[at:, 1], lock_torque) < 1e-12
    # code 4: the set point reaches 0.2 rad and the rotor settles on it
    assert abs(state[-1, 3, 3] - target) < 1e-9 and abs(state[-1, 3, 0] - (target + T / K)) < 1e-4


# --- 9. events

def test_event_generating_if_expression(fmu):
    """y = if x > 0 then x else -x, feeding der(v) = -x - 0.5*y, vs DOP853 restarted at x = 0.

    The runtime detects the crossing at the end of the RK4 sub-step that
    contains it and evaluates the branch there: until then the sub-step uses
    the old branch, whose right-hand side differs by k_abs*2*|x| = O(v*h),
    at most |v|*h^2 = 8e-8 m/s per crossing (|v| < 1.3 m/s); allow 1e-6
    over 20 s (6 crossings). At every communication point y
    must equal abs(x) exactly: a branch that was not re-evaluated in
    Co-Simulation would give y = x < 0 on the negative side.
    """
    t, y = simulate(fmu("SubsetEvents"), ["x", "v", "y"], 20.0)

    def rhs(_, s):
        x, v = s
        return [v, -x - 0.5 * abs(x)]
    ref = reference(rhs, [1.0, 0.0], t, [lambda _, s: s[0]])
    error = max_error(y[:, :2], ref)
    record("event if-expression", error)
    assert np.count_nonzero(np.diff(np.sign(y[:, 0])) != 0) == 6
    assert np.array_equal(y[:, 2], np.abs(y[:, 0]))
    assert error < 1e-6


def bounce_times(h0, g, restitution, stop_time):
    """Analytic bounce times of a ball dropped from rest at height h0."""
    times, t, speed = [], math.sqrt(2 * h0 / g), math.sqrt(2 * g * h0)
    while t < stop_time:
        times.append(t)
        speed *= restitution
        t += 2 * speed / g
    return np.array(times)


@pytest.mark.parametrize("substep", [SUBSTEP, SUBSTEP / 10], ids=["default-substep", "substep/10"])
def test_bouncing_ball_when_reinit(fmu, substep):
    """when h < 0: reinit(v, -0.8*pre(v)); bounce times vs analytic, tolerance 4 sub-steps.

    The state event is detected at the end of the RK4 sub-step in which h
    crosses 0, so each bounce is handled up to one sub-step late. The late
    bounce starts the next flight slightly below ground with a slightly
    higher speed, shifting the next bounce by about (1 + 2e - 1/e) = 1.35
    times that lateness, partly cancelled by the changed speed later on:
    the error stays a few sub-steps and must scale with the sub-step,
    which the run at a tenth of the default sub-step checks.
    """
    t, y = simulate(fmu("SubsetBouncingBall"), ["t_bounce", "n_bounce", "h"], 3.0,
                    {"cosim.substep": substep})
    expected = bounce_times(1.0, 9.81, 0.8, 3.0)
    handled = np.unique(y[:, 0][y[:, 0] > 0])
    assert y[-1, 1] == len(expected) == len(handled) == 6
    lateness = handled - expected
    record(f"bounce times (substep {substep:g})", float(np.max(np.abs(lateness))))
    assert lateness[0] >= 0 and lateness[0] < substep  # the first bounce: at most 1 sub-step late
    assert np.max(np.abs(lateness)) < 4 * substep
    # At a detection the ball is at most |v|*substep (|v| < 4.5 m/s) below ground.
    assert y[:, 2].min() > -4.5 * substep


# --- 10. frozen function branch

def branch_solution(t):
    """Analytic x(t) of der(x) = -branch(x), x(0) = 1, branch = x - 0.25 above 0.5, x^2 below."""
    t1 = math.log(3)  # 0.25 + 0.75*exp(-t) reaches 0.5
    return np.where(t < t1, 0.25 + 0.75 * np.exp(-t), 1 / (2 + (t - t1)))


# The branch function is C1 at x = 0.5, so RK4 through the switch stays far below 1e-8.
@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "rumoca 0.9.13: a function with an if-expression or if-statement whose call defines an "
    "output read by the derivatives, or appears in der(), keeps the branch of the start values"))
@pytest.mark.parametrize("model", ["WrongFunctionIfOutput", "WrongFunctionIfInDer"])
@pytest.mark.parametrize("state", ["x1", "x2"], ids=["if-expression", "if-statement"])
def test_function_if_branch_in_output_or_der(fmu, model, state):
    """der(x) = -branch(x) through an output or directly in der(), vs analytic; tolerance 1e-8."""
    t, y = simulate(fmu(model), [state], 3.0)
    assert max_error(y[:, 0], branch_solution(t)) < TOL


def test_function_if_branch_workaround(fmu):
    """Call into a local algebraic variable, output as its alias: correct; analytic, 1e-8."""
    t, y = simulate(fmu("SubsetFunctionIfWorkaround"), ["x1", "x2", "o1", "o2"], 3.0)
    x = branch_solution(t)
    rate = np.where(x > 0.5, x - 0.25, x ** 2)
    error = max_error(y, np.column_stack([x, x, rate, rate]))
    record("function if workaround", error)
    assert error < TOL


# --- 11. composition: a component array with modifiers, SI type aliases

def contact_force(law: int, k: float, damping: float, x: float, v: float) -> float:
    """SubsetContactLaw.F written out (scale = 0.1 m, k_stiff = 1.5 k)."""
    if law == 1:
        return 1.5 * k * x + damping * v
    if law == 2:
        return k * 0.1 * soft_spring(x, 0.1) + damping * v
    return k * x + damping * v


@pytest.mark.parametrize("parameters", [{}, {"k": 150.0, "damping": 0.8, "law[1]": 2.0,
                                             "law[2]": 0.0, "law[3]": 1.0, "single.law": 2.0}],
                         ids=["defaults", "set-before-init"])
def test_component_array_with_modifiers_vs_scipy(fmu, parameters):
    """``SubsetContactLaw contact[3](each k = k, each damping = damping, law = law)`` and
    ``SubsetContactLaw single(k = 2*k, damping = damping, law = 1)``: four masses on the
    laws, vs DOP853 over 5 s; tolerance 1e-8 (softSpring is C1, see section 7).

    k and damping are declared once, in ``partial model SubsetLawParameters``,
    which both the law and the model extend (the model with ``damping = 0.5``):
    the inherited names are the model's own parameters. The top-level
    parameters set before initialization must reach every element
    through the modifiers (binding unfold and dependents through a component),
    ``law = law`` must give element i the value law[i], the component's derived
    binding k_stiff = 1.5*k must follow, and the outputs F (copies of the
    components' forces) must equal the laws at the FMU's own states (1e-12)."""
    k, damping = parameters.get("k", 100.0), parameters.get("damping", 0.5)
    laws = [int(parameters.get(f"law[{i}]", d)) for i, d in ((1, 0), (2, 1), (3, 2))]
    laws.append(int(parameters.get("single.law", 1)))
    stiffness = [k, k, k, 2 * k]

    def rhs(_, y):
        x, v = y[:4], y[4:]
        return [*v, *(-contact_force(laws[i], stiffness[i], damping, x[i], v[i]) for i in range(4))]
    names = [f"x[{i}]" for i in range(1, 5)] + [f"v[{i}]" for i in range(1, 5)]
    t, y = simulate(fmu("SubsetComponents"), names + [f"F[{i}]" for i in range(1, 5)], 5.0,
                    parameters)
    x0 = [0.1, 0.2, 0.3, -0.05]
    expected = reference(rhs, x0 + [0.0] * 4, t, kinks=[
        lambda _, yy, i=i: abs(yy[i]) - 0.1 for i in range(4)] + [
        lambda _, yy, i=i: yy[i] for i in range(4)])
    error = max_error(y[:, :8], expected)
    record(f"components {'defaults' if not parameters else 'set'}", error)
    assert error < TOL
    forces = np.array([[contact_force(laws[i], stiffness[i], damping, row[i], row[4 + i])
                        for i in range(4)] for row in y[:, :8]])
    assert max_error(y[:, 8:], forces) < 1e-12
    assert len(set(laws)) == 3, "every law is exercised"


def test_si_type_aliases_give_units(fmu):
    """``type Force = Real(final quantity="Force", final unit="N")`` and its kind: every
    variable declared with an alias carries the alias's unit in modelDescription.xml,
    in the model and in its components."""
    with zipfile.ZipFile(fmu("SubsetComponents")) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    units = {v.get("name"): v[0].get("unit") for v in root.iter("ScalarVariable")}
    expected = {"x[1]": "m", "v[4]": "m/s", "F[2]": "N", "k": "N/m", "damping": "N.s/m",
                "m": "kg", "contact[2].F": "N", "contact[3].k_stiff": "N/m",
                "single.scale": "m", "single.d_dot": "m/s"}
    assert {n: units[n] for n in expected} == expected


# --- 12. silently wrong

def test_if_equation_algebraic_is_refused(fmu):
    """rumoca 0.9.13 leaves an algebraic variable defined by an if-equation at 0 (its C
    code says 'no equation found'); the build turns that into a BuildError naming the file.
    The day rumoca compiles it, this test fails: then check the numbers (x' = -a with
    a = x for x > 0.5, else 0.2 x) and move the model to the working subset."""
    with pytest.raises(BuildError, match=r"WrongIfEquation\.mo:\d+: a variable has no equation"):
        fmu("WrongIfEquation")


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "rumoca 0.9.13: an if-equation on a parameter keeps the branch of its default value"))
def test_if_equation_on_parameter(fmu):
    """mode = 0 set before init selects der(x) = -0.2*x: x = exp(-0.2*t); tolerance 1e-8."""
    t, y = simulate(fmu("WrongIfEquationParameter"), ["x"], 2.0, {"mode": 0})
    assert max_error(y[:, 0], np.exp(-0.2 * t)) < TOL


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "rumoca 0.9.13 ignores initial equations (use start = ..., fixed = true)"))
def test_initial_equation(fmu):
    """initial equation x = 2; der(x) = -x: x = 2*exp(-t); tolerance 1e-8."""
    t, y = simulate(fmu("WrongInitialEquation"), ["x"], 2.0)
    assert max_error(y[:, 0], 2 * np.exp(-t)) < TOL


# --- 13. loud failures

@pytest.fixture(scope="session")
def loud_build(tmp_path_factory):
    """``loud_build(model)``: ``{"type", "message"}`` of building loud_failure/<model>.mo.

    The directory also holds AuxConstants.mo, which sorts first: a message
    that names the first file of the directory instead of the faulty one
    is caught. (One source crashes rumoca; the build runs rumoca in a child
    process, so the crash must arrive as a BuildError too.)
    """
    outcomes: dict[str, dict] = {}

    def get(model: str) -> dict:
        if model not in outcomes:
            root = _source_dir(tmp_path_factory.mktemp(model),
                               ("loud_failure/AuxConstants.mo", f"loud_failure/{model}.mo"))
            try:
                build_fmu(model, source_dir=root, out_dir=root / "build")
            except Exception as err:
                outcomes[model] = {"type": type(err), "message": str(err)}
            else:
                outcomes[model] = {"type": None, "message": "built"}
        return outcomes[model]
    return get


LOUD_FAILURES = ["LoudVectorFunction", "LoudModelicaReference", "LoudCIdentifier",
                 "LoudEndSubscript", "LoudLoopIndexInFunction",
                 "LoudLoopFunctionExpressionArgument", "LoudArrayStartFromArray",
                 "LoudMatrixArgument", "LoudTimeInAlgebraic"]


@pytest.mark.parametrize("model", LOUD_FAILURES)
def test_unsupported_construct_raises_build_error(loud_build, model):
    """An unsupported construct makes build_fmu raise BuildError, no other exception."""
    outcome = loud_build(model)
    assert outcome["type"] is BuildError, outcome


@pytest.mark.parametrize("model", LOUD_FAILURES)
def test_unsupported_construct_error_names_its_file(loud_build, model):
    """The BuildError message names the faulty .mo file (not the shared AuxConstants.mo)."""
    outcome = loud_build(model)
    assert outcome["type"] is BuildError, outcome
    assert f"{model}.mo" in outcome["message"], outcome["message"]
    assert "AuxConstants.mo" not in outcome["message"], outcome["message"]
