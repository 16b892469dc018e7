"""The scenario's ``[[faults]]``: actuator faults of the RoverPlant as its FMU parameters.

Beyond the dissertation, which has no faults (issue 14). Each table is one fault of
one actuator of one wheel::

    [[faults]]
    wheel = "RM"          # 1..6 or LF, LM, LR, RR, RM, RF (the wheel order of (3.2))
    actuator = "drive"    # "drive" | "steering"
    kind = "no_torque"    # "no_torque" | "blocked" (drive) | "stuck" (steering) | "scaled"
    start = 120.0         # s, >= 0 (default 0: from the start)
    # factor = 0.5        # "scaled" only, required there: axis torque / actuator torque, >= 0
    # angle = 0.17        # rad, "stuck" only, optional: stuck at this angle instead of its own

They become RoverPlant's parameters ``drive_fault[i]``, ``drive_fault_time[i]``,
``drive_fault_factor[i]`` and ``steer_fault[i]``, ``steer_fault_time[i]``,
``steer_fault_factor[i]``, ``steer_fault_angle[i]`` (fmus/modelica/RoverPlant.mo,
"Actuator faults"): codes 1 no torque, 2 blocked / stuck at its own angle, 3 scaled,
4 stuck at ``angle``. The plant's outputs ``T_drive``, ``T_steer`` stay the
actuator's torque (what the motor electronics report); ``T_drive_axis``,
``T_steer_axis`` give the torque that reaches the axis. Set over
``plant.parameters``.

Every problem is a ``PlantFaultError`` naming the table (``faults[1]`` is the first),
the field and the value; the scenario reports it as one line.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

from ..core.plant_profile import MISSING, PlantFaultError

WHEELS = ("LF", "LM", "LR", "RR", "RM", "RF")
"""Wheel names in the order of (3.2): left front, middle, rear, right rear, middle, front."""
ACTUATORS = {"drive": "drive", "steering": "steer"}
"""Actuator -> the prefix of its FMU parameters."""
KINDS = {"no_torque": 1, "blocked": 2, "stuck": 2, "scaled": 3}
"""Kind -> the plant's fault code (``stuck`` with an ``angle``: 4)."""
STUCK_AT_ANGLE = 4
KEYS = ("wheel", "actuator", "kind", "start", "factor", "angle")


def fault_parameters(faults: Sequence[Any]) -> dict[str, float]:
    """RoverPlant's fault parameters for ``faults`` (the ``[[faults]]`` tables as given)."""
    out: dict[str, float] = {}
    seen: dict[tuple[int, str], int] = {}
    for index, entry in enumerate(faults, start=1):
        if not isinstance(entry, Mapping):
            raise PlantFaultError(index, None, entry, "a fault is a table (wheel, actuator, kind, "
                                  "start, factor, angle)")
        for key in entry:
            if key not in KEYS:
                raise PlantFaultError(index, key, entry[key], f"unknown key (known: {', '.join(KEYS)})")
        for key in ("wheel", "actuator", "kind"):
            if key not in entry:
                raise PlantFaultError(index, key, MISSING, "missing required field")
        wheel = _wheel(index, entry["wheel"])
        actuator = _choice(index, "actuator", entry["actuator"], ACTUATORS)
        kind = _choice(index, "kind", entry["kind"], KINDS)
        if kind == "blocked" and actuator == "steering":
            raise PlantFaultError(index, "kind", kind, "'blocked' is a drive fault: a steering that "
                                  "locks is 'stuck'")
        if kind == "stuck" and actuator == "drive":
            raise PlantFaultError(index, "kind", kind, "'stuck' is a steering fault: a drive that "
                                  "locks is 'blocked'")
        start = _number(index, "start", entry.get("start", 0.0), "s")
        factor = entry.get("factor", MISSING)
        if kind == "scaled":
            if factor is MISSING:
                raise PlantFaultError(index, "factor", MISSING, "missing: kind 'scaled' needs a "
                                      "factor (torque reaching the axis / the actuator's, >= 0)")
            factor = _number(index, "factor", factor, "")
        elif factor is not MISSING:
            raise PlantFaultError(index, "factor", factor, f"a factor applies to kind 'scaled' "
                                  f"only, not {kind!r}")
        angle = entry.get("angle", MISSING)
        if angle is not MISSING:
            if kind != "stuck":
                raise PlantFaultError(index, "angle", angle, f"an angle applies to kind 'stuck' "
                                      f"only, not {kind!r}")
            angle = _number(index, "angle", angle, "rad", negative=True)
        if (wheel, actuator) in seen:
            raise PlantFaultError(index, "actuator", entry["actuator"], f"wheel {wheel} "
                                  f"({WHEELS[wheel - 1]}) has a {actuator} fault already "
                                  f"(faults[{seen[wheel, actuator]}]); one fault per actuator")
        seen[wheel, actuator] = index
        prefix = ACTUATORS[actuator]
        code = STUCK_AT_ANGLE if angle is not MISSING else KINDS[kind]
        out[f"{prefix}_fault[{wheel}]"] = float(code)
        out[f"{prefix}_fault_time[{wheel}]"] = start
        if kind == "scaled":
            out[f"{prefix}_fault_factor[{wheel}]"] = factor
        if angle is not MISSING:
            out[f"steer_fault_angle[{wheel}]"] = angle
    return out


def _wheel(index: int, value: Any) -> int:
    if isinstance(value, str) and value in WHEELS:
        return WHEELS.index(value) + 1
    if isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= len(WHEELS):
        return value
    raise PlantFaultError(index, "wheel", value, "not a wheel (1-6 or "
                          f"{', '.join(WHEELS)}, in the order of (3.2))")


def _choice(index: int, field: str, value: Any, known: Mapping[str, Any]) -> str:
    if isinstance(value, str) and value in known:
        return value
    raise PlantFaultError(index, field, value, f"not a {'fault kind' if field == 'kind' else field} "
                          f"(known: {', '.join(known)})")


def _number(index: int, field: str, value: Any, unit: str, negative: bool = False) -> float:
    """``value`` as a finite float (>= 0 unless ``negative``), else an error naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PlantFaultError(index, field, value, f"not a finite number{' (' + unit + ')' if unit else ''}")
    if not negative and value < 0:
        raise PlantFaultError(index, field, value, f"must be >= 0{' ' + unit if unit else ''}")
    return float(value)
