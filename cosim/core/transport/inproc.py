"""``inproc``: a Channel whose peer is a controller session in this process (no bus)."""

from __future__ import annotations


class InprocChannel:
    """``send`` hands the request to the session; ``recv`` returns its reply."""

    endpoint = "inproc"

    def __init__(self, session):
        self._session = session
        self._reply: bytes | None = None

    def send(self, payload: bytes) -> None:
        self._reply = self._session.handle(payload)

    def recv(self, timeout: float) -> bytes:
        reply, self._reply = self._reply, None
        if reply is None:
            raise RuntimeError("inproc channel: recv without a preceding send")
        return reply

    def close(self) -> None:
        self._reply = None

    def __enter__(self) -> "InprocChannel":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
