"""The rover-level reference trajectory y* = (v_x*, v_y*, w_z*) and its derivatives.

The raw trajectory is a sequence of steps (values held from given times). Each
channel passes through four identical first-order lags with time constant tau,

    G(s) = 1 / (tau*s + 1)**4,

so y* is three times continuously differentiable and its fourth derivative is
bounded (the dissertation's 4th-order trajectory filter, Figure 5.2b;
``thesis-scenarios.md`` reconstructs tau = 2 s). The filter is discretized
exactly for a raw input held over each tick (zero-order hold, matrix
exponential), and the derivatives are read exactly off the filter state:
y*^(n) = C A^n x + C A^(n-1) B u, where only n = 4 has an input term.

The state starts at rest (zero); before the first step the raw value is zero.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np
from scipy.linalg import expm

from controller.signals import Signal

CHANNELS = ("v_x", "v_y", "w_z")
CHANNEL_UNITS = {"v_x": ("m", "s"), "v_y": ("m", "s"), "w_z": ("rad", "s")}
FILTER_ORDER = 4
DERIVATIVES = 4  # y*, dy*, ..., d4y*


@dataclasses.dataclass(frozen=True)
class TrajectoryStep:
    """Raw trajectory values (m/s, m/s, rad/s) held from time ``t`` (s)."""
    t: float
    v_x: float = 0.0
    v_y: float = 0.0
    w_z: float = 0.0


def signal_name(channel: str, order: int) -> str:
    """``ref.v_x`` for the trajectory itself, ``ref.v_x.d2`` for its second derivative."""
    return f"ref.{channel}" if order == 0 else f"ref.{channel}.d{order}"


def trajectory_signals() -> tuple[Signal, ...]:
    """All trajectory signals in frame order: channel-major, derivative order minor."""
    out = []
    for channel in CHANNELS:
        length, time = CHANNEL_UNITS[channel]
        for order in range(DERIVATIVES + 1):
            unit = f"{length}/{time}" if order == 0 else f"{length}/{time}{order + 1}"
            what = "reference" if order == 0 else f"derivative {order} of the reference"
            out.append(Signal(signal_name(channel, order), unit, f"{what} {channel}*"))
    return tuple(out)


def lag_cascade(tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State-space (A, B, C) of four lags in series: x1' = (u - x1)/tau, xk' = (x(k-1) - xk)/tau."""
    n = FILTER_ORDER
    A = (np.eye(n, k=-1) - np.eye(n)) / tau
    B = np.zeros((n, 1))
    B[0, 0] = 1.0 / tau
    C = np.zeros((1, n))
    C[0, -1] = 1.0
    return A, B, C


def zero_order_hold(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretization x(k+1) = Ad x(k) + Bd u(k) for u held over dt."""
    n = A.shape[0]
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n], augmented[:n, n:] = A, B
    phi = expm(augmented * dt)
    return phi[:n, :n], phi[:n, n:]


class ReferenceTrajectory:
    """Filtered step trajectory sampled on the tick grid t = tick * dt."""

    def __init__(self, steps: Sequence[TrajectoryStep], tau: float, dt: float):
        self.dt = dt
        self._step_ticks = np.array([round(s.t / dt) for s in steps], dtype=np.int64)
        self._raw = np.array([[s.v_x, s.v_y, s.w_z] for s in steps], dtype=float).reshape(-1, 3)
        self._step_set = frozenset(int(k) for k in self._step_ticks)
        A, B, C = lag_cascade(tau)
        self._Ad, self._Bd = zero_order_hold(A, B, dt)
        powers = [np.linalg.matrix_power(A, n) for n in range(DERIVATIVES + 1)]
        self._Cx = np.vstack([C @ P for P in powers])              # (5, 4)
        self._Du = np.vstack([np.zeros((DERIVATIVES, 1)), C @ powers[3] @ B])  # (5, 1)
        self.reset()

    def reset(self) -> None:
        self.tick = 0
        self._x = np.zeros((FILTER_ORDER, len(CHANNELS)))
        self._u = self.raw(0)[None, :]

    def raw(self, tick: int) -> np.ndarray:
        """Raw (unfiltered) values at ``tick``: the last step at or before it, else 0."""
        j = np.searchsorted(self._step_ticks, tick, side="right") - 1
        return self._raw[j] if j >= 0 else np.zeros(len(CHANNELS))

    def sample(self) -> np.ndarray:
        """Values at the current tick, in ``trajectory_signals()`` order."""
        values = self._Cx @ self._x + self._Du @ self._u      # (derivative, channel)
        return values.T.reshape(-1)

    def advance(self) -> None:
        """Move the filter to the next tick (input held over the tick)."""
        self._x = self._Ad @ self._x + self._Bd @ self._u
        self.tick += 1
        if self.tick in self._step_set:
            self._u = self.raw(self.tick)[None, :]
