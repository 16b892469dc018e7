"""Independent scipy reference of the single-wheel rig, written from the dissertation.

The same physics as ``fmus/modelica/SingleWheelRig.mo``, implemented afresh
in numpy and integrated with ``scipy.integrate.solve_ivp`` (DOP853, rtol = atol
= 1e-12) so that the FMU (rumoca C code, post-processing, RK4 runtime) is
checked against code that shares nothing with it.

Frames: x forward, z up. State ``(x, z, vx, vz, omega, xi)``: wheel-centre
position (m) and velocity (m/s), wheel rate (rad/s), servo integrator (rad).
Inputs are held constant over each communication step (zero-order hold), as
the FMU sees them.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp


@dataclasses.dataclass(frozen=True)
class RigParameters:
    r_wheel: float = 0.125        # m
    m_load: float = 16.67         # kg
    I_drive: float = 5.40         # kg m^2
    g: float = 9.81               # m/s^2
    k_s: float = 1e5              # N/m
    k_d: float = 6324.56          # N s/m
    phi_SS: float = np.deg2rad(28.0)  # rad
    k_vx: float = 10.0            # s/m
    alpha: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad, slope before/between/after kinks
    x_kink: tuple[float, float] = (1e3, 2e3)             # m
    w_kink: float = 0.02          # m
    drive_mode: int = 0           # 0 torque input, 1 PI rate servo
    K_p: float = 200.0            # N m s/rad
    K_i: float = 400.0            # N m/rad
    T_max: float = 30.0           # N m

    @classmethod
    def from_fmu_parameters(cls, values: dict[str, float]) -> "RigParameters":
        """The reference parameters for a dict of FMU parameter values."""
        simple = {k: v for k, v in values.items() if k in {f.name for f in dataclasses.fields(cls)}}
        if "drive_mode" in simple:
            simple["drive_mode"] = int(simple["drive_mode"])
        alpha = tuple(values.get(f"alpha_{i}", 0.0) for i in range(3))
        x_kink = (values.get("x_kink1", 1e3), values.get("x_kink2", 2e3))
        return cls(**simple, alpha=alpha, x_kink=x_kink)


def ground(p: RigParameters, x: float) -> tuple[float, float]:
    """Height z_g(x) (m) and slope dz_g/dx of the profile with two rounded kinks.

    The slope blends tan(alpha_i) with logistic steps 0.5*(1 + tanh(s/w)); the
    height is its exact antiderivative, using log(cosh(u)) = logaddexp(u, -u) - log 2.
    """
    t0, t1, t2 = np.tan(p.alpha)
    w = p.w_kink
    height, slope = t0 * x, t0
    for jump, xk in ((t1 - t0, p.x_kink[0]), (t2 - t1, p.x_kink[1])):
        s = x - xk
        slope += jump * 0.5 * (1.0 + np.tanh(s / w))
        height += jump * 0.5 * (s + w * np.logaddexp(s / w, -s / w))
    return height, slope


def equilibrium_height(p: RigParameters, x_start: float = 0.0) -> float:
    """Start height of the wheel centre: rim on the ground less m*g/k_s (m)."""
    return ground(p, x_start)[0] + p.r_wheel - p.m_load * p.g / p.k_s


def contact(p: RigParameters, state: np.ndarray) -> dict[str, float]:
    """Contact quantities of the synthesis model at one state."""
    x, z, vx, vz, omega, xi = state
    z_g, slope = ground(p, x)
    beta = np.arctan(slope)
    d = np.cos(beta) * (z_g - (z - p.r_wheel))                    # (3.67)
    d_dot = np.cos(beta) * (slope * vx - vz)                      # (3.68)
    F_N = max(0.0, p.k_s * d + p.k_d * d_dot) if d > 0 else 0.0   # (3.69), no adhesion
    v_t = vx * np.cos(beta) + vz * np.sin(beta)
    v_sl = omega * p.r_wheel - v_t                                # (3.84)
    F_x = F_N * np.tan(p.phi_SS) * np.tanh(p.k_vx * v_sl)         # (3.85)
    return dict(z_ground=z_g, beta=beta, sinkage=d, F_N=F_N, F_x=F_x, v_sl=v_sl)


def drive_torque(p: RigParameters, state: np.ndarray, T_cmd: float, omega_cmd: float) -> float:
    """Torque input or PI rate servo, limited to +-T_max (N m)."""
    omega, xi = state[4], state[5]
    wanted = p.K_p * (omega_cmd - omega) + p.K_i * xi if p.drive_mode == 1 else T_cmd
    return float(np.clip(wanted, -p.T_max, p.T_max))


def derivatives(p: RigParameters, state: np.ndarray, T_cmd: float, omega_cmd: float,
                F_resist: float) -> np.ndarray:
    """Carriage and wheel dynamics: Newton in x and z, the drive axis (3.27)."""
    c = contact(p, state)
    cb, sb = np.cos(c["beta"]), np.sin(c["beta"])
    T = drive_torque(p, state, T_cmd, omega_cmd)
    return np.array([
        state[2],
        state[3],
        (c["F_x"] * cb - c["F_N"] * sb - F_resist) / p.m_load,
        (c["F_x"] * sb + c["F_N"] * cb) / p.m_load - p.g,
        (T - p.r_wheel * c["F_x"]) / p.I_drive,
        omega_cmd - state[4],
    ])


def simulate(p: RigParameters, initial: np.ndarray, n_ticks: int, step_size: float,
             inputs: Callable[[int], tuple[float, float, float]]) -> np.ndarray:
    """States at the ticks 0..n_ticks (rows), inputs ``(T_cmd, omega_cmd, F_resist)``."""
    return integrate_held(lambda y, held: derivatives(p, y, *held), initial, n_ticks,
                          step_size, inputs)


def integrate_held(rhs: Callable[[np.ndarray, tuple], np.ndarray], initial: np.ndarray,
                   n_ticks: int, step_size: float, inputs: Callable[[int], tuple],
                   method: str = "DOP853", rtol: float = 1e-12, atol: float = 1e-12) -> np.ndarray:
    """States at ticks 0..n_ticks of y' = rhs(y, inputs(tick)), inputs held over each tick.

    ``inputs(tick)`` is held over ``[tick, tick + 1) * step_size``; the
    integration restarts only where the inputs change, so the solver steps freely
    within each constant stretch and reports the ticks by dense output.
    """
    held = [inputs(k) for k in range(n_ticks)]
    states = np.empty((n_ticks + 1, len(initial)))
    states[0] = initial
    start = 0
    while start < n_ticks:
        end = start + 1
        while end < n_ticks and held[end] == held[start]:
            end += 1
        ticks = np.arange(start, end + 1)
        solution = solve_ivp(lambda t, y: rhs(y, held[start]),
                             (start * step_size, end * step_size), states[start],
                             method=method, rtol=rtol, atol=atol, t_eval=ticks * step_size)
        if not solution.success:
            raise RuntimeError(solution.message)
        states[start + 1:end + 1] = solution.y.T[1:]
        start = end
    return states
