"""Independent numpy/scipy reference of the rig's soil contact models, from the dissertation.

TerRA (Section 3.6.2, (3.41)-(3.66)) and the Bekker-Wong model (Section 3.5.2,
(3.32)-(3.40)) on the single-wheel rig of ``single_wheel_rig_reference``,
written afresh from the equations so that ``fmus/modelica/TerRA.mo``,
``fmus/modelica/BekkerWong.mo`` and their use in ``SingleWheelRig.mo`` are
checked against code that shares nothing with them but the equations and the
documented regularizations.

State ``(x, z, vx, vz, omega, xi, d_nEff, d_peak, j_m, x_m, s_res)``: the six
rig states of ``single_wheel_rig_reference`` and the five TerRA states
(non-effective sinkage, peak sinkage, shear length, shear-point position,
resistance PI integrator). Bekker-Wong has no soil state; its five extra
states stay at zero.

The Bekker-Wong patch integrals are evaluated here with ``scipy.integrate.quad``
(``bekker_forces``, the reference of the quadrature) or with numpy's own
Gauss-Legendre nodes (``bekker_forces_gauss``, fast enough for a time
integration).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
from scipy.integrate import quad

from support import single_wheel_rig_reference as rig

STATES = ("x", "z", "vx", "vz", "omega", "xi", "d_nEff", "d_peak", "j_m", "x_m", "s_res")


@dataclasses.dataclass(frozen=True)
class TerraParameters:
    """The loose-sand TerRA set of ``fmus/modelica/SingleWheelRig.mo`` (reasons there)."""
    b_wheel: float = 0.12            # m, wheel width
    k_s: float = 58394.0             # N/m^k_exp, virgin (peak) curve (3.44)
    k_exp: float = 1.6               # 1
    k_el: float = 2e5                # N/m, elastic layer (3.45), (3.47)
    k_d: float = 0.2                 # 1, damping ratio (3.48)
    phi: float = np.deg2rad(28.0)    # rad
    coh: float = 0.0                 # Pa
    rho: float = 1500.0              # kg/m^3
    k_j: float = 0.04                # m
    T_xm: float = 1.0                # s, (3.62)
    k_v: float = 0.005               # m/s, (3.66)
    k_sls_max: float = 0.15          # 1, (3.51)
    k_sls_0: float = 0.08            # m
    k_sls_exp: float = 1.0           # 1
    b_res: float = 1.0               # m, width of (3.64)
    k_P: float = 20.0                # s/m, (3.65)
    k_I: float = 10.0                # 1/s
    k_aw: float = 1.0                # 1
    T_peak: float = 0.005            # s, drift correction of the peak tracking
    d_guard: float = 1e-4            # m, d_nEff floor of (3.58)
    v_min: float = 1e-4              # m/s, slip-velocity floor of (3.62)
    l_min: float = 1e-3              # m, contact-length floor
    F_ramp: float = 10.0             # N, spring force over which the damping of (3.48) sets in

    @classmethod
    def from_fmu_parameters(cls, values: dict[str, float]) -> "TerraParameters":
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k[len("terra_"):]: v for k, v in values.items()
                      if k.startswith("terra_") and k[len("terra_"):] in names})


@dataclasses.dataclass(frozen=True)
class BekkerParameters:
    """Wong's dry sand (LLL) set of ``SingleWheelRig.mo`` (reasons there)."""
    b_wheel: float = 0.12            # m
    n: float = 1.1                   # 1, (3.32)
    k_c: float = 990.0               # N/m^(n+1)
    k_phi: float = 1528430.0         # N/m^(n+2)
    coh: float = 1040.0              # Pa, (3.33)
    phi: float = np.deg2rad(28.0)    # rad
    k_j: float = 0.025               # m, (3.34)
    d_damp: float = 800.0            # N s/m, vertical damping
    v_eps: float = 0.005             # m/s, regularization speed
    F_ramp: float = 10.0             # N, normal force over which the damper sets in

    @classmethod
    def from_fmu_parameters(cls, values: dict[str, float]) -> "BekkerParameters":
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k[len("bw_"):]: v for k, v in values.items()
                      if k.startswith("bw_") and k[len("bw_"):] in names})


# --------------------------------------------------------------------- TerRA

