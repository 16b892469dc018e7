"""Bus frames, the handshake checks and the openloop controller."""

from __future__ import annotations

import numpy as np
import pytest

from controller.openloop import OpenLoop
from controller.base import ControllerConfigError
from controller.signals import Signal
from cosim import handshake
from cosim.controller_session import ControllerSession
from cosim.frames import CommandFrame, FrameError, SensorFrame


def test_frames_round_trip_bit_exactly():
    values = np.array([np.pi, -0.0, 1e-300, np.nextafter(1.0, 2.0)])
    frame = SensorFrame(4)
    tick, decoded = frame.decode(frame.encode(7, values))
    assert tick == 7 and decoded.tobytes() == values.tobytes()
    command = CommandFrame(2)
    compute_ns, out = command.decode(command.encode(9, 1234, values[:2]), expected_tick=9)
    assert compute_ns == 1234 and out.tobytes() == values[:2].tobytes()


def test_malformed_and_out_of_order_frames_are_refused():
    command = CommandFrame(2)
    payload = command.encode(5, 0, np.zeros(2))
    with pytest.raises(FrameError, match="expected tick 6, got tick 5"):
        command.decode(payload, expected_tick=6)
    with pytest.raises(FrameError, match="malformed command frame: 31 bytes, expected 32"):
        command.decode(payload[:-1], expected_tick=5)


SENSORS = (Signal("omega", "rad/s"), Signal("ref.v_x", "m/s"))
PLANT_INPUTS = (Signal("T_cmd", "N.m"), Signal("omega_cmd", "rad/s"))


def open_session(params: dict) -> tuple[ControllerSession, bytes]:
    session = ControllerSession()
    return session, session.handle(handshake.request("openloop", params, 1e-3, SENSORS, PLANT_INPUTS))


def test_session_answers_ticks_with_the_schedule():
    session, reply = open_session({"commands": {"omega_cmd": [[0.0, 0.0], [0.002, 0.5]]}})
    ports = handshake.parse_reply(reply)
    assert [s.name for s in ports.outputs] == ["omega_cmd"]
    sensor, command = SensorFrame(2), CommandFrame(1)
    answers = [command.decode(session.handle(sensor.encode(k, np.zeros(2))), k)[1][0]
               for k in range(4)]
    assert answers == [0.0, 0.0, 0.5, 0.5]
    assert session.handle(b"") == b"" and session.finished


def test_schema_mismatch_is_refused_with_names():
    _, reply = open_session({"commands": {"F_push": [[0.0, 1.0]]}})
    with pytest.raises(handshake.HandshakeError, match="'F_push' is not a plant input"):
        handshake.parse_reply(reply)
    _, reply = open_session({"commands": {"T_cmd": [[0.0, 1.0]]}, "units": {"T_cmd": "N"}})
    with pytest.raises(handshake.HandshakeError, match="in 'N', plant input in 'N.m'"):
        handshake.parse_reply(reply)


def test_protocol_version_mismatch():
    with pytest.raises(handshake.HandshakeError, match="protocol 99, expected 1"):
        handshake.parse_reply(b'{"protocol": 99}')


def test_openloop_rejects_bad_schedules():
    with pytest.raises(ControllerConfigError, match="commands.T_cmd: times must increase"):
        OpenLoop().reset({"commands": {"T_cmd": [[1.0, 0.0], [0.5, 1.0]]}}, 1e-3)
    with pytest.raises(ControllerConfigError, match="is not a list of"):
        OpenLoop().reset({"commands": {"T_cmd": 3}}, 1e-3)
