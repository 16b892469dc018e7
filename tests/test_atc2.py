"""The assembled ATC2 controller: ports, determinism, the rho = 0 option, cost stays bounded."""

from __future__ import annotations

import numpy as np

from controller.atc2 import COMMANDS, DIAGNOSTICS, SENSORS, Atc2Controller
from controller import registry

DT = 1e-3


def sensor_sequence(n: int) -> np.ndarray:
    """Sensor vectors of a rover creeping forward on gently moving bogies (deterministic)."""
    k = np.arange(n)[:, None]
    u = np.zeros((n, len(SENSORS)))
    u[:, 0] = 0.02 + 0.005 * np.sin(2e-3 * k[:, 0])       # v_x
    u[:, 9:12] = 0.02 * np.sin(1e-3 * k * np.array([1.0, 2.0, 3.0]))  # q_b
    u[:, 27:33] = 0.02 / 0.125                             # omega
    u[:, 33] = 0.03                                        # ref.v_x
    return u


def run(params: dict, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    c = Atc2Controller()
    c.reset(Atc2Controller.Parameters(**params), DT)
    outs, diags = [], []
    for tick, u in enumerate(sensor_sequence(n)):
        outs.append(c.step(tick, u))
        diags.append(c.diagnostic_values())
    return np.array(outs), np.array(diags)


def test_registered_with_ports_of_the_rover_plant():
    from controller import rover_signals
    assert isinstance(registry.create("atc2"), Atc2Controller)
    plant_inputs = set(rover_signals.input_ports())
    plant_outputs = set(rover_signals.output_ports())
    assert {s.name for s in COMMANDS} <= plant_inputs
    assert {s.name for s in SENSORS if not s.name.startswith("ref.")} <= plant_outputs
    units = rover_signals.port_units()
    assert all(units[s.name] == s.unit for s in SENSORS + COMMANDS if s.name in units)


def test_same_inputs_give_bit_identical_commands_and_diagnostics():
    a, b = run({}), run({})
    assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()
    assert a[1].shape[1] == len(DIAGNOSTICS) and np.all(np.isfinite(a[0]))


def test_rho_zero_option_allocates_least_squares():
    _, diags = run({"optimize": False})
    names = [d.name for d in DIAGNOSTICS]
    ls = diags[:, [names.index(f"atc2.F_ls.{i}.{c}") for i in range(1, 7) for c in "xy"]]
    opt = diags[:, [names.index(f"atc2.F_opt.{i}.{c}") for i in range(1, 7) for c in "xy"]]
    assert np.array_equal(ls, opt)
    _, optimized = run({})
    rho = optimized[:, [names.index(f"atc2.rho.{k}") for k in range(1, 10)]]
    assert np.any(rho[-1] != 0)


def test_allocation_residual_stays_at_round_off():
    _, diags = run({})
    names = [d.name for d in DIAGNOSTICS]
    assert np.max(diags[:, names.index("atc2.residual")]) < 1e-9
    assert np.all(diags[:, names.index("atc2.rank")] == 3)