def terra_quantities(p: rig.RigParameters, s: TerraParameters, state: np.ndarray) -> dict:
    """All TerRA quantities at one state (forces on the wheel, positive along +tangent/+normal)."""
    x, z, vx, vz, omega, xi, d_nEff, d_peak, j_m, x_m, s_res = state
    z_g, slope = rig.ground(p, x)
    beta = np.arctan(slope)
    d = np.cos(beta) * (z_g - (z - p.r_wheel))                     # (3.67)
    d_dot = np.cos(beta) * (slope * vx - vz)
    v_t = vx * np.cos(beta) + vz * np.sin(beta)                    # v_c|0,x
    v_sl = omega * p.r_wheel - v_t                                 # (3.50)

    d_eff = d - d_nEff                                             # (3.41)
    top = max(d_peak, d_eff)
    F_peak = s.k_s * max(top, 0.0) ** s.k_exp                      # (3.44)
    delta_el = F_peak / s.k_el                                     # (3.47)
    d_pl = top - delta_el                                          # (3.46)
    F_spring = max(s.k_el * (d_eff - d_pl), 0.0)                   # (3.45)
    contact = F_spring > 0.0

    # slip-sinkage (3.51)
    k_sls = s.k_sls_max * (max(s.k_sls_0 - d, 0.0) / s.k_sls_0) ** s.k_sls_exp
    d_sls = k_sls * abs(v_sl) if contact else 0.0
    # outward sinkage rate (3.52)-(3.57)
    d_star = (p.m_load * p.g / s.k_s) ** (1.0 / s.k_exp)           # (3.52)
    dc = min(max(d, 0.0), p.r_wheel)
    length = 2.0 * np.sqrt(2.0 * p.r_wheel * dc - dc * dc)         # (3.55)
    phi_G = s.phi - beta                                           # (3.54)
    d_out = min(max(d - d_star, 0.0) / (0.5 * max(length, s.l_min)),
                max(np.tan(phi_G), 0.0)) * abs(v_t)                # (3.53)
    d_out_peak = min(max((d_peak - d_eff) / max(delta_el, 1e-12), 0.0), 1.0) * d_out  # (3.57)
    d_out_nEff = (d_out - d_out_peak) * min(max(d_nEff, 0.0) / s.d_guard, 1.0)       # (3.56)
    d_nEff_dot = d_sls - d_out_nEff                                # (3.58)
    d_eff_dot = d_dot - d_nEff_dot                                 # (3.42)
    if d_eff >= d_peak:                                            # (3.43), (3.59)
        d_peak_dot = max(d_eff_dot, 0.0) + (d_eff - d_peak) / s.T_peak
    else:
        d_peak_dot = -d_out_peak

    ramp = min(F_spring / s.F_ramp, 1.0)                          # contact onset of (3.48)
    F_damp = ramp * s.k_d * 2.0 * np.sqrt(s.k_s * p.m_load) * max(d_eff_dot, 0.0)  # (3.48)
    F_N = max(F_spring + F_damp, 0.0)                              # (3.49)

    # traction (3.60)-(3.63)
    j_m_dot = v_sl if contact else 0.0                             # (3.61)
    v_sl_reg = max(v_sl, s.v_min) if v_sl >= 0 else min(v_sl, -s.v_min)
    x_m_dot = (max(v_t * j_m / v_sl_reg, 0.0) - x_m) / s.T_xm       # (3.62)
    x_e = max(length, s.l_min)
    F_tr = (F_N * np.tan(s.phi) + s.coh * s.b_wheel * length) * traction_fraction(j_m, x_m, x_e, s.k_j)
    # resistance (3.64)-(3.66)
    K_p = np.tan(np.pi / 4 + s.phi / 2)
    dr = max(d, 0.0)
    F_res_max = s.b_res * (0.5 * s.rho * p.g * dr * dr * K_p ** 2 + 2.0 * s.coh * dr * K_p)  # (3.64)
    F_res_pi = s.k_P * (v_t * F_res_max + s.k_I * s_res)           # (3.65)
    F_res = min(max(F_res_pi, -F_res_max), F_res_max)
    s_res_dot = v_t * F_res_max - (F_res_pi - F_res) / (s.k_P * s.k_aw)
    F_x = F_tr * np.tanh(v_sl / s.k_v) - F_res                     # (3.66), force on the wheel

    return dict(z_ground=z_g, beta=beta, sinkage=d, F_N=F_N, F_x=F_x, v_sl=v_sl,
                d_eff=d_eff, d_nEff=d_nEff, d_pl=d_pl, d_peak=d_peak, d_star=d_star,
                F_tr=F_tr, F_res_max=F_res_max, F_res=F_res, torque=p.r_wheel * F_x,
                rates=np.array([d_nEff_dot, d_peak_dot, j_m_dot, x_m_dot, s_res_dot]))


