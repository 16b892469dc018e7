"""The lockstep co-simulation loop: plant FMU and controller, one exchange per tick.

Tick k is t = k * dt (integer ticks, time is never accumulated). Each tick:

1. read the plant outputs at t and sample the reference trajectory at t;
2. send the sensor frame (tick, outputs, trajectory) to the controller and
   wait for its command frame, which must echo the tick;
3. set the commanded plant inputs and ``doStep`` from t to t + dt;
4. append the row (sensors, commands, diagnostics) to the results.

Neither side runs ahead: the plant waits for the commands, the controller for
the next sensor frame (the dissertation's blocking UDP exchange, Section 5.1).
A run that fails part-way keeps every completed tick and records why (a
controller that fails in ``step`` answers with an error frame whose one line
becomes the reason).
"""

from __future__ import annotations

import dataclasses
import datetime as dt_
import sys
import time
from pathlib import Path

import numpy as np

from controller import registry
from controller.signals import Signal, selector, signals

from . import handshake
from .controller_link import ControllerLink
from .frames import END_OF_RUN, CommandFrame, ControllerFailed, FrameError, SensorFrame
from .plant import FmuPlant, PlantError, PlantParameterError
from .provenance import provenance
from .results import ResultWriter, write_run_json
from .scenario import Scenario
from .timing import TickTimer
from .transport import TransportError, TransportTimeout
from .trajectory import ReferenceTrajectory, TrajectoryStep, trajectory_signals

HANDSHAKE_TIMEOUT_S = 30.0  # the controller process imports numpy & co. first
TRAJECTORY_BLOCK = 1000     # ticks of the reference trajectory computed at a time


@dataclasses.dataclass
class RunOutcome:
    out_dir: Path
    status: str          # "completed" or "aborted"
    reason: str
    last_tick: int       # last completed tick, -1 if none
    exit_code: int       # 0 completed, 1 aborted, 130 interrupted


def default_out_dir(scenario: Scenario) -> Path:
    stamp = dt_.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("results") / f"{scenario.name}-{scenario.controller.name}-{stamp}"


def run_scenario(scenario: Scenario, fmu_path: Path, out_dir: Path, *, transport: str | None = None,
                 attach: str | None = None, realtime: bool = False,
                 progress: bool = False, scenario_file: str | None = None) -> RunOutcome:
    """Run ``scenario`` against the plant FMU ``fmu_path``; results into ``out_dir``.

    Raises ``handshake.HandshakeError`` or a ``TransportError`` when the session
    cannot be opened (``run.json`` then says so); every later failure ends the
    run with status ``aborted``, its reason and the last completed tick.
    """
    transport = transport or scenario.bus.transport
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    record = {"scenario": scenario.model_dump(mode="json"), "scenario_file": scenario_file,
              "transport": transport, "status": "running", "reason": "", "last_tick": -1,
              "ticks_planned": scenario.n_ticks, "metrics": {}}
    parameters = start_parameters(scenario, fmu_path)
    record["plant_parameters"] = parameters
    with FmuPlant(fmu_path, scenario.step_size, parameters) as plant:
        record.update(provenance(fmu_path, plant.guid))
        write_run_json(out_dir, record)
        link = None
        try:
            link = ControllerLink(transport, scenario.controller.name, attach, scenario.bus.udp_poll)
            loop = _Lockstep(scenario, plant, link, realtime)
        except (handshake.HandshakeError, TransportError) as err:
            record.update(status="aborted", reason=f"session not opened: {err}")
            write_run_json(out_dir, record)
            if link is not None:
                link.close()
            raise
        record["frame_bytes"] = {"sensor": loop.sensor_frame.nbytes,
                                 "command": loop.command_frame.nbytes}
        writer = ResultWriter(out_dir, loop.columns, scenario.step_size,
                              scenario.output.row_group_ticks, scenario.output.csv)
        try:
            status, reason, last_tick = loop.run(writer, progress)
        finally:
            rows = writer.close()
            link.close()
    record.update(status=status, reason=reason, last_tick=last_tick, rows=rows,
                  timing=loop.timer.summary() | {"overruns": loop.overruns})
    write_run_json(out_dir, record)
    exit_code = 0 if status == "completed" else 130 if reason == "interrupted" else 1
    return RunOutcome(out_dir, status, reason, last_tick, exit_code)


