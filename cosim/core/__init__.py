"""The co-simulation core: the lockstep loop, the plant FMU, the controller link and its
protocol (handshake, frames, transports), the scenario, the reference trajectory, results,
timing and provenance."""