def traction_fraction(j_m: float, x_m: float, x_e: float, k_j: float) -> float:
    """(3.63) divided by w*tau_max*x_e: the mean of 1 - exp(-j/k_j) over the patch [0, x_e].

    j(x) rises linearly from 0 at the soil entry to |j_m| at x_m and stays there
    (Figure 3.7). Integrated exactly (the printed second case of (3.63) has a sign
    slip at its last term, -exp(-j_m/k_j) for +exp(-j_m/k_j); this is the value
    continuous at x_m = x_e).
    """
    ja = abs(j_m)
    if x_m > x_e:
        u = ja * x_e / (x_m * k_j)
        return 1.0 - _g(u)
    u = ja / k_j
    return (1.0 - np.exp(-u)) + (x_m / x_e) * (np.exp(-u) - _g(u))


def _g(u: float) -> float:
    """(1 - exp(-u))/u, 1 at u = 0."""
    return 1.0 - u / 2.0 + u * u / 6.0 if u < 1e-6 else -np.expm1(-u) / u


# --------------------------------------------------------------- Bekker-Wong

def bekker_integrands(s: BekkerParameters, r: float, d0: float, i_slip: float):
    """sigma(zeta), tau(zeta) of (3.32)-(3.34), (3.36), (3.40), as printed, and the entry angle."""
    zeta0 = np.arccos(1.0 - min(d0, r) / r)

    def sigma(zeta):
        depth = max(d0 - r * (1.0 - np.cos(zeta)), 0.0)                    # (3.36)
        return (s.k_c / s.b_wheel + s.k_phi) * depth ** s.n                # (3.32)

    def tau(zeta):
        j = r * ((zeta0 - zeta) - (1.0 - i_slip) * (np.sin(zeta0) - np.sin(zeta)))  # (3.40)
        return np.sign(j) * (s.coh + sigma(zeta) * np.tan(s.phi)) * (1.0 - np.exp(-abs(j) / s.k_j))  # (3.33), (3.34)

    return zeta0, sigma, tau


def bekker_forces(s: BekkerParameters, r: float, d0: float, i_slip: float,
                  shear: bool = True) -> tuple[float, float]:
    """(F_z, F_x) of (3.35) by scipy.integrate.quad (driving, moving forward); shear=False
    sets tau = 0 (a wheel at rest, the static sinkage of Section 3.5.2)."""
    if d0 <= 0.0:
        return 0.0, 0.0
    zeta0, sigma, tau_of = bekker_integrands(s, r, d0, i_slip)
    tau = tau_of if shear else (lambda zeta: 0.0)
    opts = dict(epsabs=0.0, epsrel=1e-12, limit=200)
    F_z = r * s.b_wheel * quad(lambda q: sigma(q) * np.cos(q) + tau(q) * np.sin(q), 0.0, zeta0, **opts)[0]
    F_x = r * s.b_wheel * quad(lambda q: -sigma(q) * np.sin(q) + tau(q) * np.cos(q), 0.0, zeta0, **opts)[0]
    return F_z, F_x


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)


def bekker_forces_gauss(s: BekkerParameters, r: float, d0: float, i_slip: float,
                        roll: float, travel: float) -> tuple[float, float, float]:
    """(F_z, F_x, shear moment / r) with numpy's 16-point Gauss-Legendre rule, regularized.

    roll in [-1, 1] scales the rolling part of the shear length, travel in
    [-1, 1] the compaction term (both 1 when driving forward; see the model).
    """
    if d0 <= 0.0:
        return 0.0, 0.0, 0.0
    d0 = min(d0, r)
    zeta0 = np.arccos(1.0 - d0 / r)
    q = 0.5 * zeta0 * (_GL_NODES + 1.0)
    w = 0.5 * zeta0 * _GL_WEIGHTS
    depth = np.maximum(d0 - r * (1.0 - np.cos(q)), 0.0)
    sig = (s.k_c / s.b_wheel + s.k_phi) * depth ** s.n
    j = roll * r * ((zeta0 - q) - (np.sin(zeta0) - np.sin(q))) + i_slip * r * (np.sin(zeta0) - np.sin(q))
    tau = np.sign(j) * (s.coh + sig * np.tan(s.phi)) * (-np.expm1(-np.abs(j) / s.k_j))
    rb = r * s.b_wheel
    F_z = rb * np.sum(w * (sig * np.cos(q) + tau * np.sin(q)))
    F_x = rb * np.sum(w * (-travel * sig * np.sin(q) + tau * np.cos(q)))
    M = rb * np.sum(w * tau)
    return F_z, F_x, M


