"""The heightmap port: the variables through which the FMU runtime's height map meets a plant.

A model that offers a user's height map as ``terrain = 3`` (fmus/runtime/
cosim_heightmap.c) declares, for its N contact points:

* ``parameter Integer terrain``: 3 selects the map, which the runtime then loads
  from the FMU's ``resources/heightmap.bin`` in ``fmi2ExitInitializationMode``;
* the contact points' inertial positions ``p_c0[N, 3]`` (x and y are read);
* ``input Real map_height[N]``, ``map_slope_x[N]``, ``map_slope_y[N]``: the map's
  height and slopes at those points, which the runtime writes before each derivative
  evaluation. As with the soil port (fmus/soil_port.py) they are inputs only to rumoca;
  the build declares them local in modelDescription.xml.

``c_table`` turns a modelDescription.xml into the C table of value references that
``cosim_heightmap.c`` reads; a model without ``map_height`` gets ``COSIM_MAP_WHEELS 0``.
"""

from __future__ import annotations

from .soil_port import SoilPortError, _array, _index, _require, _value_references, _base

RUNTIME_INPUTS = ("map_height", "map_slope_x", "map_slope_y")
"""Arrays the runtime writes: local in modelDescription.xml, not FMI inputs."""


def runtime_input_names(description_xml: str) -> frozenset[str]:
    """Scalar names of the runtime-written arrays in a (rumoca) modelDescription.xml."""
    return frozenset(name for name in _value_references(description_xml)
                     if _base(name) in RUNTIME_INPUTS)


def c_table(description_xml: str) -> str:
    """C definitions of the heightmap port's value references, or ``COSIM_MAP_WHEELS 0``."""
    vr = _value_references(description_xml)
    points = sorted({int(_index(n)[0]) for n in vr if _base(n) == "map_height"})
    if not points:
        return "#define COSIM_MAP_WHEELS 0\n"
    if points != list(range(1, len(points) + 1)):
        raise SoilPortError(f"map_height has elements {points}, expected 1..{len(points)}")
    lines = [f"#define COSIM_MAP_WHEELS {len(points)}",
             f"static const fmi2ValueReference cosim_map_vr_terrain = {_require(vr, 'terrain')}u;",
             _array("cosim_map_vr_point_x", [_require(vr, f"p_c0[{i},1]") for i in points]),
             _array("cosim_map_vr_point_y", [_require(vr, f"p_c0[{i},2]") for i in points])]
    for name in RUNTIME_INPUTS:
        lines.append(_array(f"cosim_map_vr_{name.removeprefix('map_')}",
                            [_require(vr, f"{name}[{i}]") for i in points]))
    return "\n".join(lines) + "\n"
