"""Modelica sources of the rover plant and the build that turns them into FMUs."""
