"""Linux futexes on shared memory: sleep until a 32-bit word changes, wake its sleeper.

``wait(address, expected, timeout)`` sleeps in the kernel while the aligned
uint32 at ``address`` (in memory mapped by several processes) still equals
``expected``, for at most ``timeout`` seconds, and may return early for any
reason: callers re-check their condition. ``wake(address)`` wakes one
sleeper. The kernel compares the word under its own lock, so a change made
before ``wait`` is never slept through. Both are the raw ``futex(2)``
system call through ctypes (about 1-2 us each from Python); ``AVAILABLE`` is
False where it is not known (not Linux, or an unlisted CPU), and callers then
fall back to polling.
"""

from __future__ import annotations

import ctypes
import platform
import sys

FUTEX_WAIT, FUTEX_WAKE = 0, 1
_SYSCALL_NUMBERS = {"x86_64": 202, "amd64": 202, "aarch64": 98, "arm64": 98}
SYS_FUTEX = _SYSCALL_NUMBERS.get(platform.machine().lower())
AVAILABLE = sys.platform.startswith("linux") and SYS_FUTEX is not None


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


if AVAILABLE:
    _syscall = ctypes.CDLL(None, use_errno=True).syscall
    _syscall.restype = ctypes.c_long
    _syscall.argtypes = [ctypes.c_long] * 7


def address_of(buffer: memoryview, offset: int) -> int:
    """The address of byte ``offset`` of a writable buffer (no export of it is kept)."""
    anchor = ctypes.c_char.from_buffer(buffer, offset)
    address = ctypes.addressof(anchor)
    del anchor
    return address


def wait(address: int, expected: int, timeout: float) -> None:
    """Sleep while the uint32 at ``address`` equals ``expected``, at most ``timeout`` s."""
    whole = int(timeout)
    span = _Timespec(whole, int((timeout - whole) * 1e9))
    _syscall(SYS_FUTEX, address, FUTEX_WAIT, expected & 0xFFFFFFFF, ctypes.addressof(span), 0, 0)


def wake(address: int) -> None:
    """Wake one process sleeping in ``wait`` on ``address``."""
    _syscall(SYS_FUTEX, address, FUTEX_WAKE, 1, 0, 0, 0)
