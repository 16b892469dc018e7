"""The filtered reference trajectory against the analytic step response of four lags."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.core.trajectory import (DERIVATIVES, ReferenceTrajectory, TrajectoryStep,
                              trajectory_signals)

TAU, DT = 2.0, 1e-3


def erlang_step_response(t: np.ndarray, tau: float) -> np.ndarray:
    """y, y', ..., y'''' of 1/(tau s + 1)^4 for a unit step at t = 0 (rows).

    y = 1 - exp(-t/tau) * sum_{k<4} (t/tau)^k / k!, and y' is the Erlang(4, tau)
    density t^3 exp(-t/tau) / (6 tau^4), differentiated by hand for y'' .. y''''.
    """
    s, e = t / tau, np.exp(-t / tau) / (6 * tau**4)
    y = 1 - np.exp(-s) * sum(s**k / math.factorial(k) for k in range(4))
    d1 = t**3 * e
    d2 = (3 * t**2 - t**3 / tau) * e
    d3 = (6 * t - 6 * t**2 / tau + t**3 / tau**2) * e
    d4 = (6 - 18 * t / tau + 9 * t**2 / tau**2 - t**3 / tau**3) * e
    return np.vstack([y, d1, d2, d3, d4])


def sample_run(trajectory: ReferenceTrajectory, n_ticks: int) -> np.ndarray:
    return trajectory.block(n_ticks)


def tick_by_tick(steps, tau: float, dt: float, n_ticks: int) -> np.ndarray:
    """The trajectory stepped one tick at a time with 2-D products (the reference for ``block``)."""
    trajectory = ReferenceTrajectory(steps, tau, dt)
    Ad, Bd, Cx, Du = trajectory._Ad, trajectory._Bd, trajectory._Cx, trajectory._Du
    x, rows = np.zeros((4, 3)), []
    for tick in range(n_ticks):
        u = trajectory.raw(tick)[None, :]
        rows.append((Cx @ x + Du @ u).T.reshape(-1))
        x = Ad @ x + Bd @ u
    return np.array(rows)


def test_unit_step_matches_the_analytic_response_and_derivatives():
    """Exact ZOH discretization: only round-off accumulated over 20 000 steps remains,
    bounded by 1e-11 of each derivative's peak."""
    n = 20_000
    rows = sample_run(ReferenceTrajectory([TrajectoryStep(0.0, v_x=1.0)], TAU, DT), n)
    t = np.arange(n) * DT
    expected = erlang_step_response(t, TAU)
    v_x = rows[:, :DERIVATIVES + 1].T
    for order in range(DERIVATIVES):  # the 4th derivative jumps with the raw step at t = 0
        scale = np.max(np.abs(expected[order]))
        assert np.max(np.abs(v_x[order] - expected[order])) < 1e-11 * scale, order
    assert np.max(np.abs(v_x[4, 1:] - expected[4, 1:])) < 1e-11 * np.max(np.abs(expected[4]))
    assert np.all(rows[:, DERIVATIVES + 1:] == 0.0)  # v_y, w_z untouched


def test_steps_superpose_and_channels_are_independent():
    steps = [TrajectoryStep(0.0, v_x=0.03), TrajectoryStep(5.0, v_x=0.03, v_y=0.01),
             TrajectoryStep(8.0, v_x=0.0, v_y=0.01, w_z=0.03)]
    n = 15_000
    rows = sample_run(ReferenceTrajectory(steps, TAU, DT), n)
    t = np.arange(n) * DT
    shifted = lambda t0: np.where(t >= t0, erlang_step_response(np.maximum(t - t0, 0), TAU)[0], 0)
    columns = {s.name: i for i, s in enumerate(trajectory_signals())}
    np.testing.assert_allclose(rows[:, columns["ref.v_x"]], 0.03 * shifted(0) - 0.03 * shifted(8),
                               atol=1e-14)
    np.testing.assert_allclose(rows[:, columns["ref.v_y"]], 0.01 * shifted(5), atol=1e-14)
    np.testing.assert_allclose(rows[:, columns["ref.w_z"]], 0.03 * shifted(8), atol=1e-14)


@pytest.mark.parametrize("blocks", [[3500], [1000, 1000, 1000, 500], [1, 999, 1500, 500, 7, 493]])
def test_blocks_equal_tick_by_tick_bit_for_bit(blocks):
    """Any split into blocks; steps inside and on block edges; at rest before the first step and
    (tau = 10 ms) settled bit for bit from about 2.0 s until the step at 3.0 s."""
    steps = [TrajectoryStep(0.2, v_x=0.03), TrajectoryStep(1.0, v_x=0.03, v_y=-0.01),
             TrajectoryStep(1.5, v_x=0.01, v_y=0.02, w_z=0.2), TrajectoryStep(3.0, w_z=0.2)]
    expected = tick_by_tick(steps, 0.01, DT, sum(blocks))
    trajectory = ReferenceTrajectory(steps, 0.01, DT)
    rows = np.vstack([trajectory.block(n) for n in blocks])
    assert rows.tobytes() == expected.tobytes()
    assert trajectory.tick == sum(blocks)


def test_signal_names_and_units():
    by_name = {s.name: s.unit for s in trajectory_signals()}
    assert by_name["ref.v_x"] == "m/s" and by_name["ref.v_y.d2"] == "m/s3"
    assert by_name["ref.w_z.d4"] == "rad/s5" and len(by_name) == 15


def test_reset_restarts_from_rest():
    trajectory = ReferenceTrajectory([TrajectoryStep(0.0, v_x=1.0)], TAU, DT)
    first = sample_run(trajectory, 100)
    trajectory.reset()
    assert np.array_equal(sample_run(trajectory, 100), first)
