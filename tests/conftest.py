"""Session fixtures: the project's plant FMUs, built once (or reused if current)."""

from __future__ import annotations

import pytest

from fmus.build import build_fmu


@pytest.fixture(scope="session")
def single_wheel_rig_fmu():
    """Path of fmus/build/SingleWheelRig.fmu, built from fmus/modelica if stale."""
    return build_fmu("SingleWheelRig")


@pytest.fixture(scope="session")
def rover_plant_fmu():
    """Path of fmus/build/RoverPlant.fmu, built from fmus/modelica if stale."""
    return build_fmu("RoverPlant")


FMU_FIXTURES = {"single_wheel_rig_fmu", "rover_plant_fmu"}


def pytest_collection_modifyitems(items):
    """Every test that takes an FMU fixture is marked ``fmu`` (modules that build an FMU
    themselves carry the mark in their ``pytestmark``)."""
    for item in items:
        if FMU_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.fmu)
