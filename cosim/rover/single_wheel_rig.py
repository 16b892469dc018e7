"""The single-wheel test rig run: SingleWheelRig.fmu driven open loop, plotted.

The run mirrors the rig experiment of the dissertation's Section 3.6.3: the
wheel turns at a constant 0.5 rad/s (rate servo) from t = 2 s while 10 N pull
against the driving direction, and meets two kinks, to 8 deg and then to
20 deg. The FMU parameter ``contact_model`` selects the soil: 0 the synthesis
model (3.67)-(3.69), (3.85) (the wheel starts in equilibrium on the level
ground; default), 1 TerRA (3.41)-(3.66), 2 Bekker-Wong (3.32)-(3.40) (both
drop the wheel at t = 0). For the soil models the kinks sit where the TerRA
wheel reaches them at about 9 s and 22 s, as in Section 3.6.3;
``rig_parameters(contact_model)`` gives the parameter set, and ``plot_rig``
draws slip and the effective and non-effective sinkages like Figure 3.9.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from ..core.plant import FmuPlant

RIG_PARAMETERS = {
    "drive_mode": 1.0,                  # rate servo
    "alpha_1": float(np.deg2rad(8.0)),  # rad, slope after kink 1
    "alpha_2": float(np.deg2rad(20.0)), # rad, slope after kink 2
    "x_kink1": 0.40,                    # m, reached at about 10 s
    "x_kink2": 0.60,                    # m, reached at about 20 s
}
"""The synthesis-model rig (contact_model = 0)."""

SOIL_RIG_PARAMETERS = {
    **RIG_PARAMETERS,
    "x_kink1": 0.32,                    # m, the TerRA wheel reaches it at about 9 s
    "x_kink2": 0.86,                    # m, the TerRA wheel reaches it at about 22 s
}
"""The rig on soil (contact_model = 1 or 2): the kink positions of Section 3.6.3's timing."""

CONTACT_MODELS = {0: "synthesis model", 1: "TerRA", 2: "Bekker-Wong"}


def rig_parameters(contact_model: int = 0) -> dict[str, float]:
    """FMU parameters of the Section 3.6.3 rig run for a contact model (0, 1, 2)."""
    if contact_model not in CONTACT_MODELS:
        raise ValueError(f"contact_model must be one of {sorted(CONTACT_MODELS)}, not {contact_model!r}")
    if contact_model == 0:
        return dict(RIG_PARAMETERS)
    return {**SOIL_RIG_PARAMETERS, "contact_model": float(contact_model)}


@dataclasses.dataclass(frozen=True)
class RigRun:
    duration: float = 40.0        # s
    step_size: float = 1e-3       # s, communication step
    omega_cmd: float = 0.5        # rad/s, wheel-rate command after drive_start
    drive_start: float = 2.0      # s
    resisting_force: float = 10.0 # N, horizontal, against +x


def run_rig(fmu_path: Path, run: RigRun = RigRun(),
            parameters: dict[str, float] | None = None) -> pd.DataFrame:
    """Step the rig and return one row per tick (time in s, outputs in SI units).

    ``parameters`` override the rig's; with a ``contact_model`` among them the
    base set is ``rig_parameters(contact_model)``. The frame's ``attrs`` carry
    the units and the contact model.
    """
    contact_model = int((parameters or {}).get("contact_model", 0))
    params = {**rig_parameters(contact_model), **(parameters or {})}
    n_ticks = int(round(run.duration / run.step_size))
    with FmuPlant(fmu_path, run.step_size, params, instance_name="rig") as plant:
        inputs = {"T_cmd": 0.0, "omega_cmd": 0.0, "F_resist": run.resisting_force}
        rows = np.empty((n_ticks + 1, len(plant.output_names)))
        rows[0] = plant.outputs()
        drive_tick = int(round(run.drive_start / run.step_size))
        for tick in range(n_ticks):
            inputs["omega_cmd"] = run.omega_cmd if tick >= drive_tick else 0.0
            plant.set_inputs([inputs[name] for name in plant.input_names])
            plant.step(tick)
            rows[tick + 1] = plant.outputs()
        frame = pd.DataFrame(rows, columns=list(plant.output_names))
        frame.insert(0, "time", np.arange(n_ticks + 1) * run.step_size)
        frame.attrs["units"] = {n: plant.units[n] for n in plant.output_names} | {"time": "s"}
        frame.attrs["contact_model"] = contact_model
    return frame


