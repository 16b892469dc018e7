"""The orchestrator's end of the bus: a channel to the controller, and its process.

By default the controller runs in its own process, started here as
``python -m cosim.cli controller serve --endpoint URL`` on a fresh endpoint of
the chosen transport; with ``attach`` the orchestrator connects to a
controller that already listens; ``inproc`` calls the controller session in
this process (no bus).
"""

from __future__ import annotations

import subprocess
import sys

from .controller_session import ControllerSession


class ControllerLink:
    def __init__(self, transport: str, controller: str, attach: str | None = None):
        from . import transport as bus
        self.transport = transport
        self.process: subprocess.Popen | None = None
        if transport == "inproc":
            from .transport.inproc import InprocChannel
            self.channel, self.endpoint = InprocChannel(ControllerSession(controller)), "inproc"
            return
        self.endpoint = attach or bus.free_endpoint(transport)
        if attach is None:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "cosim.cli", "controller", "serve",
                 "--controller", controller, "--endpoint", self.endpoint],
                stdin=subprocess.DEVNULL)
        self.channel = bus.connect(self.endpoint)

    def failure(self) -> str:
        """Why the controller may have stopped answering (for abort messages)."""
        if self.process is None:
            return f"controller at {self.endpoint} is not answering"
        code = self.process.poll()
        if code is None:
            return f"controller process {self.process.pid} is alive but not answering"
        return f"controller process {self.process.pid} exited with code {code}"

    def close(self, grace_s: float = 2.0) -> None:
        """Close the channel; a spawned controller gets ``grace_s`` to exit, then SIGTERM/SIGKILL.

        After a completed run the controller has received end-of-run and exits
        by itself; after an aborted one it is stopped.
        """
        self.channel.close()
        if self.process is None:
            return
        for stop in (None, self.process.terminate, self.process.kill):
            if stop is not None:
                stop()
            try:
                self.process.wait(grace_s)
                return
            except subprocess.TimeoutExpired:
                continue
