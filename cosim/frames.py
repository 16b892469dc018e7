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


class _Frame:
    """A reusable little-endian float64 buffer whose first ``n_header`` words are uint64."""

    def __init__(self, n_header: int, n_values: int, kind: str):
        self.n_header, self.kind = n_header, kind
        self._buffer = np.zeros(n_header + n_values, dtype="<f8")
        self._header = self._buffer[:n_header].view("<u8")
        self.nbytes = self._buffer.nbytes

    def _pack(self, header: tuple[int, ...], values: np.ndarray) -> bytes:
        self._header[:] = header
        self._buffer[self.n_header:] = values
        return self._buffer.tobytes()

    def _unpack(self, payload: bytes) -> tuple[np.ndarray, np.ndarray]:
        if len(payload) != self.nbytes:
            raise FrameError(f"malformed {self.kind} frame: {len(payload)} bytes, "
                             f"expected {self.nbytes}")
        words = np.frombuffer(payload, dtype="<f8")
        return words[:self.n_header].view("<u8"), words[self.n_header:]


class SensorFrame(_Frame):
    def __init__(self, n_values: int):
        super().__init__(1, n_values, "sensor")

    def encode(self, tick: int, values: np.ndarray) -> bytes:
        return self._pack((tick,), values)

    def decode(self, payload: bytes) -> tuple[int, np.ndarray]:
        """``(tick, values)``; the values are a read-only view of ``payload``."""
        header, values = self._unpack(payload)
        return int(header[0]), values


class CommandFrame(_Frame):
    def __init__(self, n_values: int):
        super().__init__(2, n_values, "command")

    def encode(self, tick: int, compute_ns: int, values: np.ndarray) -> bytes:
        return self._pack((tick, compute_ns), values)

    def decode(self, payload: bytes, expected_tick: int) -> tuple[int, np.ndarray]:
        """``(compute_ns, values)``; FrameError if malformed or not for ``expected_tick``."""
        header, values = self._unpack(payload)
        if int(header[0]) != expected_tick:
            raise FrameError(f"out-of-order command frame: expected tick {expected_tick}, "
                             f"got tick {int(header[0])}")
        return int(header[1]), values
