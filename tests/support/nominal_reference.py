"""Analytic references for the nominal scenario on the 10 deg slope (Section 5.2), independent of
the plant FMU and of the controllers' code: the quasi-static wheel forces that hold the rover
on the slope, the steering angle they need, and the ICR closed loop's tracking error.

Model (Table 5.1, Section 5.2.2, written out here rather than imported so that a changed
parameter in the plant or the controller shows up against it): the synthesis contact law
(3.85), (3.86) in the contact frame c_i of a wheel steered by delta,

    F_c,x = F_N mu_x tanh(k_vx (omega r - v_c,x)),   F_c,y = -F_N mu_y tanh(k_vy v_c,y),

mu_x = tan 28 deg, mu_y = tan 15 deg, k_vx = k_vy = 10 s/m. At constant velocity on the plane
of inclination alpha = 10 deg the tangential contact forces balance gravity's component in
the plane, so their sum per unit normal force is tan(alpha), pointing uphill; in the rover
frame, with the heading beta between rover x and the uphill direction, that is
tan(alpha) (cos beta, -sin beta). The rover starts heading uphill (+x) and turns about the
slope normal, so beta(t) is the integral of the yaw-rate reference w_z*.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import signal
from scipy.optimize import brentq, fsolve

SLOPE = math.radians(10.0)            # rad, Section 5.2.2
MU_X = math.tan(math.radians(28.0))   # (3.78), phi_S-S of Table 5.1
MU_Y = math.tan(math.radians(15.0))   # (3.79), phi_M-S of Table 5.1
K_VX = K_VY = 10.0                    # s/m, Table 5.1
ICR_K_P = 0.1                         # k_icr,P of Table 5.2
ICR_K_I = 2.0                         # 1/s, k_icr,I of Table 5.2


def holding_force(beta) -> np.ndarray:
    """Tangential force per unit normal force that holds the rover on the slope, rover frame
    (..., 2): tan(alpha) (cos beta, -sin beta)."""
    beta = np.asarray(beta, dtype=float)
    return math.tan(SLOPE) * np.stack([np.cos(beta), -np.sin(beta)], axis=-1)


def steering_angle_for_force(force: np.ndarray, v_x: float) -> float:
    """The steering angle delta in (-90, 0] deg (rad) of a wheel whose contact point moves
    straight ahead at v_x (m/s) and that delivers ``force`` = (F_x, F_y)/F_N in the
    non-steered frame s_i (4.48): with v_c,y = -v_x sin(delta), (3.86) gives
    mu_y tanh(k_vy v_x sin delta) = -F_x sin delta + F_y cos delta (the lateral component of
    the force in c_i); the drive (3.85) supplies the longitudinal one."""
    a, b = float(force[0]), float(force[1])

    def lateral(delta: float) -> float:
        return MU_Y * math.tanh(K_VY * v_x * math.sin(delta)) + a * math.sin(delta) - b * math.cos(delta)

    return brentq(lateral, -math.pi / 2, 0.0, xtol=1e-14)


def _wheel_force(offset: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Force per unit normal force (rover frame) of a wheel that ICR steers along and rolls at
    the commanded velocity velocity + offset (5.1), (5.2) while its contact point moves at
    ``velocity``."""
    u = velocity + offset
    speed = math.hypot(u[0], u[1])
    e = u / speed
    e_perp = np.array([-e[1], e[0]])
    slip = speed - velocity @ e                                    # (3.84)
    return MU_X * math.tanh(K_VX * slip) * e - MU_Y * math.tanh(K_VY * (velocity @ e_perp)) * e_perp


def icr_slip_offset(v_ref: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """The rover-velocity offset s (n, 2) (m/s) that ICR's PI (5.4) must add to the reference
    for the wheels' zero-slip commands (5.1)-(5.3) to hold the rover on the slope, quasi-static
    and for a translating rover (every wheel moves at the rover velocity v_ref (n, 2), the yaw
    rate's contribution w_z |r_i| to the wheel velocities is neglected): solves
    _wheel_force(s, v) = holding_force(beta) sample by sample, starting from the last one."""
    offsets = np.empty((len(v_ref), 2))
    guess = np.array([0.03, 0.0])
    target = holding_force(beta)
    for j, (v, f) in enumerate(zip(np.asarray(v_ref, dtype=float), target)):
        with warnings.catch_warnings():      # "not making good progress" near the solution
            warnings.simplefilter("ignore", RuntimeWarning)
            guess = fsolve(lambda s: _wheel_force(s, v) - f, guess, xtol=1e-12)
        residual = np.abs(_wheel_force(guess, v) - f).max()
        if residual > 1e-9:
            raise RuntimeError(f"no quasi-static slip offset at sample {j}: residual {residual:.1e}")
        offsets[j] = guess
    return offsets


def icr_tracking_error(t: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """e = y - y* (n, 2) of ICR's closed loop for the slip offset ``offset`` (n, 2) (m/s): with
    the velocity servos fast, y = u - s and u = y* - k_P e - k_I int e (5.4), so
    (1 + k_P) e' + k_I e = -s', i.e. E = -s S / ((1 + k_P) s + k_I); the offset's value at the
    first sample is taken as settled (the integrator holds it)."""
    loop = signal.lti([-1.0, 0.0], [1.0 + ICR_K_P, ICR_K_I])
    errors = np.empty_like(offset)
    for c in range(offset.shape[1]):
        _, errors[:, c], _ = signal.lsim(loop, offset[:, c] - offset[0, c], t)
    return errors
