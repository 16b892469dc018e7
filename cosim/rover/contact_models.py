"""The ``contact_model`` parameter of the rover plants in a scenario: expanded and checked.

Values (both plants): 0 the synthesis model, 1 TerRA, 2 Bekker-Wong, 3 SCM (the
FMU runtime's soil grid, docs/scm.md). The
SingleWheelRig has one ``contact_model``; the RoverPlant one per wheel,
``contact_model[1]`` .. ``contact_model[6]`` (wheels in the order of (3.2)),
which a scenario may give as one value for all wheels or a list of six under
``contact_model``; an explicit ``contact_model[i]`` overrides that value. Any
other value is refused with its name and value (``PlantParameterValueError``).
"""

from __future__ import annotations

from typing import Any, Mapping

from ..core.plant_profile import PlantParameterValueError

CONTACT_MODELS = {0: "synthesis", 1: "TerRA", 2: "Bekker-Wong", 3: "SCM"}
"""Values of the plants' ``contact_model`` parameter (RoverPlant: one per wheel)."""
N_WHEELS = 6
WHEEL_PARAMETERS = frozenset(f"contact_model[{i}]" for i in range(1, N_WHEELS + 1))


def rover_plant_parameters(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """RoverPlant's parameters with ``contact_model`` expanded to one value per wheel."""
    return _checked(parameters, per_wheel=True)


def single_wheel_rig_parameters(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """SingleWheelRig's parameters with ``contact_model`` checked."""
    return _checked(parameters, per_wheel=False)


def _checked(parameters: Mapping[str, Any], per_wheel: bool) -> dict[str, Any]:
    out = {}
    for name, given in parameters.items():
        if per_wheel and name == "contact_model":
            out.update(_per_wheel(given))
        elif name == "contact_model" or (per_wheel and name in WHEEL_PARAMETERS):
            out[name] = _contact_model(name, given)
        else:
            out[name] = given
    # an explicit contact_model[i] overrides the value for all wheels
    explicit = {k for k in parameters if k.startswith("contact_model[")}
    return out | {k: _contact_model(k, parameters[k]) for k in explicit if k in out}


def _per_wheel(given: Any) -> dict[str, float]:
    """``contact_model[1]`` .. ``contact_model[6]`` from one value or a list of six."""
    values = given if isinstance(given, list) else [given] * N_WHEELS
    if len(values) != N_WHEELS:
        raise PlantParameterValueError("contact_model", given, f"needs {N_WHEELS} values (one per "
                                       "wheel, in the order of (3.2)) or one value for all wheels")
    wheels = range(1, N_WHEELS + 1) if isinstance(given, list) else [None] * N_WHEELS
    return {f"contact_model[{i}]": _contact_model("contact_model", v, given, wheel)
            for i, (v, wheel) in enumerate(zip(values, wheels), start=1)}


def _contact_model(name: str, value: Any, shown: Any = None, wheel: int | None = None) -> float:
    """``value`` as a contact model number, else an error naming ``name`` and the value."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value not in CONTACT_MODELS:
        known = ", ".join(f"{k} ({v})" for k, v in CONTACT_MODELS.items())
        where = f"wheel {wheel}: " if wheel is not None else ""
        raise PlantParameterValueError(name, value if shown is None else shown,
                                       f"{where}{value!r} is not a contact model (known: {known})")
    return float(value)
