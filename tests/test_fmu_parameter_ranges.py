"""A parameter outside its declared range fails at initialization, in any FMI master.

Driven through fmpy's plain ``FMU2Slave`` (not ``cosim.core.plant``): instantiate,
set the parameter, enter and exit initialization mode. A value below ``min``,
above ``max``, or not a whole number for an Integer parameter must make
``fmi2ExitInitializationMode`` return fmi2Error and log, through the FMI
logger callback, one message naming the parameter and the value; the values
at the ends of the range must still initialize.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy import calloc, free

from cosim.core.heightmap import RESOURCE, Heightmap

# Parameter -> (min, max, Integer) as the Modelica sources declare them.
INF = float("inf")
SCM = {"scm_cell": (0.001, 0.1, False), "scm_K": (0, INF, False), "scm_R": (0, INF, False),
       "scm_R_shear": (0, INF, False),
       "scm_grousers": (0, 100, True), "scm_grouser_height": (0, 0.1, False),
       "scm_grouser_thickness": (0, 0.1, False), "scm_bulldozing": (0, 1, True),
       "scm_coupling": (0, 1, True)}
RIG = {"contact_model": (0, 3, True), "drive_mode": (0, 1, True), **SCM}
FAULTS = {**{f"drive_fault[{i}]": (0, 3, True) for i in range(1, 7)},
          **{f"steer_fault[{i}]": (0, 4, True) for i in range(1, 7)},
          **{f"{name}[{i}]": (0, INF, False) for i in range(1, 7)
             for name in ("drive_fault_time", "drive_fault_factor", "steer_fault_time",
                          "steer_fault_factor")},
          "K_lock": (0, INF, False), "D_lock": (0, INF, False), "tau_lock": (1e-6, INF, False)}
ROVER = {**{f"contact_model[{i}]": (0, 3, True) for i in range(1, 7)},
         "drive_mode": (0, 1, True), "steer_mode": (0, 1, True), "terrain": (0, 3, True),
         "uneven_seed": (-INF, INF, True), **SCM, **FAULTS}


class Master:
    """One FMU, instantiated afresh per call of ``initialize``, with a logger that keeps
    every message."""

    def __init__(self, fmu_path: Path):
        self.description = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        self.unzipped = extract(str(fmu_path))
        # terrain = 3 reads a height map from the resources: a level one, so that it initializes
        level = Heightmap(np.zeros((2, 2)), 1.0, (0.0, 0.0))
        (Path(self.unzipped) / "resources" / RESOURCE).write_bytes(level.to_resource())
        self.messages: list[tuple[int, str]] = []

        def logger(env, instance, status, category, message):
            self.messages.append((status, message.decode()))
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    def initialize(self, name: str, value: float) -> bool:
        """Whether the FMU initializes with ``name = value``."""
        self.messages.clear()
        fmu = FMU2Slave(guid=self.description.guid, unzipDirectory=self.unzipped,
                        modelIdentifier=self.description.coSimulation.modelIdentifier,
                        instanceName="ranges")
        fmu.instantiate(callbacks=self.callbacks)
        try:
            fmu.setupExperiment(startTime=0.0)
            fmu.setReal([self.vr[name]], [value])
            fmu.enterInitializationMode()
            try:
                fmu.exitInitializationMode()
            except Exception:  # fmpy raises FMICallException on fmi2Error
                return False
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
            return True
        finally:
            fmu.freeInstance()

    def close(self) -> None:
        shutil.rmtree(self.unzipped, ignore_errors=True)


@pytest.fixture(scope="module")
def rig(single_wheel_rig_fmu):
    master = Master(single_wheel_rig_fmu)
    yield master
    master.close()


@pytest.fixture(scope="module")
def rover(rover_plant_fmu):
    master = Master(rover_plant_fmu)
    yield master
    master.close()


def bad_values(low: float, high: float, integer: bool) -> list[float]:
    values = [v for v in (low - 1, high + 1, low - 0.5, high + 1e-9) if abs(v) < float("inf")]
    values += [float("nan")] + ([low + 0.5 if low > float("-inf") else 0.5] if integer else [])
    return values


@pytest.mark.parametrize("plant, expected", [("rig", RIG), ("rover", ROVER)])
def test_every_ranged_parameter_is_declared(request, plant, expected):
    """The FMU's parameters with a min or max are exactly those listed here (Integer
    ones without a range are checked for whole numbers only)."""
    master = request.getfixturevalue(plant)
    ranged = {v.name: (_bound(v.min, -INF), _bound(v.max, INF))
              for v in master.description.modelVariables
              if v.causality == "parameter" and (v.min is not None or v.max is not None)
              and v.name != "cosim.substep"}
    assert ranged == {n: (lo, hi) for n, (lo, hi, _) in expected.items() if (lo, hi) != (-INF, INF)}


def _bound(value, missing: float) -> float:
    return missing if value is None else float(value)


@pytest.mark.parametrize("plant, expected", [("rig", RIG), ("rover", ROVER)])
def test_out_of_range_fails_exit_initialization_and_logs_name_and_value(request, plant, expected):
    master = request.getfixturevalue(plant)
    for name, (low, high, integer) in expected.items():
        for value in bad_values(low, high, integer):
            assert not master.initialize(name, value), (name, value)
            errors = [m for status, m in master.messages if status == 3]  # fmi2Error
            assert len(errors) == 1, (name, value, master.messages)
            assert errors[0].startswith(f"parameter {name} = {value:.17g}: "), errors[0]


@pytest.mark.parametrize("plant, expected", [("rig", RIG), ("rover", ROVER)])
def test_values_in_range_initialize(request, plant, expected):
    master = request.getfixturevalue(plant)
    for name, (low, high, _) in expected.items():
        for value in {max(low, -3.0), min(high, 5.0)}:
            assert master.initialize(name, value), (name, value, master.messages)
            assert not [m for status, m in master.messages if status >= 3]
