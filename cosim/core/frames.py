"""Fixed binary frames of the lockstep bus (never pickle).

Sensor frame (orchestrator -> controller), little-endian::

    uint64 tick | float64 values[n_sensors]

Command frame (controller -> orchestrator)::

    uint64 tick (echo) | uint64 compute_ns | float64 values[n_outputs + n_diagnostics]

``compute_ns`` is the controller side's time for the frame, decoding it,
stepping the controller and filling the answer's values, as that side measured
it (for the timing split, ``cosim.core.timing``; it never enters the results). An empty payload in either direction ends the run.

Error frame (controller -> orchestrator, in place of the command frame when the
controller failed at that tick; the session ends with it)::

    uint64 tick (echo) | uint64 FAILED (2**64 - 1, never a compute_ns) | UTF-8 one-line message

``CommandFrame.decode`` raises ``ControllerFailed`` with the message.
The signal names, units and order of both frames are fixed by the handshake
(``cosim.core.handshake``).

A frame object owns no payload: it packs the header in front of its value
buffer (``values``; its own, or a caller's array such as a slice of a result
row) and unpacks a payload's values into that buffer, one copy each way.
"""

from __future__ import annotations

import struct

import numpy as np

END_OF_RUN = b""
FAILED = 2**64 - 1
"""The ``compute_ns`` word of an error frame."""


class FrameError(RuntimeError):
    """A frame has the wrong size or answers the wrong tick."""


class ControllerFailed(RuntimeError):
    """The controller answered a tick with an error frame; the message is its one line."""


class _Frame:
    """A header of uint64 words (``header`` in struct syntax) and a float64 value buffer."""

    def __init__(self, header: str, n_values: int, kind: str, values: np.ndarray | None):
        self.kind = kind
        self._header = struct.Struct("<" + header)
        self.values = np.zeros(n_values, dtype="<f8") if values is None else values
        if self.values.dtype != np.dtype("<f8") or self.values.shape != (n_values,) \
                or not self.values.flags.c_contiguous:
            raise ValueError(f"{kind} frame values must be {n_values} contiguous little-endian float64")
        self._value_bytes = memoryview(self.values).cast("B")
        self.nbytes = self._header.size + self.values.nbytes

    def _pack(self, *header: int) -> bytes:
        return self._header.pack(*header) + self._value_bytes

    def _header_of(self, payload: bytes) -> tuple[int, ...]:
        if len(payload) != self.nbytes:
            raise self._malformed(payload)
        return self._header.unpack_from(payload)

    def _malformed(self, payload: bytes) -> FrameError:
        return FrameError(f"malformed {self.kind} frame: {len(payload)} bytes, expected {self.nbytes}")

    def _take_values(self, payload: bytes) -> None:
        self._value_bytes[:] = memoryview(payload)[self._header.size:]


class SensorFrame(_Frame):
    def __init__(self, n_values: int, values: np.ndarray | None = None):
        super().__init__("Q", n_values, "sensor", values)

    def encode(self, tick: int) -> bytes:
        """The frame of ``tick`` with the current ``values``."""
        return self._pack(tick)

    def decode(self, payload: bytes) -> int:
        """The tick; the values are copied into ``values``."""
        tick, = self._header_of(payload)
        self._take_values(payload)
        return tick


class CommandFrame(_Frame):
    def __init__(self, n_values: int, values: np.ndarray | None = None):
        super().__init__("QQ", n_values, "command", values)

    def encode(self, tick: int, compute_ns: int) -> bytes:
        """The answer to ``tick`` with the current ``values``."""
        return self._pack(tick, compute_ns)

    def encode_error(self, tick: int, message: str) -> bytes:
        """The error frame answering ``tick``: the controller failed with ``message``."""
        return self._header.pack(tick, FAILED) + message.encode()

    def decode(self, payload: bytes, expected_tick: int) -> int:
        """``compute_ns``, the values copied into ``values``; ControllerFailed for an error
        frame, FrameError if malformed or not for ``expected_tick`` (``values`` unchanged)."""
        if len(payload) < self._header.size:
            raise self._malformed(payload)
        tick, compute_ns = self._header.unpack_from(payload)
        if compute_ns == FAILED:
            raise ControllerFailed(payload[self._header.size:].decode(errors="replace"))
        if len(payload) != self.nbytes:
            raise self._malformed(payload)
        if tick != expected_tick:
            raise FrameError(f"out-of-order command frame: expected tick {expected_tick}, "
                             f"got tick {tick}")
        self._take_values(payload)
        return compute_ns


class FramesInPlace:
    """The controller side's sensor and command frames where they lie, in a request and a
    reply buffer (the slots of a shared-memory channel, ``slots_in_place``): the sensor
    values read and the answer written there, only the header words stored; no payload
    is copied. The layouts are those of ``SensorFrame`` and ``CommandFrame``; ``release``
    drops every view of the buffers (before their channel closes)."""

    def __init__(self, request: memoryview, reply: memoryview, n_sensors: int, n_answer: int):
        self.sensor_bytes, self.command_bytes = 8 * (1 + n_sensors), 8 * (2 + n_answer)
        if self.sensor_bytes > len(request) or self.command_bytes > len(reply):
            raise ValueError("a frame does not fit its buffer")
        self._request_tick = np.frombuffer(request, "<u8", 1, 0)
        self.sensors = np.frombuffer(request, "<f8", n_sensors, 8)
        self._reply_header = np.frombuffer(reply, "<u8", 2, 0)
        self.answer = np.frombuffer(reply, "<f8", n_answer, 16)
        self._reply = reply

    def tick(self, length: int) -> int:
        """The tick of the sensor frame of ``length`` bytes in the request buffer."""
        if length != self.sensor_bytes:
            raise FrameError(f"malformed sensor frame: {length} bytes, expected {self.sensor_bytes}")
        return int(self._request_tick[0])

    def answered(self, tick: int, compute_ns: int) -> int:
        """The header of the command frame answering ``tick`` stored before ``answer``; the
        frame's length."""
        self._reply_header[0], self._reply_header[1] = tick, compute_ns
        return self.command_bytes

    def failed(self, tick: int, message: str) -> int:
        """The error frame answering ``tick`` in the reply buffer; its length."""
        text = message.encode()[:len(self._reply) - 16]
        self._reply_header[0], self._reply_header[1] = tick, FAILED
        self._reply[16:16 + len(text)] = text
        return 16 + len(text)

    def release(self) -> None:
        del self._request_tick, self.sensors, self._reply_header, self.answer, self._reply
