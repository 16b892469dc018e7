"""A controller process that misbehaves at a given tick, for the orchestrator's failure tests.

Usage: python lockstep_faults.py ENDPOINT MODE TICK, with MODE one of
``die`` (the process exits), ``hang`` (stops answering), ``wrong-tick`` (echoes
tick + 1), ``short`` (a frame one byte short), ``error`` (an error frame, as a
controller whose step raised). Before TICK it behaves exactly
like the real controller session (whatever controller the handshake names).
"""

from __future__ import annotations

import os
import sys
import time

from cosim.core.controller_session import ControllerSession, serve
from cosim.core.transport import listen


class FaultySession(ControllerSession):
    answers_in_place = False     # its faults rewrite the replies of handle

    def __init__(self, mode: str, at_tick: int):
        super().__init__()
        self.mode, self.at_tick, self.ticks = mode, at_tick, 0

    def handle(self, payload: bytes) -> bytes:
        opening = self.controller is None
        reply = super().handle(payload)
        if opening or not payload:
            return reply
        tick = self.ticks
        self.ticks += 1
        if tick < self.at_tick:
            return reply
        if self.mode == "die":
            os._exit(3)
        if self.mode == "hang":
            time.sleep(3600)
        if self.mode == "wrong-tick":
            return (tick + 1).to_bytes(8, "little") + reply[8:]
        if self.mode == "error":
            return self._command.encode_error(tick, "the controller failed on purpose")
        return reply[:-1]


def main() -> int:
    endpoint, mode, tick = sys.argv[1], sys.argv[2], int(sys.argv[3])
    with listen(endpoint) as channel:
        return serve(channel, FaultySession(mode, tick))


if __name__ == "__main__":
    sys.exit(main())
