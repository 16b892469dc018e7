"""Co-simulation orchestrator, bus and command-line interface."""
