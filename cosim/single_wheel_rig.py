"""The single-wheel test rig run: SingleWheelRig.fmu driven open loop, plotted.

The run mirrors the rig experiment of the dissertation's Section 3.6.3 with
the synthesis contact model (3.67)-(3.69), (3.85): the wheel stands on the
level ground, turns at a constant 0.5 rad/s (rate servo) from t = 2 s while
10 N pull against the driving direction, and climbs two kinks, to 8 deg and
then to 20 deg.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from .plant import FmuPlant

RIG_PARAMETERS = {
    "drive_mode": 1.0,                  # rate servo
    "alpha_1": float(np.deg2rad(8.0)),  # rad, slope after kink 1
    "alpha_2": float(np.deg2rad(20.0)), # rad, slope after kink 2
    "x_kink1": 0.40,                    # m, reached at about 10 s
    "x_kink2": 0.60,                    # m, reached at about 20 s
}


@dataclasses.dataclass(frozen=True)
class RigRun:
    duration: float = 40.0        # s
    step_size: float = 1e-3       # s, communication step
    omega_cmd: float = 0.5        # rad/s, wheel-rate command after drive_start
    drive_start: float = 2.0      # s
    resisting_force: float = 10.0 # N, horizontal, against +x


def run_rig(fmu_path: Path, run: RigRun = RigRun(),
            parameters: dict[str, float] | None = None) -> pd.DataFrame:
    """Step the rig and return one row per tick (time in s, outputs in SI units)."""
    params = {**RIG_PARAMETERS, **(parameters or {})}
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
    return frame


def slip_ratio(frame: pd.DataFrame, r_wheel: float = 0.125) -> np.ndarray:
    """Longitudinal slip s = v_sl / (omega*r), 0 where the rim speed is below 1 mm/s."""
    rim = frame["omega"].to_numpy() * r_wheel
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(rim) > 1e-3, frame["v_sl"].to_numpy() / rim, 0.0)


def plot_rig(frame: pd.DataFrame, path: Path) -> Path:
    """Slip, sinkage, forces and speeds over time, Figure 3.9 style."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = frame["time"]
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True, constrained_layout=True)
    axes[0].plot(t, 100 * slip_ratio(frame), color="C3")
    axes[0].set_ylabel("slip (%)")
    axes[0].set_ylim(-10, 110)
    axes[1].plot(t, 1e3 * frame["sinkage"], color="C0")
    axes[1].set_ylabel("sinkage d (mm)")
    axes[2].plot(t, frame["F_N"], label="normal $F_N$")
    axes[2].plot(t, frame["F_x"], label="longitudinal $F_x$")
    axes[2].set_ylabel("contact force (N)")
    axes[2].legend(loc="best")
    axes[3].plot(t, frame["vx"], label="carriage $v_x$")
    axes[3].plot(t, 0.125 * frame["omega"], "--", label=r"rim speed $\omega r$")
    slope = axes[3].twinx()
    slope.plot(t, np.rad2deg(frame["beta"]), color="0.6", lw=1)
    slope.set_ylabel("ground slope (deg)", color="0.4")
    axes[3].set_ylabel("speed (m/s)")
    axes[3].set_xlabel("time (s)")
    axes[3].legend(loc="upper left")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("SingleWheelRig: synthesis contact model, 0.5 rad/s, 10 N resistance")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
