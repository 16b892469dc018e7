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
