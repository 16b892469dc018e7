"""Fixed binary frames of the lockstep bus (never pickle).

Sensor frame (orchestrator -> controller), little-endian::

    uint64 tick | float64 values[n_sensors]

Command frame (controller -> orchestrator)::

    uint64 tick (echo) | uint64 compute_ns | float64 values[n_outputs + n_diagnostics]

``compute_ns`` is the controller's own step time (for the timing split; it
never enters the results). An empty payload in either direction ends the run.
The signal names, units and order of both frames are fixed by the handshake
(``cosim.handshake``).
"""

from __future__ import annotations

import numpy as np

END_OF_RUN = b""


class FrameError(RuntimeError):
    """A frame has the wrong size or answers the wrong tick."""


class SensorFrame:
    def __init__(self, n_values: int):
        self.dtype = np.dtype([("tick", "<u8"), ("values", "<f8", (n_values,))])
        self._buffer = np.zeros(1, dtype=self.dtype)

    def encode(self, tick: int, values: np.ndarray) -> bytes:
        self._buffer["tick"] = tick
        self._buffer["values"] = values
        return self._buffer.tobytes()

    def decode(self, payload: bytes) -> tuple[int, np.ndarray]:
        record = _record(payload, self.dtype, "sensor")
        return int(record["tick"]), record["values"].copy()


class CommandFrame:
    def __init__(self, n_values: int):
        self.dtype = np.dtype([("tick", "<u8"), ("compute_ns", "<u8"),
                               ("values", "<f8", (n_values,))])
        self._buffer = np.zeros(1, dtype=self.dtype)

    def encode(self, tick: int, compute_ns: int, values: np.ndarray) -> bytes:
        self._buffer["tick"] = tick
        self._buffer["compute_ns"] = compute_ns
        self._buffer["values"] = values
        return self._buffer.tobytes()

    def decode(self, payload: bytes, expected_tick: int) -> tuple[int, np.ndarray]:
        """``(compute_ns, values)``; FrameError if malformed or not for ``expected_tick``."""
        record = _record(payload, self.dtype, "command")
        if int(record["tick"]) != expected_tick:
            raise FrameError(f"out-of-order command frame: expected tick {expected_tick}, "
                             f"got tick {int(record['tick'])}")
        return int(record["compute_ns"]), record["values"].copy()


def _record(payload: bytes, dtype: np.dtype, kind: str) -> np.void:
    if len(payload) != dtype.itemsize:
        raise FrameError(f"malformed {kind} frame: {len(payload)} bytes, expected {dtype.itemsize}")
    return np.frombuffer(payload, dtype=dtype)[0]
