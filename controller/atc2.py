"""``atc2``: the All-Terrain Controller 2 of the dissertation (Chapter 4, Figure 4.4).

Per tick, from the plant's sensors and the reference trajectory:

1. kinematics at the measured bogie angles (Section 3.2) and the quasi-static
   normal force estimate from RPY and bogie angles (3.70)-(3.76);
2. rover level: feedback linearization of the modified rigid-body model with
   integrator, u~* = [F_x, F_y, T_z] (4.14)-(4.23); its integrator is held
   while the desired and the estimated achieved rover forces differ too much
   (anti-windup, Section 4.2.1: achieved forces from the measured wheel
   states through the contact model and (4.13));
3. allocation: u~* to the twelve tangential wheel forces in the s-frames,
   least squares plus the null-space degrees of freedom rho optimized for
   traction every N ticks (4.40)-(4.47), or rho = 0 with ``optimize = false``;
4. wheel level: per wheel, the force trajectory and its two derivatives by
   filtering (Section 4.5), the contact-point velocity and its derivatives by
   filtered differentiation (Section 4.6), and the feedback linearization with
   dynamic extension (4.48)-(4.57) to drive and steering torques.

Commands go to the plant's torque inputs (``drive_mode = 0``, ``steer_mode = 0``).
Diagnostics per tick: the four terms of (5.5), least-squares and optimized
wheel forces, rho, traction usage (5.6), the normal force estimate, rank and
condition number of G_a, the allocation residual and the integrator hold flags.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from . import wheel_ground_model
from .allocation import Allocation
from .allocation_matrix import allocation_matrix
from .base import Controller
from .derivative_filter import DerivativeFilter
from .drive_force_observer import DEFAULT_OMEGA, DriveForceObserver
from . import kinematics
from .normal_force_estimate import estimate_normal_forces
from .parameters import ControllerParameters, Flag, count, parameter, real, vector3
from .registry import register
from .rover_level import K_R0, K_RI, TERM_NAMES, WINDUP_THRESHOLD, RoverLevelController
from .signals import Signal
from .traction_optimizer import DEFAULT_TAU, DEFAULT_UPDATE_EVERY
from .wheel_level import WheelLevelController

WHEELS = range(1, 7)
SENSORS = tuple(
    [Signal(f"v_r[{k}]", "m/s") for k in (1, 2, 3)] + [Signal(f"w_r[{k}]", "rad/s") for k in (1, 2, 3)]
    + [Signal(f"rpy[{k}]", "rad") for k in (1, 2, 3)] + [Signal(f"q_b[{k}]", "rad") for k in (1, 2, 3)]
    + [Signal(f"qd_b[{k}]", "rad/s") for k in (1, 2, 3)]
    + [Signal(f"delta[{i}]", "rad") for i in WHEELS] + [Signal(f"delta_dot[{i}]", "rad/s") for i in WHEELS]
    + [Signal(f"omega[{i}]", "rad/s") for i in WHEELS]
    + [Signal("ref.v_x", "m/s"), Signal("ref.v_y", "m/s"), Signal("ref.w_z", "rad/s"),
       Signal("ref.v_x.d1", "m/s2"), Signal("ref.v_y.d1", "m/s2"), Signal("ref.w_z.d1", "rad/s2")]
    + [Signal(f"T_drive[{i}]", "N.m", "applied drive torque (input of the drive-force observer)")
       for i in WHEELS])
COMMANDS = tuple([Signal(f"T_drive_cmd[{i}]", "N.m") for i in WHEELS]
                 + [Signal(f"T_steer_cmd[{i}]", "N.m") for i in WHEELS])
_AXES = (("F_x", "N"), ("F_y", "N"), ("T_z", "N.m"))


def _diagnostic_signals() -> tuple[Signal, ...]:
    out = [Signal(f"atc2.{term}.{axis}", unit, f"(5.5) {term} term of u~*")
           for term in TERM_NAMES for axis, unit in _AXES]
    for kind, what in (("F_ls", "least-squares wheel force (4.43)"), ("F_opt", "allocated wheel force (4.45)")):
        out += [Signal(f"atc2.{kind}.{i}.{c}", "N", f"{what}, s-frame {c}") for i in WHEELS for c in "xy"]
    out += [Signal(f"atc2.rho.{k}", "N", "null-space degree of freedom (4.45)") for k in range(1, 10)]
    out += [Signal(f"atc2.zeta.{i}", "1", "traction usage |F_T|/F_N (5.6)") for i in WHEELS]
    out += [Signal(f"atc2.F_N_est.{i}", "N", "quasi-static normal force estimate (3.76)") for i in WHEELS]
    out += [Signal("atc2.rank", "1", "rank of G_a"), Signal("atc2.cond", "1", "condition number of G_a"),
            Signal("atc2.residual", "N", "allocation residual ||G_a F_T - u~*|| (4.46)")]
    out += [Signal(f"atc2.integrator_held.{axis}", "1", "anti-windup holds the integrator")
            for axis, _ in _AXES]
    out += [Signal("atc2.optimizer_failed", "1", "(4.47) failed at this tick; the last good rho kept")]
    out += [Signal(f"atc2.F_x_bias.{i}", "N", "drive-force observer: real less modelled F_c,x (0 when off)")
            for i in WHEELS]
    return tuple(out)


DIAGNOSTICS = _diagnostic_signals()


class Atc2Parameters(ControllerParameters):
    """ATC2's parameters; the defaults are the dissertation's controller (Table 5.2)."""
    optimize: Flag = parameter(True, "optimize the null-space forces rho for traction (4.47); "
                               "false allocates least squares (rho = 0)")
    update_every: count(ge=1) = parameter(DEFAULT_UPDATE_EVERY, "ticks between two solutions "
                                          "of (4.47) (N)", "1")
    rho_tau: real(ge=0) = parameter(DEFAULT_TAU, "time constant of the lag from one rho* to the "
                                    "next (0 passes rho* through)", "s")
    solver: Literal["closed-form", "scipy"] = parameter(
        "closed-form", "solver of (4.47): the closed form (the 1 kHz path) or scipy's trust-exact")
    k_r0: vector3(ge=0) = parameter(tuple(K_R0.tolist()), "output-error gain k_r,0 of (4.23) "
                                    "per axis (F_x, F_y, T_z), Table 5.2", "1/s")
    k_rI: vector3(ge=0) = parameter(tuple(K_RI.tolist()), "integrator gain k_r,I of (4.23) "
                                    "per axis (F_x, F_y, T_z), Table 5.2", "1/s2")
    windup_threshold: vector3(gt=0) = parameter(
        tuple(WINDUP_THRESHOLD.tolist()), "anti-windup: the integrator holds while desired and "
        "achieved rover force differ by more (F_x, F_y, T_z; not in the dissertation)", "N, N, N.m")
    force_filter_omega: real(gt=0) = parameter(50.0, "frequency of the wheel-force trajectory "
                                               "filter (Section 4.5)", "rad/s")
    velocity_filter_omega: real(gt=0) = parameter(50.0, "frequency of the contact-point "
                                                  "velocity differentiator (Section 4.6)", "rad/s")
    drive_force_observer: Flag = parameter(False, "correct the modelled longitudinal contact "
                                           "forces by the drive-force observer (3.27); not in "
                                           "the dissertation")
    observer_omega: real(gt=0) = parameter(DEFAULT_OMEGA, "frequency of the drive-force "
                                           "observer's filter", "rad/s")


@register("atc2")
class Atc2Controller(Controller):
    inputs = SENSORS
    outputs = COMMANDS
    diagnostics = DIAGNOSTICS
    plant_parameters = {"drive_mode": 0, "steer_mode": 0}   # torque commands
    Parameters = Atc2Parameters

    def reset(self, params: Atc2Parameters, dt: float) -> None:
        self.dt = dt
        self.rover = RoverLevelController(params.k_r0, params.k_rI,
                                          windup_threshold=params.windup_threshold)
        self.allocation = Allocation(dt, params.update_every, params.rho_tau, params.optimize,
                                     params.solver)
        self.wheels = WheelLevelController()
        self.force_filter = DerivativeFilter(params.force_filter_omega, dt)
        self.velocity_filter = DerivativeFilter(params.velocity_filter_omega, dt)
        self.observer = (DriveForceObserver(dt, params.observer_omega)
                         if params.drive_force_observer else None)
        self._bias = None
        self._u_tilde = None
        self._diagnostics = np.zeros(len(DIAGNOSTICS))

    def step(self, tick: int, u: np.ndarray) -> np.ndarray:
        v_r, w_r, rpy, q_b, qd_b = u[0:3], u[3:6], u[6:9], u[9:12], u[12:15]
        delta, delta_dot, omega = u[15:21], u[21:27], u[27:33]
        y_ref, dy_ref, T_applied = u[33:36], u[36:39], u[39:45]
        kin = kinematics.at(q_b)
        F_N = estimate_normal_forces(rpy, q_b)                                   # (3.76)
        v_c = kin.contact_velocities(np.concatenate([v_r, w_r, qd_b]))           # (3.5)
        states = np.column_stack([omega, delta, delta_dot])
        F_c = wheel_ground_model.contact_forces(omega, delta, v_c, F_N)          # (3.89), (3.90)
        if self.observer is not None:
            self._bias = self.observer.step(omega, T_applied, F_c[:, 0])         # (3.27)
            F_c[:, 0] += self._bias
        windup = self._windup_delta(delta, F_c, q_b)
        y = np.array([v_r[0], v_r[1], w_r[2]])
        u_tilde = self.rover.step(y, y_ref, dy_ref, np.concatenate([v_r, w_r, rpy]), q_b, F_N,
                                  self.dt, windup, force_map=kin.rover_force_map[:, 2::3])  # (4.23)
        F_T = self.allocation.step(u_tilde, q_b, F_N, tick)                      # (4.45)
        f, df, ddf = self.force_filter.step(F_T.reshape(6, 2))                   # Section 4.5
        vc, dvc, ddvc = self.velocity_filter.step(v_c)                          # Section 4.6
        T_drive, T_steer = self.wheels.step(f, df, ddf, states, vc, dvc, ddvc, F_N, self.dt, self._bias)
        self._u_tilde = u_tilde
        self._record(F_N)
        return np.concatenate([T_drive, T_steer])

    def _windup_delta(self, delta, F_c, q_b) -> np.ndarray | None:
        """u~* of the last tick less the rover forces the wheels achieve now (4.13), from the
        contact forces F_c (n, 2) the model (with the observer's bias) gives the measured states."""
        if self._u_tilde is None:
            return None
        achieved = wheel_ground_model.to_s_frame(delta, F_c).reshape(-1)         # (4.48)
        return self._u_tilde - allocation_matrix(q_b) @ achieved                 # (4.13)

    def _record(self, F_N: np.ndarray) -> None:
        d = self.allocation.diagnostics
        self._diagnostics = np.concatenate(
            [np.concatenate([self.rover.terms[name] for name in TERM_NAMES]), d.F_ls, d.F_T, d.rho,
             d.zeta, F_N, [d.rank, d.condition_number, d.residual],
             self.rover.integrator_held.astype(float), [float(d.optimizer_failed)],
             self._bias if self._bias is not None else np.zeros(6)])

    def diagnostic_values(self) -> np.ndarray:
        return self._diagnostics.copy()
