"""The Channel protocol and the lockstep bookkeeping every transport shares.

A channel is one side of a strict request/reply pair:

* connect side (orchestrator): ``send(request)``, ``recv(timeout) -> reply``,
  ``send(request)``, ... ;
* listen side (controller): ``recv(timeout) -> request``, ``send(reply)``, ... .

Calling them out of turn raises :class:`TransportError`. A
:class:`TransportTimeout` changes no state: on the connect side the request
stays outstanding (``recv`` may be called again to keep waiting for its reply;
``send`` is refused until that reply arrived), on the listen side nothing was
delivered. Payloads are ``bytes`` and are never altered.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from .errors import TransportError

CONNECT = "connect"
LISTEN = "listen"


@runtime_checkable
class Channel(Protocol):
    """One side of a lockstep request/reply channel (see module docstring)."""

    endpoint: str

    def send(self, payload: bytes) -> None: ...

    def recv(self, timeout: float) -> bytes: ...

    def close(self) -> None: ...

    def __enter__(self) -> "Channel": ...

    def __exit__(self, *exc_info) -> None: ...


class LockstepChannel:
    """Base class: endpoint, role, turn-taking checks, idempotent close, context manager.

    Both roles alternate the same way once started: after a ``send`` only
    ``recv`` may follow, after a ``recv`` only ``send`` (the connect side
    starts with ``send``, the listen side with ``recv``). ``_may_send`` and
    ``_may_recv`` say whose turn it is (both False once closed), so the turn
    check on the per-message path is one attribute test. Subclasses call
    ``_begin_send`` (which checks the turn and returns the payload as bytes)
    or ``_begin_recv`` first, then ``_sent``/``_received`` once the operation
    succeeded, and implement ``_release`` (free sockets or memory; called
    once by ``close``).
    """

    def __init__(self, endpoint: str, role: str):
        self.endpoint = endpoint
        self.role = role
        self._may_send = role == CONNECT
        self._may_recv = role == LISTEN
        self._closed = False

    def __enter__(self):
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"<{type(self).__name__} {self.role} {self.endpoint} {state}>"

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._may_send = self._may_recv = False
        self._release()

    def _release(self) -> None:
        raise NotImplementedError

    def _error(self, what: str) -> TransportError:
        return TransportError(f"{self.endpoint}: {what}")

    def _begin_send(self, payload: bytes) -> bytes:
        """Check the turn; return the payload as ``bytes`` (bytes-like objects are copied)."""
        if not self._may_send:
            raise self._out_of_turn("send")
        if type(payload) is bytes:
            return payload
        if not isinstance(payload, (bytearray, memoryview)):
            raise self._error(f"payload must be bytes, not {type(payload).__name__}")
        return bytes(payload)

    def _begin_recv(self) -> None:
        if not self._may_recv:
            raise self._out_of_turn("recv")

    def _out_of_turn(self, call: str) -> TransportError:
        if self._closed:
            return self._error(f"{call}() on a closed channel")
        if call == "send":
            turn = "the reply to the previous request has not been received" \
                if self.role == CONNECT else "no request has been received to reply to"
        else:
            turn = "no request has been sent" if self.role == CONNECT \
                else "the previous request has not been answered with send()"
        return self._error(f"{call}() out of turn on the {self.role} side: {turn}")

    def _sent(self) -> None:
        self._may_send, self._may_recv = False, True

    def _received(self) -> None:
        self._may_send, self._may_recv = True, False
