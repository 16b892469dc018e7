"""Shared helpers of the test suite: independent references of the plants and the
soil models, plant runs, synthetic result files, the lossy UDP relay and the
fault-injecting controller process."""
