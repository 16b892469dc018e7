"""Independent references for the SCM tests: the Bekker-Wong rigid-wheel model by
scipy quadrature, and a single-wheel test rig integrated with classic RK4 that
drives ``fmus.scm.binding`` through its evaluate/commit contract.

Bekker-Wong (dissertation Section 3.5.2), rim angle zeta measured from the
deepest point, positive towards the front:
    d(zeta)   = d_0 - r (1 - cos zeta)                                 (3.36)
    sigma     = (k_c/b + k_phi) d^n                                    (3.32)
    j(zeta)   = r ((zeta_0 - zeta) - (1 - i)(sin zeta_0 - sin zeta))   (3.40)
    tau       = (c + sigma tan phi)(1 - exp(-j/k))                     (3.33), (3.34)
    [F_z, F_x] = r b int [[cos, sin], [-sin, cos]] [sigma, tau] dzeta  (3.35)
    M_y (soil on wheel, about the axle) = -r^2 b int tau dzeta
A rolling wheel's patch is the front [0, zeta_0] as printed; a wheel pressed
vertically into the soil (static, no shear) has the symmetric patch
[-zeta_0, zeta_0].

Rig frames: inertial, z up; the wheel travels along +x with its spin axis +y,
so rolling forward is omega_y > 0 and the wheel's rim speed is omega_y r.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq

from fmus.scm.binding import Soil, Terrain, WheelState


def _sigma(zeta, d0, r, b, soil: Soil):
    depth = d0 - r * (1.0 - math.cos(zeta))                              # (3.36)
    return soil.bekker_modulus(b) * depth ** soil.n if depth > 0.0 else 0.0   # (3.32)


def entry_angle(d0: float, r: float) -> float:
    """zeta_0 with d(zeta_0) = 0 in (3.36)."""
    return math.acos(1.0 - d0 / r)


def static_load(d0: float, r: float, b: float, soil: Soil) -> float:
    """Vertical load [N] carried at sinkage d0 by a wheel pressed vertically:
    first row of (3.35) with tau = 0 over the symmetric patch."""
    z0 = entry_angle(d0, r)
    val, _ = quad(lambda z: _sigma(z, d0, r, b, soil) * math.cos(z), -z0, z0,
                  epsabs=0.0, epsrel=1e-11)
    return r * b * val


def static_sinkage(load: float, r: float, b: float, soil: Soil) -> float:
    """Sinkage d0 [m] of a wheel pressed vertically by `load` [N]."""
    return brentq(lambda d: static_load(d, r, b, soil) - load, 1e-6, 0.9 * r, xtol=1e-14)


def shear_length_rim(z, z0, slip, r):
    """(3.40): slip displacement of the rim point at zeta since it entered at zeta_0."""
    return r * ((z0 - z) - (1.0 - slip) * (math.sin(z0) - math.sin(z)))


def shear_length_node(z, z0, slip, r):
    """Shear displacement of the soil node under the rim point zeta, in a soil
    that moves only vertically (SCM's 2.5D grid, scm.h): the rim slides over
    the node at omega r - v/cos(zeta) along its rotation (the rim speed minus
    the tangential part of the soil surface's descent v tan(zeta)), and the node
    passes from zeta_0 to zeta in dt = r cos(zeta) dzeta / v, so
    j = int (omega r - v/cos) r cos / v dzeta = r ((sin zeta_0 - sin zeta)/(1 - i) - (zeta_0 - zeta))."""
    return r * ((math.sin(z0) - math.sin(z)) / (1.0 - slip) - (z0 - z))


def rolling_forces(d0: float, slip: float, r: float, b: float, soil: Soil,
                   shear_length=shear_length_rim, elastic_rear: bool = False):
    """(F_z, F_x, M_y) [N, N, N.m] of (3.35) on a wheel rolling forward at slip
    i = 1 - v/(omega r) (3.38) with maximum sinkage d0; shear length (3.40) as
    printed, or shear_length_node for the soil node's.

    elastic_rear adds the rear of the patch that an elasto-plastic soil of
    stiffness K (SCM's node law) has and (3.35) lacks: behind the deepest point
    the soil was compacted to sigma_B(d0) at the depth d0 and unloads
    elastically as the rim rises, sigma(zeta) = sigma_B(d0) - K r (1 - cos zeta)
    for zeta from 0 back to the angle where it vanishes."""
    z0 = entry_angle(d0, r)
    tan_phi = math.tan(soil.phi)
    k_b = soil.bekker_modulus(b)
    if elastic_rear:
        z_rear = -math.acos(1.0 - k_b * d0 ** soil.n / (soil.K_elastic * r))

        def sigma(z):
            if z >= 0.0:
                return _sigma(z, d0, r, b, soil)
            return max(k_b * d0 ** soil.n - soil.K_elastic * r * (1.0 - math.cos(z)), 0.0)
    else:
        z_rear = 0.0

        def sigma(z):
            return _sigma(z, d0, r, b, soil)

    def tau(z):
        j = shear_length(z, z0, slip, r)
        t = (soil.cohesion + sigma(z) * tan_phi) * (1.0 - math.exp(-abs(j) / soil.k_janosi))
        return math.copysign(t, j)

    opts = dict(epsabs=0.0, epsrel=1e-10, limit=200)
    parts = [(0.0, z0)] + ([(z_rear, 0.0)] if elastic_rear else [])
    fz = sum(quad(lambda z: sigma(z) * math.cos(z) + tau(z) * math.sin(z), a, c, **opts)[0] for a, c in parts)
    fx = sum(quad(lambda z: -sigma(z) * math.sin(z) + tau(z) * math.cos(z), a, c, **opts)[0] for a, c in parts)
    m = sum(quad(tau, a, c, **opts)[0] for a, c in parts)
    return r * b * fz, r * b * fx, -r * r * b * m


def rolling_state(load: float, slip: float, r: float, b: float, soil: Soil,
                  shear_length=shear_length_rim, elastic_rear: bool = False):
    """(d0, F_x, M_y) of the wheel rolling at slip under `load` (F_z = load)."""
    def fz(d):
        return rolling_forces(d, slip, r, b, soil, shear_length, elastic_rear)[0] - load
    d0 = brentq(fz, 1e-5, 0.9 * r, xtol=1e-13)
    _, fx, my = rolling_forces(d0, slip, r, b, soil, shear_length, elastic_rear)
    return d0, fx, my


@dataclasses.dataclass
class RigRun:
    """Time series of a rig run, sampled at the step ends (the commits' wrenches)."""

    t: np.ndarray        # s
    x: np.ndarray        # m, centre
    z: np.ndarray        # m, centre
    vz: np.ndarray       # m/s
    force: np.ndarray    # N, (n, 3), soil on wheel
    torque: np.ndarray   # N.m, (n, 3), about the centre
    sinkage: np.ndarray  # m, max h_ref - z_low of the patch


def run_rig(terrain: Terrain, *, mass: float, load: float, t_end: float, dt: float,
            x0: float = 0.0, z0: float, v_x: float | None, omega_y: float,
            damper: float, wheel: int = 0, angle0: float = 0.0, t0: float = 0.0) -> RigRun:
    """Single-wheel rig: the carriage (mass [kg]) presses the wheel with `load` [N]
    and is damped vertically by `damper` [N.s/m] against the inertial frame (no
    force at a steady height, so steady states are those of the soil alone).
    With v_x given the carriage travels at v_x [m/s] (a testbed's speed
    control), else x is free (m x'' = F_x). The wheel turns at omega_y [rad/s];
    its angle is angle0 + omega_y (t - t0), t from t0 (at or after the terrain's
    last commit). Classic RK4 with fixed step dt: the soil is evaluated at the
    stage points k2, k3, k4 and committed once at each step's end; the commit's
    wrench is the next step's k1, as the FMU runtime will do."""
    n = int(round(t_end / dt))
    y = np.array([x0, z0, v_x if v_x is not None else 0.0, 0.0])

    def state(t, y):
        return WheelState(centre=(y[0], 0.0, y[1]), axis=(0.0, 1.0, 0.0),
                          angle=angle0 + omega_y * (t - t0), velocity=(y[2], 0.0, y[3]),
                          omega=(0.0, omega_y, 0.0))

    def rates(y, w):
        ax = 0.0 if v_x is not None else w.force[0] / mass
        az = (w.force[2] - load - damper * y[3]) / mass
        return np.array([y[2], y[3], ax, az])

    def deriv(t, y):
        w = terrain.evaluate(wheel, state(t, y), t)
        return rates(y, w), w

    ts, xs, zs, vzs, fs, ms, ss = [], [], [], [], [], [], []
    t = t0
    k1, _ = deriv(t, y)
    for step in range(n):
        k2, _ = deriv(t + 0.5 * dt, y + 0.5 * dt * k1)
        k3, _ = deriv(t + 0.5 * dt, y + 0.5 * dt * k2)
        k4, _ = deriv(t + dt, y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = t0 + (step + 1) * dt
        (w,) = terrain.commit([state(t, y)], t)   # the wrench at (t, y) before the commit
        k1 = rates(y, w)
        ts.append(t)
        xs.append(y[0])
        zs.append(y[1])
        vzs.append(y[3])
        fs.append(w.force)
        ms.append(w.torque)
        ss.append(w.sinkage)
    return RigRun(np.array(ts), np.array(xs), np.array(zs), np.array(vzs), np.array(fs),
                  np.array(ms), np.array(ss))