def bekker_quantities(p: rig.RigParameters, s: BekkerParameters, state: np.ndarray) -> dict:
    x, z, vx, vz, omega = state[:5]
    z_g, slope = rig.ground(p, x)
    beta = np.arctan(slope)
    d = np.cos(beta) * (z_g - (z - p.r_wheel))
    d_dot = np.cos(beta) * (slope * vx - vz)
    v_t = vx * np.cos(beta) + vz * np.sin(beta)
    rim = omega * p.r_wheel
    v_sl = rim - v_t
    i_slip = min(max(v_sl / max(abs(rim), abs(v_t), s.v_eps), -1.0), 1.0)   # (3.38)
    roll = np.tanh(rim / s.v_eps)
    travel = np.tanh(v_t / s.v_eps)
    F_z, F_x, M = bekker_forces_gauss(s, p.r_wheel, d, i_slip, roll, travel)
    F_N = max(F_z + min(F_z / s.F_ramp, 1.0) * s.d_damp * d_dot, 0.0) if d > 0 else 0.0
    return dict(z_ground=z_g, beta=beta, sinkage=d, F_N=F_N, F_x=F_x, v_sl=v_sl,
                i_slip=i_slip, torque=p.r_wheel * M, rates=np.zeros(5))


# ------------------------------------------------------------------ the rig

def quantities(p: rig.RigParameters, soil, state: np.ndarray) -> dict:
    return (terra_quantities if isinstance(soil, TerraParameters) else bekker_quantities)(p, soil, state)


def derivatives(p: rig.RigParameters, soil, state: np.ndarray, T_cmd: float, omega_cmd: float,
                F_resist: float) -> np.ndarray:
    q = quantities(p, soil, state)
    cb, sb = np.cos(q["beta"]), np.sin(q["beta"])
    T = rig.drive_torque(p, state, T_cmd, omega_cmd)
    return np.concatenate([[
        state[2],
        state[3],
        (q["F_x"] * cb - q["F_N"] * sb - F_resist) / p.m_load,
        (q["F_x"] * sb + q["F_N"] * cb) / p.m_load - p.g,
        (T - q["torque"]) / p.I_drive,
        omega_cmd - state[4],
    ], q["rates"]])


def start_state(p: rig.RigParameters, x_start: float = 0.0, h_drop: float = 0.0) -> np.ndarray:
    """Released at rest with the rim h_drop above the ground (the soil models' start)."""
    state = np.zeros(len(STATES))
    state[0] = x_start
    state[1] = rig.ground(p, x_start)[0] + p.r_wheel + h_drop
    return state


def simulate(p: rig.RigParameters, soil, initial: np.ndarray, n_ticks: int, step_size: float,
             inputs: Callable[[int], tuple[float, float, float]], rtol: float = 1e-10,
             atol: float = 1e-12, method: str = "DOP853") -> np.ndarray:
    """States at ticks 0..n_ticks, inputs held over each tick (as single_wheel_rig_reference)."""
    return rig.integrate_held(lambda y, held: derivatives(p, soil, y, *held), initial, n_ticks,
                              step_size, inputs, method=method, rtol=rtol, atol=atol)


def rk4(p: rig.RigParameters, soil, initial: np.ndarray, n_ticks: int, step_size: float,
        inputs: Callable[[int], tuple[float, float, float]], substeps: int = 4) -> np.ndarray:
    """Fixed-step RK4 (for tuning runs; the tests compare against ``simulate``)."""
    states = np.empty((n_ticks + 1, len(initial)))
    states[0] = y = np.array(initial, dtype=float)
    h = step_size / substeps
    for k in range(n_ticks):
        u = inputs(k)
        f = lambda y: derivatives(p, soil, y, *u)
        for _ in range(substeps):
            k1 = f(y)
            k2 = f(y + 0.5 * h * k1)
            k3 = f(y + 0.5 * h * k2)
            k4 = f(y + h * k3)
            y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        states[k + 1] = y
    return states