SEED_PARAMETERS = {"RoverPlant": "uneven_seed"}
"""The plant parameter that the scenario's ``seed`` sets (unless the scenario sets it itself)."""


def start_parameters(scenario: Scenario, fmu_path: Path) -> dict[str, float]:
    """The scenario's plant parameters (its seed in the plant's seed parameter), those the
    controller needs set over them, and the equilibrium start values of the start pose when
    there is one (``cosim.rover_start``)."""
    parameters = dict(scenario.plant.parameters)
    if scenario.plant.model in SEED_PARAMETERS:
        parameters.setdefault(SEED_PARAMETERS[scenario.plant.model], float(scenario.seed))
    parameters.update(registry.controller_class(scenario.controller.name).plant_parameters)
    start = scenario.plant.start
    if start is None:
        return parameters
    from .rover_start import equilibrium_parameters
    try:
        return equilibrium_parameters(fmu_path, start.x, start.y, start.yaw, parameters)
    except KeyError as err:
        raise PlantParameterError(f"{Path(fmu_path).name} has no parameter {err} "
                                  "(plant.parameters)") from None


class _Lockstep:
    """The per-tick loop of one run, wired once from the plant and controller ports.

    One row buffer holds a tick's values in column order (plant outputs,
    trajectory, commands, diagnostics); the plant reads its outputs into it,
    the sensor frame is packed from it, the command frame unpacked into it,
    the plant's commanded inputs set from it and the row appended from it: a
    tick copies each value once or twice and allocates little beyond the two
    payloads.
    """

    def __init__(self, scenario: Scenario, plant: FmuPlant, link: ControllerLink, realtime: bool):
        self.scenario, self.plant, self.link, self.realtime = scenario, plant, link, realtime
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
        self.timer = TickTimer(scenario.n_ticks, self.dt)
        self.overruns = 0

    def _handshake(self, plant_inputs: tuple[Signal, ...]) -> handshake.ControllerPorts:
        c = self.scenario.controller
        self.link.channel.send(handshake.request(c.name, c.params, self.dt, self.sensors, plant_inputs))
        ports = handshake.parse_reply(self.link.channel.recv(HANDSHAKE_TIMEOUT_S))
        handshake.check_ports(ports, self.sensors, plant_inputs)
        return ports

    def run(self, writer: ResultWriter, progress: bool) -> tuple[str, str, int]:
        """``(status, reason, last completed tick)``."""
        tick, last = -1, -1       # the tick in progress, the last one whose row is written
        plant, channel, row, n_ticks = self.plant, self.link.channel, self.row, self.scenario.n_ticks
        sensor_frame, command_frame, clock = self.sensor_frame, self.command_frame, time.perf_counter_ns
        wall_start, next_report = time.perf_counter(), 0.0
        timeout = self.scenario.bus.timeout
        self.timer.start()
        try:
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
                writer.append(tick, row)
                last = tick
                if self.realtime:
                    self._pace(wall_start, tick)
                self.timer.record(t2 - t1, t1 - t0, compute_ns)
                if progress and time.perf_counter() >= next_report:
                    next_report = time.perf_counter() + 0.5
                    self._report(tick)
            self._end_session()
            return "completed", "", last
        except KeyboardInterrupt:
            return "aborted", "interrupted", last
        except (FrameError, ControllerFailed) as err:
            return "aborted", f"tick {tick}: {err}", last
        except PlantError as err:
            return "aborted", str(err), last
        except TransportTimeout:
            return "aborted", (f"tick {tick}: no command frame within {timeout:g} s: "
                               f"{self.link.failure()}"), last
        except TransportError as err:
            return "aborted", f"tick {tick}: {err}", last
        finally:
            if progress:
                sys.stderr.write("\n")

    def _end_session(self) -> None:
        self.link.channel.send(END_OF_RUN)
        self.link.channel.recv(self.scenario.bus.timeout)

    def _pace(self, wall_start: float, tick: int) -> None:
        target = wall_start + (tick + 1) * self.dt
        lag = target - time.perf_counter()
        if lag > 0:
            time.sleep(lag)
        else:
            self.overruns += 1

    def _report(self, tick: int) -> None:
        t = (tick + 1) * self.dt
        sys.stderr.write(f"\r  t = {t:8.3f} / {self.scenario.duration:g} s   "
                         f"RTF {self.timer.rtf_total():6.1f}")
        sys.stderr.flush()