def slip_ratio(frame: pd.DataFrame, r_wheel: float = 0.125) -> np.ndarray:
    """Longitudinal slip s = v_sl / (omega*r), 0 where the rim speed is below 1 mm/s."""
    rim = frame["omega"].to_numpy() * r_wheel
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(rim) > 1e-3, frame["v_sl"].to_numpy() / rim, 0.0)


def plot_rig(frame: pd.DataFrame, path: Path, contact_model: int | None = None) -> Path:
    """Slip, sinkage, forces and speeds over time, Figure 3.9 style.

    For TerRA (contact_model 1, default from ``frame.attrs``) the top row is
    Figure 3.9: slip on the left, the effective (red) and non-effective
    (yellow) sinkages on the right, with the total sinkage.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if contact_model is None:
        contact_model = int(frame.attrs.get("contact_model", 0))
    t = frame["time"]
    slip = 100 * slip_ratio(frame)
    if contact_model == 1:
        fig = plt.figure(figsize=(11, 10), constrained_layout=True)
        grid = fig.add_gridspec(3, 2)
        slip_ax, sink_ax = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
        force_ax = fig.add_subplot(grid[1, :])
        speed_ax = fig.add_subplot(grid[2, :], sharex=force_ax)
        sink_ax.plot(t, 1e3 * frame["sinkage_eff"], color="C3", label=r"effective $d_{eff}$")
        sink_ax.plot(t, 1e3 * frame["sinkage_nEff"], color="#e6b800", label=r"non-effective $d_{nEff}$")
        sink_ax.plot(t, 1e3 * frame["sinkage"], color="0.5", lw=0.8, ls="--", label="total $d$")
        sink_ax.set_ylabel("sinkage (mm)")
        sink_ax.set_ylim(bottom=-2)  # the rim starts h_drop above the ground
        sink_ax.set_xlabel("time (s)")
        sink_ax.legend(loc="best")
        slip_ax.set_xlabel("time (s)")
        axes = [slip_ax, sink_ax, force_ax, speed_ax]
    else:
        fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True, constrained_layout=True)
        slip_ax, sink_ax, force_ax, speed_ax = axes
        sink_ax.plot(t, 1e3 * frame["sinkage"], color="C0")
        sink_ax.set_ylabel("sinkage d (mm)")
        if contact_model:
            sink_ax.set_ylim(bottom=-2)  # the rim starts h_drop above the ground
    slip_ax.plot(t, slip, color="C3")
    slip_ax.set_ylabel("slip (%)")
    slip_ax.set_ylim(-10, 110)
    force_ax.plot(t, frame["F_N"], label="normal $F_N$")
    force_ax.plot(t, frame["F_x"], label="longitudinal $F_x$")
    force_ax.set_ylabel("contact force (N)")
    force_ax.legend(loc="best")
    speed_ax.plot(t, frame["vx"], label="carriage $v_x$")
    speed_ax.plot(t, 0.125 * frame["omega"], "--", label=r"rim speed $\omega r$")
    slope = speed_ax.twinx()
    slope.plot(t, np.rad2deg(frame["beta"]), color="0.6", lw=1)
    slope.set_ylabel("ground slope (deg)", color="0.4")
    speed_ax.set_ylabel("speed (m/s)")
    speed_ax.set_xlabel("time (s)")
    speed_ax.legend(loc="upper left")
    for ax in axes:
        ax.grid(alpha=0.3)
    name = CONTACT_MODELS.get(contact_model, f"contact model {contact_model}")
    fig.suptitle(f"SingleWheelRig: {name}, 0.5 rad/s, 10 N resistance")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
