"""Combined wheel-ground model of the effector controller (dissertation (3.85)-(3.90), (4.48)-(4.53)).

Per wheel i, vectorised over the wheels (leading axis n, usually 6):

* states   x = [omega, delta, delta_dot, T_omega] (n, 4): wheel rate (rad/s), steering
  angle (rad), steering rate (rad/s), drive torque (N m; a state after the dynamic
  extension (4.49));
* inputs   u = [T_omega_dot, T_delta] (n, 2): drive-torque rate (N m/s), steering torque (N m);
* contact-point velocity v_c = ^siv_ci|0 (n, 3) (3.82) in the non-steered s_i-frame (z along
  the steering axis) and its time derivatives; F_N (n,) normal forces (N), held constant.

Frames: the contact frame c_i is s_i turned by delta_i about z, ^ciR_si =
``kinematics.steering_rotations(delta)``. The output y (n, 2) is the tangential contact
force expressed in s_i (4.48), the quantity the allocation produces (4.41).

The derivatives (4.51)-(4.53) come from ``wheel_ground_generated`` (sympy, see
``controller/codegen/wheel_ground_derivatives.py``); this module evaluates (4.48) and (4.50)
directly, so the two are independent and checked against each other by the tests.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import wheel_ground_generated as gen
from .bb2_geometry import WHEEL_RADIUS
from .kinematics import steering_rotations


@dataclasses.dataclass(frozen=True)
class WheelGroundParameters:
    """Table 5.1 values; angles in rad."""

    r: float = WHEEL_RADIUS                  # m, wheel radius
    I_y: float = 5.40                        # kg m^2, drive axis inertia
    I_z: float = 2.28                        # kg m^2, steering axis inertia
    phi_SS: float = math.radians(28.0)       # sand-sand friction angle (3.78)
    phi_MS: float = math.radians(15.0)       # metal-sand friction angle (3.79)
    k_vx: float = 10.0                       # s/m, longitudinal slope of tanh (3.85)
    k_vy: float = 10.0                       # s/m, lateral slope of tanh (3.86)

    @property
    def mu_x(self) -> float:
        return math.tan(self.phi_SS)

    @property
    def mu_y(self) -> float:
        return math.tan(self.phi_MS)

    def generated_args(self) -> tuple[float, ...]:
        """(r, I_y, I_z, mu_x, mu_y, k_vx, k_vy), the trailing arguments of the generated code."""
        return self.r, self.I_y, self.I_z, self.mu_x, self.mu_y, self.k_vx, self.k_vy


DEFAULT_PARAMETERS = WheelGroundParameters()


def contact_frame_velocity(delta: np.ndarray, v_c: np.ndarray) -> np.ndarray:
    """^civ_ci|0 (n, 3) = ^ciR_si(delta) v_c (3.80)."""
    return np.einsum("nij,nj->ni", steering_rotations(np.asarray(delta, dtype=float)), v_c)


def contact_forces(omega: np.ndarray, delta: np.ndarray, v_c: np.ndarray, F_N: np.ndarray,
                   p: WheelGroundParameters = DEFAULT_PARAMETERS) -> np.ndarray:
    """[F_ci,x, F_ci,y] (n, 2) in the contact frame (3.84)-(3.86), (3.89), (3.90)."""
    v = contact_frame_velocity(delta, v_c)
    slip = omega * p.r - v[:, 0]                                            # (3.84)
    return np.stack([F_N * p.mu_x * np.tanh(p.k_vx * slip),               # (3.85)
                     -F_N * p.mu_y * np.tanh(p.k_vy * v[:, 1])], axis=1)   # (3.86)


def output(x: np.ndarray, v_c: np.ndarray, F_N: np.ndarray,
           p: WheelGroundParameters = DEFAULT_PARAMETERS) -> np.ndarray:
    """y (n, 2) of (4.48): the contact forces rotated into s_i, ^siR_ci = (^ciR_si)^T."""
    F_c = contact_forces(x[:, 0], x[:, 1], v_c, F_N, p)
    R_sc = steering_rotations(x[:, 1])[:, :2, :2].transpose(0, 2, 1)
    return np.einsum("nij,nj->ni", R_sc, F_c)


def dynamics(x: np.ndarray, u: np.ndarray, v_c: np.ndarray, F_N: np.ndarray,
             p: WheelGroundParameters = DEFAULT_PARAMETERS) -> np.ndarray:
    """x_dot (n, 4) of the extended wheel-ground dynamics (4.50)."""
    F_cx = contact_forces(x[:, 0], x[:, 1], v_c, F_N, p)[:, 0]
    return np.stack([(x[:, 3] - p.r * F_cx) / p.I_y,   # omega_dot
                     x[:, 2],                           # delta_dot
                     u[:, 1] / p.I_z,                   # delta_ddot
                     u[:, 0]], axis=1)                  # T_omega_dot


def output_dot(x: np.ndarray, v_c: np.ndarray, dv_c: np.ndarray, F_N: np.ndarray,
               p: WheelGroundParameters = DEFAULT_PARAMETERS) -> np.ndarray:
    """y_dot (n, 2) of (4.51) (generated); independent of u (L_B h = 0)."""
    return gen.output_dot(x[:, 0], x[:, 1], x[:, 2], x[:, 3], v_c[:, 0], v_c[:, 1],
                          dv_c[:, 0], dv_c[:, 1], F_N, p.r, p.I_y, p.mu_x, p.mu_y, p.k_vx, p.k_vy)


def linearization(x: np.ndarray, v_c: np.ndarray, dv_c: np.ndarray, ddv_c: np.ndarray,
                  F_N: np.ndarray, p: WheelGroundParameters = DEFAULT_PARAMETERS):
    """(y (n, 2), y_dot (n, 2), w (n, 2), V (n, 2, 2)) with y_ddot = w + V u (4.48), (4.51)-(4.53)."""
    return gen.linearization(x[:, 0], x[:, 1], x[:, 2], x[:, 3], v_c[:, 0], v_c[:, 1],
                             dv_c[:, 0], dv_c[:, 1], ddv_c[:, 0], ddv_c[:, 1], F_N,
                             *p.generated_args())


def output_ddot(x: np.ndarray, u: np.ndarray, v_c: np.ndarray, dv_c: np.ndarray,
                ddv_c: np.ndarray, F_N: np.ndarray,
                p: WheelGroundParameters = DEFAULT_PARAMETERS) -> np.ndarray:
    """y_ddot (n, 2) = w + V u of (4.52), (4.53)."""
    _, _, w, V = linearization(x, v_c, dv_c, ddv_c, F_N, p)
    return w + np.einsum("nij,nj->ni", V, u)
