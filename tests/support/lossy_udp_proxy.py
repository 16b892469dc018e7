"""A UDP relay that loses datagrams on purpose: the test shim of the UDP transport tests."""

from __future__ import annotations

import random
import select
import socket
import threading


class LossyProxy(threading.Thread):
    """UDP relay between a client and a server that drops (and optionally duplicates) datagrams.

    A seeded RNG decides per datagram. A duplicated datagram is held back and
    sent again after the next datagram in the same direction, so the receiver
    also sees old datagrams out of order.
    """

    def __init__(self, server_port: int, drop: float, duplicate: float = 0.0, seed: int = 1):
        super().__init__(daemon=True)
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.connect(("127.0.0.1", server_port))
        self.endpoint = f"udp://127.0.0.1:{self.front.getsockname()[1]}"
        self.drop, self.duplicate = drop, duplicate
        self.rng = random.Random(seed)
        self.dropped = {"request": 0, "reply": 0}
        self.duplicated = {"request": 0, "reply": 0}
        self._client = None
        self._held = {"request": [], "reply": []}
        self._halt = threading.Event()

    def run(self) -> None:
        while not self._halt.is_set():
            readable, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for sock in readable:
                try:
                    data, address = sock.recvfrom(65536)
                except ConnectionRefusedError:
                    continue
                if sock is self.front:
                    self._client = address
                self._relay("request" if sock is self.front else "reply", data)

    def _relay(self, direction: str, data: bytes) -> None:
        out = self.back.send if direction == "request" else (lambda d: self.front.sendto(d, self._client))
        held = self._held[direction]
        if self.rng.random() < self.drop:
            self.dropped[direction] += 1
        else:
            self._send(out, data)
            if self.rng.random() < self.duplicate:
                self.duplicated[direction] += 1
                held.append(data)
                return
        while held:
            self._send(out, held.pop(0))

    @staticmethod
    def _send(out, data: bytes) -> None:
        try:
            out(data)
        except ConnectionRefusedError:
            pass

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=5)
        self.front.close()
        self.back.close()
