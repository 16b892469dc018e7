"""The orchestrator's tick over shared memory in C: ``shm_ticks.c``, a block of ticks per call.

``ShmTicks.for_run(plant, channel, ...)`` binds the compiled loop to an FMU plant
(``FmuPlant.binary_ports``) and the connect side of a shared-memory channel
(``ShmConnectChannel.compiled_slots``), or says in one line why it cannot (another
transport, a checked block, no gcc). ``run(first, references, rows, timings)``
steps ticks ``first .. first + len(rows) - 1`` exactly as the Python loop of
``cosim.core.lockstep`` does (the same calls of the plant's binary with the same
arguments, the same frames on the bus: the results are bit-identical) and
returns how many it completed; ``status`` and ``detail`` say why a block ended
early. Nothing of Python runs during a block (ctypes releases the GIL: the result
writer's thread runs meanwhile).
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..plant import FmuPlant
from ..transport.shm_channel import ShmConnectChannel
from . import NativeUnavailable, library

TICKS_DONE, OUTPUTS_FAILED, NOT_FINITE, NO_REPLY, NOT_A_COMMAND, COMMANDS_FAILED, STEP_FAILED = \
    range(7)
"""``ShmTicks.status`` after a block (shm_ticks.c): all ticks, or what ended it early."""
TIMINGS = ("plant_ns", "round_trip_ns", "controller_ns", "end_ns")
"""The columns of the timings of a block, per tick (``cosim.core.observer``)."""


class _State(ctypes.Structure):
    """``ShmTicks`` of shm_ticks.c, field for field."""
    _fields_ = [("component", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("set_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("output_vr", ctypes.c_void_p), ("command_vr", ctypes.c_void_p),
                ("request", ctypes.c_void_p), ("reply", ctypes.c_void_p),
                ("n_outputs", ctypes.c_uint64), ("n_references", ctypes.c_uint64),
                ("n_commands", ctypes.c_uint64), ("n_answer", ctypes.c_uint64),
                ("n_columns", ctypes.c_uint64), ("seq", ctypes.c_uint64),
                ("dt", ctypes.c_double), ("timeout_s", ctypes.c_double),
                ("spin_long", ctypes.c_int64), ("waits", ctypes.c_int64),
                ("failures", ctypes.c_int64), ("status", ctypes.c_int64),
                ("detail", ctypes.c_int64)]


class ShmTicks:
    """The compiled tick loop of one run; see the module's docstring."""

    def __init__(self, plant: FmuPlant, channel: ShmConnectChannel, slots: tuple[int, int],
                 n_references: int, n_answer: int, dt: float, timeout_s: float):
        self._library = library("shm_ticks")
        self._function = self._library.cosim_shm_ticks
        self._function.restype = ctypes.c_long
        self._function.argtypes = [ctypes.POINTER(_State), ctypes.c_long, ctypes.c_long,
                                   ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self.channel = channel
        ports = plant.binary_ports()
        self._ports = ports          # the value reference arrays stay alive with the loop
        n_outputs, n_commands = len(ports.output_vrs), len(ports.command_vrs)
        self.n_columns = n_outputs + n_references + n_answer
        self._state = _State(
            ports.component, ports.get_real, ports.set_real, ports.do_step,
            ctypes.addressof(ports.output_vrs), ctypes.addressof(ports.command_vrs),
            slots[0], slots[1], n_outputs, n_references, n_commands, n_answer, self.n_columns,
            channel.request_seq, dt, timeout_s, 1, 0, 0, TICKS_DONE, 0)
        self._pointer = ctypes.pointer(self._state)

    @classmethod
    def for_run(cls, plant, channel, n_references: int, n_answer: int, dt: float,
                timeout_s: float) -> "ShmTicks | str":
        """The compiled loop for this plant and channel, or the one-line reason it does not
        apply."""
        if not isinstance(plant, FmuPlant):
            return "the plant is not an FMU plant"
        if not isinstance(channel, ShmConnectChannel):
            return f"the transport is not shm ({type(channel).__name__})"
        slots = channel.compiled_slots()
        if slots is None:
            return "the shared memory block is checked (CRCs on a weakly ordered CPU)"
        try:
            return cls(plant, channel, slots, n_references, n_answer, dt, timeout_s)
        except NativeUnavailable as err:
            return str(err)

    def run(self, first: int, references: np.ndarray, rows: np.ndarray,
            timings: np.ndarray) -> int:
        """Ticks ``first`` on, one per row of ``rows`` (float64 (n, n_columns), C order) with
        the references of ``references`` (float64 (n, n_references)); ``timings`` (int64
        (n, 4), TIMINGS) per tick. The ticks completed; the channel's request count follows."""
        n = len(rows)
        if rows.shape != (n, self.n_columns) or references.shape[0] != n or timings.shape != (n, 4) \
                or not (rows.flags.c_contiguous and references.flags.c_contiguous
                        and timings.flags.c_contiguous):
            raise ValueError("ShmTicks.run: arrays of the wrong shape or layout")
        try:
            done = self._function(self._pointer, first, n, references.ctypes.data,
                                  rows.ctypes.data, timings.ctypes.data)
        finally:
            self.channel.request_seq = self._state.seq
        return done

    @property
    def status(self) -> int:
        return self._state.status

    @property
    def detail(self) -> int:
        """The FMI status of a failed call, or the length of a reply that was no command."""
        return self._state.detail
