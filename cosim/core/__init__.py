"""The co-simulation core: the lockstep loop and its observers, the plant FMU, the controller
link and its protocol (handshake, frames, transports), the scenario, the reference trajectory,
results, timing and provenance. It names no particular plant: what a plant model adds comes
from its plant profile (``cosim.core.plant_profile``)."""
