"""The lockstep co-simulation loop: plant FMU and controller, one exchange per tick.

Tick k is t = k * dt (integer ticks, time is never accumulated). Each tick:

1. read the plant outputs at t and sample the reference trajectory at t;
2. send the sensor frame (tick, outputs, trajectory) to the controller and
   wait for its command frame, which must echo the tick;
3. set the commanded plant inputs and ``doStep`` from t to t + dt;
4. notify the observers (``cosim.core.observer``) with the row (sensors,
   commands, diagnostics) and the tick's timings.

Neither side runs ahead: the plant waits for the commands, the controller for
the next sensor frame (the dissertation's blocking UDP exchange, Section 5.1).
The objects of the set-up are frozen out of Python's garbage collection for
the loop (``gc.freeze``): a full collection of them stalled a tick by 80-180 ms
once in a minute's run.
Whatever else a run does (writing results, timing, pacing, progress) is an
observer; they all learn how the loop ended, also when it fails part-way (a
controller that fails in ``step`` answers with an error frame whose one line
becomes the reason).
"""

from __future__ import annotations

import gc
import time
from typing import Sequence

import numpy as np

from controller.signals import Signal, selector, signals

from . import handshake
from .controller_link import ControllerLink
from .frames import END_OF_RUN, CommandFrame, ControllerFailed, FrameError, SensorFrame
from .observer import LoopObserver
from .plant import FmuPlant, PlantError
from .scenario import Scenario
from .transport import TransportError, TransportTimeout
from .trajectory import ReferenceTrajectory, TrajectoryStep, trajectory_signals

HANDSHAKE_TIMEOUT_S = 30.0  # the controller process imports numpy & co. first (and loads a compiled
                            # kernel from the cache the orchestrator warmed: Controller.prepare)
TRAJECTORY_BLOCK = 1000     # ticks of the reference trajectory computed at a time


class Lockstep:
    """The per-tick loop of one run, wired once from the plant and controller ports.

    One row buffer holds a tick's values in column order (plant outputs,
    trajectory, commands, diagnostics); the plant reads its outputs into it,
    the sensor frame is packed from it, the command frame unpacked into it,
    the plant's commanded inputs set from it and the observers read it: a
    tick copies each value once or twice and allocates little beyond the two
    payloads.
    """

    def __init__(self, scenario: Scenario, plant: FmuPlant, link: ControllerLink):
        self.scenario, self.plant, self.link = scenario, plant, link
        self.dt = scenario.step_size
        self.trajectory = ReferenceTrajectory(
            [TrajectoryStep(**s.model_dump()) for s in scenario.trajectory.steps],
            scenario.trajectory.tau, self.dt)
        self.sensors = signals(plant.output_names, plant.units, plant.descriptions) \
            + trajectory_signals()
        plant_inputs = signals(plant.input_names, plant.units, plant.descriptions)
        self.ports = self._handshake(plant_inputs)
        commands = tuple(plant_inputs[i] for i in selector(plant_inputs, self.ports.outputs))
        self.columns = self.sensors + commands + tuple(
            Signal(f"diag.{s.name}", s.unit, s.description) for s in self.ports.diagnostics)
        self.row = np.zeros(len(self.columns), dtype="<f8")
        n_plant, n_sensors = len(plant.output_names), len(self.sensors)
        plant.bind_outputs(self.row[:n_plant])
        self.reference = self.row[n_plant:n_sensors]
        plant.bind_commands([s.name for s in commands], self.row[n_sensors:n_sensors + len(commands)])
        self.sensor_frame = SensorFrame(n_sensors, self.row[:n_sensors])
        self.command_frame = CommandFrame(len(self.columns) - n_sensors, self.row[n_sensors:])

    def _handshake(self, plant_inputs: tuple[Signal, ...]) -> handshake.ControllerPorts:
        c = self.scenario.controller
        self.link.channel.send(handshake.request(c.name, c.params, self.dt, self.sensors, plant_inputs))
        ports = handshake.parse_reply(self.link.recv_handshake(HANDSHAKE_TIMEOUT_S))
        handshake.check_ports(ports, self.sensors, plant_inputs)
        return ports

    def run(self, observers: Sequence[LoopObserver]) -> tuple[str, str, int]:
        """Every tick, then end-of-run to the controller; ``(status, reason, last completed
        tick)``. Each observer that started is told the end, however the loop ends."""
        tick, last = -1, -1       # the tick in progress, the last one the observers were told of
        plant, channel, row, n_ticks = self.plant, self.link.channel, self.row, self.scenario.n_ticks
        sensor_frame, command_frame, clock = self.sensor_frame, self.command_frame, time.perf_counter_ns
        timeout = self.scenario.bus.timeout
        status, reason, started = "aborted", "the loop raised", []
        gc.freeze()     # the set-up's objects: no garbage collection scans them during the ticks
        try:
            for observer in observers:
                observer.start(self.columns, self.dt, n_ticks)
                started.append(observer)
            notify = tuple(observer.tick for observer in observers)
            for tick in range(n_ticks):
                if tick % TRAJECTORY_BLOCK == 0:
                    references = self.trajectory.block(min(TRAJECTORY_BLOCK, n_ticks - tick))
                plant.read_outputs()
                self.reference[:] = references[tick % TRAJECTORY_BLOCK]
                payload = sensor_frame.encode(tick)
                t0 = clock()
                channel.send(payload)
                reply = channel.recv(timeout)
                t1 = clock()
                compute_ns = command_frame.decode(reply, tick)
                plant.write_commands()
                plant.step(tick)
                t2 = clock()
                for tick_done in notify:
                    tick_done(tick, row, t2 - t1, t1 - t0, compute_ns)
                last = tick
            self._end_session()
            status, reason = "completed", ""
        except (KeyboardInterrupt, FrameError, ControllerFailed, PlantError, TransportError) as err:
            reason = self._abort_reason(err, tick)
        finally:
            gc.unfreeze()
            _tell_the_end(started, status, reason, last)
        return status, reason, last

    def _abort_reason(self, err: BaseException, tick: int) -> str:
        if isinstance(err, KeyboardInterrupt):
            return "interrupted"
        if isinstance(err, PlantError):
            return str(err)
        if isinstance(err, TransportTimeout):
            return (f"tick {tick}: no command frame within {self.scenario.bus.timeout:g} s: "
                    f"{self.link.failure()}")
        return f"tick {tick}: {err}"

    def _end_session(self) -> None:
        self.link.channel.send(END_OF_RUN)
        self.link.channel.recv(self.scenario.bus.timeout)


def _tell_the_end(observers: Sequence[LoopObserver], status: str, reason: str, last: int) -> None:
    """``end`` to every observer, also when one of them raises (a failing progress bar must not
    keep the result writer from closing its file); the first such exception is raised after
    all were told."""
    failure: BaseException | None = None
    for observer in observers:
        try:
            observer.end(status, reason, last)
        except BaseException as err:    # also KeyboardInterrupt: the others still close
            failure = failure or err
    if failure is not None:
        raise failure
