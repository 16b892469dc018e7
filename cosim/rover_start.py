"""Start parameters that put the RoverPlant at rest in static equilibrium at a given pose.

The user chooses the planar pose (x, y, yaw) on the terrain; the remaining
six coordinates of the rover (height z, roll, pitch and the three bogie
angles) follow from the equilibrium of the normal contact forces with
gravity. They are found by a root solve on the plant's *own* equations:

    residual(z, roll, pitch, q_b) = ( n . F,  t1 . T,  t2 . T,  tau_b )

with F, T the resultant force and the moment about the rover frame origin
(inertial axes) and tau_b the three bogie joint torques, all at rest
(generalized forces ``rhs_v``, ``rhs_w``, ``rhs_q`` of RoverPlant.mo: gravity
plus contact forces; at rest the velocity terms and the tangential contact
forces vanish). n is the mean terrain normal under the six contact points and
t1, t2 span its tangent plane. On flat ground (n = e_z) these six equations
are the complete static equilibrium, the statically determinate balances
(3.70)-(3.74) solved together with the sinkage-pose relation (3.67), and the
plant then stays at rest. On a slope the rover is in equilibrium normal to the
ground only: the velocity-based friction (3.85), (3.86) has no static part,
so the plant creeps downhill from the start, as the synthesis model does.

Why a root solve on the FMU instead of start values written in Modelica: the
equilibrium depends on the terrain at six points, on the nonlinear contact
law and on the kinematic chains; evaluating the FMU itself keeps one
implementation of all of these (and of the contact models to come), while
rumoca 0.9.13 offers no loops or vector-valued functions to write an
iterative solve as parameter bindings. Each residual evaluation is one
initialization of a reused FMU instance (about 0.1 ms); a damped Newton
iteration converges in a few steps (about 100 evaluations in all).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Mapping

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from controller.rover_level import rpy_matrix  # 0R_r = Rz(yaw) Ry(pitch) Rx(roll) (2.14)

#: the start parameters this module computes, in the order of the unknowns
UNKNOWNS = ("z_start", "roll_start", "pitch_start", "qb_start[1]", "qb_start[2]", "qb_start[3]")
#: nominal height of the rover frame origin above the contact points (geometry note)
_CONTACT_DEPTH = 0.596
_RESIDUALS = ([f"rhs_v[{k}]" for k in (1, 2, 3)] + [f"rhs_w[{k}]" for k in (1, 2, 3)]
              + [f"rhs_q[{k}]" for k in (1, 2, 3)] + [f"rpy[{k}]" for k in (1, 2, 3)]
              + [f"n_r[{i},{k}]" for i in range(1, 7) for k in (1, 2, 3)]
              + [f"terrain_height[{i}]" for i in range(1, 7)] + [f"p_c0[{i},3]" for i in range(1, 7)])


class StartError(RuntimeError):
    """No equilibrium was found (e.g. the pose puts a wheel off a cliff)."""


def equilibrium_parameters(fmu_path: Path, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
                           parameters: Mapping[str, float] | None = None,
                           tolerance: float = 1e-9) -> dict[str, float]:
    """``parameters`` plus the start pose (x, y, yaw) and the equilibrium start values.

    The result is what ``FmuPlant(fmu_path, dt, result)`` needs to start at rest.
    ``tolerance`` (N, N m) bounds the residual forces; 1e-9 N moves the rover
    by about 1e-15 m on its 6e5 N/m of contact stiffness.
    """
    given = dict(parameters or {})
    given.update({"x_start": float(x), "y_start": float(y), "yaw_start": float(yaw)})
    with _Evaluator(Path(fmu_path), given) as evaluate:
        guess = _geometric_guess(evaluate)
        solution, worst = newton(evaluate.residual, guess, tolerance)
    if worst > tolerance:
        raise StartError(f"no static equilibrium at x={x}, y={y}, yaw={yaw}: "
                         f"residual {worst:.3g} N (N m)")
    given.update(dict(zip(UNKNOWNS, (float(v) for v in solution))))
    return given


def newton(residual, x0: np.ndarray, tolerance: float, max_iterations: int = 40
           ) -> tuple[np.ndarray, float]:
    """Damped Newton iteration with a central-difference Jacobian; (x, max |residual|).

    Steps are halved until the residual norm falls (at most 20 times), so that a
    step that lifts a wheel off the ground (where its force is 0) is shortened.
    """
    x = np.asarray(x0, dtype=float).copy()
    r = residual(x)
    for _ in range(max_iterations):
        if np.max(np.abs(r)) <= tolerance:
            break
        J = np.empty((len(r), len(x)))
        for k in range(len(x)):
            h = 1e-7 * (1.0 + abs(x[k]))
            e = np.zeros(len(x))
            e[k] = h
            J[:, k] = (residual(x + e) - residual(x - e)) / (2 * h)
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        for _ in range(20):
            candidate = residual(x + step)
            if np.linalg.norm(candidate) < np.linalg.norm(r):
                break
            step = step / 2
        x, r = x + step, candidate
    return x, float(np.max(np.abs(r)))


def _geometric_guess(evaluate: "_Evaluator") -> np.ndarray:
    """The pose that puts every contact point the same sinkage m_r*g/(6 k_s) below the terrain.

    A smooth root solve on the contact heights (no contact switching), started
    from the rover level at the terrain height under its origin; its solution
    has all six wheels in contact, where the force residual is smooth.
    """
    sinkage = evaluate.nominal_sinkage()
    start = np.array([_CONTACT_DEPTH - sinkage, 0, 0, 0, 0, 0])
    start[0] += float(np.mean(evaluate.values(start)["terrain_height"]))

    def heights(unknowns: np.ndarray) -> np.ndarray:
        v = evaluate.values(unknowns)
        return v["contact_height"] - (v["terrain_height"] - sinkage / v["normals"][:, 2])

    return newton(heights, start, 1e-12)[0]


class _Evaluator:
    """One FMU instance, re-initialized for every candidate start state."""

    def __init__(self, fmu_path: Path, given: dict[str, float]):
        description = read_model_description(str(fmu_path))
        self._vr = {v.name: v.valueReference for v in description.modelVariables}
        unknown = sorted(set(given) - set(self._vr))
        if unknown:
            raise KeyError(f"{fmu_path.name} has no parameter(s) {', '.join(unknown)}")
        self._given = given
        self._unzipped = extract(str(fmu_path))
        self._fmu = FMU2Slave(guid=description.guid, unzipDirectory=self._unzipped,
                              modelIdentifier=description.coSimulation.modelIdentifier,
                              instanceName="rover_start")
        self._fmu.instantiate()
        self._read = [self._vr[n] for n in _RESIDUALS]

    def nominal_sinkage(self) -> float:
        """m_r*g/(6*k_s): the sinkage of six equally loaded wheels, so that the guess is in contact."""
        self._fmu.reset()
        self._fmu.setupExperiment(startTime=0.0)
        self._fmu.setReal([self._vr[n] for n in self._given], list(self._given.values()))
        m, g, k_s = self._fmu.getReal([self._vr[n] for n in ("m_total", "g", "k_s")])
        return m * g / (6 * k_s)

    def values(self, unknowns: np.ndarray) -> dict[str, np.ndarray]:
        """Generalized forces (rover axes), attitude, terrain normals (inertial axes), terrain
        and contact point heights at rest at ``unknowns``."""
        parameters = dict(self._given)
        parameters.update(dict(zip(UNKNOWNS, (float(v) for v in unknowns))))
        self._fmu.reset()
        self._fmu.setupExperiment(startTime=0.0)
        self._fmu.setReal([self._vr[n] for n in parameters], list(parameters.values()))
        self._fmu.enterInitializationMode()
        self._fmu.exitInitializationMode()
        raw = np.array(self._fmu.getReal(self._read))
        normals = raw[12:30].reshape(6, 3) @ rpy_matrix(raw[9:12]).T    # rover -> inertial axes
        return {"force": raw[0:3], "moment": raw[3:6], "bogie": raw[6:9], "rpy": raw[9:12],
                "normals": normals, "terrain_height": raw[30:36],
                "contact_height": raw[36:42]}

    def residual(self, unknowns: np.ndarray) -> np.ndarray:
        v = self.values(unknowns)
        R = rpy_matrix(v["rpy"])
        force, moment = R @ v["force"], R @ v["moment"]
        n = v["normals"].mean(axis=0)
        n /= np.linalg.norm(n)
        t1 = np.cross(n, [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        return np.concatenate([[n @ force, t1 @ moment, t2 @ moment], v["bogie"]])

    def __enter__(self) -> "_Evaluator":
        return self

    def __exit__(self, *exc) -> None:
        self._fmu.terminate()
        self._fmu.freeInstance()
        shutil.rmtree(self._unzipped, ignore_errors=True)
