"""The rover specifics: the plants RoverPlant and SingleWheelRig, their equilibrium start,
the single-wheel rig run and the plant profiles the core looks up by model name."""
