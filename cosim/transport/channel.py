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

    ``_outstanding`` is True on the connect side between ``send`` and the
    reply's ``recv``, and on the listen side between the request's ``recv``
    and the reply's ``send``. Subclasses call ``_begin_send`` (which checks
    the turn and returns the payload as bytes) or ``_begin_recv`` first, then
    ``_sent``/``_received`` once the operation succeeded, and implement
    ``_release`` (free sockets or memory; called once by ``close``).
    """

    def __init__(self, endpoint: str, role: str):
        self.endpoint = endpoint
        self.role = role
        self._outstanding = False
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
        self._release()

    def _release(self) -> None:
        raise NotImplementedError

    def _error(self, what: str) -> TransportError:
        return TransportError(f"{self.endpoint}: {what}")

    def _begin_send(self, payload: bytes) -> bytes:
        """Check the turn; return the payload as ``bytes`` (bytes-like objects are copied)."""
        if self._closed:
            raise self._error("send() on a closed channel")
        if not isinstance(payload, (bytes, bytearray, memoryview)):
            raise self._error(f"payload must be bytes, not {type(payload).__name__}")
        if self._outstanding != (self.role == LISTEN):
            turn = "the reply to the previous request has not been received" \
                if self.role == CONNECT else "no request has been received to reply to"
            raise self._error(f"send() out of turn on the {self.role} side: {turn}")
        return payload if type(payload) is bytes else bytes(payload)

    def _begin_recv(self) -> None:
        if self._closed:
            raise self._error("recv() on a closed channel")
        if self._outstanding != (self.role == CONNECT):
            turn = "no request has been sent" if self.role == CONNECT \
                else "the previous request has not been answered with send()"
            raise self._error(f"recv() out of turn on the {self.role} side: {turn}")

    def _sent(self) -> None:
        self._outstanding = self.role == CONNECT

    def _received(self) -> None:
        self._outstanding = self.role == LISTEN
