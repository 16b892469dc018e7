"""Transport layer: lockstep request/reply over zmq (tcp, ipc), UDP (blocking, busy) and shm.

The listen side runs in a separate process: this file run as a script,
``python tests/test_transport.py echo ENDPOINT``, is an echo server that
answers each request with ``delivery count (uint64 LE) + request reversed``
and stops after answering ``b"quit"``. The count shows how often the server
application saw a request, so lost or duplicate deliveries are visible.

Timeouts are generous and nothing asserts speed: these machines are shared
and have 2 cores. The only upper bound is the one the contract promises: a
TransportTimeout within ``timeout + 0.5 s`` once the peer is gone, beyond
what the machine adds to a plain ``time.sleep`` of the timeout at that moment
(``sleep_overshoot``: under a load of 6 a 1 s wait measured 1.8-2.4 s).
"""

from __future__ import annotations

import os
import random
import re
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))

from cosim.core.transport import (Channel, EndpointInUse, TransportError, TransportTimeout,  # noqa: E402
                             connect, free_endpoint, listen, parse_endpoint)
from cosim.core.transport import udp_channel  # noqa: E402
from support.lossy_udp_proxy import LossyProxy  # noqa: E402

QUIT = b"quit"
TIMEOUT = 30.0            # per reply in the correctness tests: no test waits this long unless broken
SERVER_START = 60.0       # a loaded machine may take long to start Python
KINDS = ["zmq", "zmq-ipc", "udp", "udp-busy", "shm"]
EXCHANGES = 2000


# ----------------------------------------------------------------- echo server (subprocess)

def echo_reply(count: int, request: bytes) -> bytes:
    return count.to_bytes(8, "little") + request[::-1]


def serve_echo(endpoint: str, idle_timeout: float = 60.0) -> int:
    """Answer requests until ``b"quit"``; print ``ready`` once listening, ``served N`` at the end."""
    try:
        channel = listen(endpoint)
    except EndpointInUse as exc:
        print(f"in-use {exc}", flush=True)
        return 3
    count = 0
    with channel:
        print("ready", flush=True)
        while True:
            request = channel.recv(idle_timeout)
            count += 1
            channel.send(echo_reply(count, request))
            if request == QUIT:
                break
    print(f"served {count}", flush=True)
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "echo":
        sys.exit("usage: test_transport.py echo ENDPOINT")
    sys.exit(serve_echo(sys.argv[2]))

import pytest  # noqa: E402  (not needed by the echo server)


class EchoServer:
    """The echo server in a subprocess; ``with`` waits for ``ready`` and kills it at the end."""

    def __init__(self, endpoint: str):
        self.endpoint = endpoint
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
        self.proc = subprocess.Popen([sys.executable, __file__, "echo", endpoint],
                                     stdout=subprocess.PIPE, text=True, env=env)

    def __enter__(self) -> "EchoServer":
        line = self._line(SERVER_START)
        if line != "ready":
            self.kill()
            raise AssertionError(f"echo server on {self.endpoint} did not start: {line!r}")
        return self

    def __exit__(self, *exc_info) -> None:
        self.kill()

    def _line(self, timeout: float) -> str:
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        return self.proc.stdout.readline().strip() if ready else "<no output>"

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=SERVER_START)
        self.proc.stdout.close()
        parsed = parse_endpoint(self.endpoint)
        if parsed.scheme == "zmq+ipc" and Path(parsed.path).exists():
            Path(parsed.path).unlink()  # a killed listener leaves its socket file behind

    def quit(self, channel: Channel, expected_count: int) -> None:
        """Send ``quit`` as request number ``expected_count``; the server must exit cleanly."""
        channel.send(QUIT)
        assert channel.recv(TIMEOUT) == echo_reply(expected_count, QUIT)
        assert self._line(SERVER_START) == f"served {expected_count}"
        assert self.proc.wait(timeout=SERVER_START) == 0


def endpoint_for(kind: str) -> str:
    if kind == "udp-busy":
        return free_endpoint("udp") + "?poll=busy"
    return free_endpoint(kind)


LARGEST = udp_channel.MAX_PAYLOAD - 8  # the echo adds the 8-byte count


def payload_sizes(rng: random.Random, n: int) -> list[int]:
    """Sizes 0..LARGEST: the edges first, then a mix of small, typical and large ones."""
    edges = [0, 1, 7, 8, 640, 4095, 4096, LARGEST - 1, LARGEST]
    mix = [rng.choice([rng.randint(0, 64), rng.randint(100, 4000), rng.randint(0, LARGEST)])
           for _ in range(n - len(edges))]
    return [size if size != len(QUIT) else size + 1 for size in (edges + mix)[:n]]


def exchange_many(channel: Channel, n: int, seed: int, first_count: int = 1) -> None:
    """``n`` request/reply round trips; each reply must be the echo of its own request."""
    rng = random.Random(seed)
    for i, size in enumerate(payload_sizes(rng, n)):
        request = rng.randbytes(size)
        channel.send(request)
        reply = channel.recv(TIMEOUT)
        assert reply == echo_reply(first_count + i, request), f"exchange {i} (size {size})"


# ----------------------------------------------------------------- round trips, timeouts, in use

@pytest.mark.parametrize("kind", KINDS)
def test_round_trips_arrive_exactly_once_and_in_order(kind):
    endpoint = endpoint_for(kind)
    with EchoServer(endpoint) as server, connect(endpoint) as channel:
        assert isinstance(channel, Channel) and channel.endpoint == endpoint
        exchange_many(channel, EXCHANGES, seed=len(kind))
        server.quit(channel, EXCHANGES + 1)
    parsed = parse_endpoint(endpoint)
    if kind == "shm":
        assert not Path("/dev/shm", parsed.path).exists(), "creator must unlink the block on close"
    if kind == "zmq-ipc":
        assert not Path(parsed.path).exists(), "the ipc socket file must be gone after close"


def sleep_overshoot(seconds: float) -> float:
    """How much longer than ``seconds`` a plain ``time.sleep(seconds)`` takes now: the delay
    that the machine's load, not the transport, adds to a wait of that length."""
    start = time.perf_counter()
    time.sleep(seconds)
    return max(time.perf_counter() - start - seconds, 0.0)


@pytest.mark.parametrize("kind", KINDS)
def test_connect_side_times_out_when_the_peer_is_killed(kind):
    endpoint = endpoint_for(kind)
    timeout = 1.0
    with EchoServer(endpoint) as server, connect(endpoint) as channel:
        exchange_many(channel, 20, seed=3)
        server.kill()
        channel.send(b"anyone there?")
        for _ in range(2):  # a timed-out request stays outstanding: waiting again times out again
            start = time.perf_counter()
            with pytest.raises(TransportTimeout, match=re.escape(endpoint)):
                channel.recv(timeout)
            elapsed = time.perf_counter() - start
            assert timeout - 0.01 <= elapsed < timeout + 0.5 + sleep_overshoot(timeout), elapsed
        with pytest.raises(TransportError, match="out of turn"):
            channel.send(b"a second request before the first was answered")


@pytest.mark.parametrize("kind", KINDS)
def test_connect_side_times_out_when_nobody_listens(kind):
    endpoint = endpoint_for(kind)
    with connect(endpoint) as channel:
        channel.send(b"hello")
        start = time.perf_counter()
        with pytest.raises(TransportTimeout):
            channel.recv(0.5)
        assert time.perf_counter() - start < 0.5 + 0.5 + sleep_overshoot(0.5)


@pytest.mark.parametrize("kind", KINDS)
def test_listen_side_times_out_without_requests(kind):
    with listen(endpoint_for(kind)) as channel:
        start = time.perf_counter()
        with pytest.raises(TransportTimeout, match="no request"):
            channel.recv(0.3)
        assert 0.29 <= time.perf_counter() - start < 0.3 + 0.5 + sleep_overshoot(0.3)


@pytest.mark.parametrize("kind", ["zmq", "zmq-ipc", "udp", "shm"])
def test_second_listen_on_the_same_endpoint_is_in_use(kind):
    endpoint = endpoint_for(kind)
    with EchoServer(endpoint) as server:
        with pytest.raises(EndpointInUse, match=re.escape(endpoint)):
            listen(endpoint)
        with connect(endpoint) as channel:  # the first listener is unharmed
            exchange_many(channel, 10, seed=5)
            server.quit(channel, 11)


@pytest.mark.parametrize("kind", ["zmq", "zmq-ipc", "udp", "shm"])
def test_endpoint_is_free_again_after_close(kind):
    endpoint = endpoint_for(kind)
    listen(endpoint).close()
    with listen(endpoint) as channel:
        channel.close()  # close is idempotent, also inside ``with``


@pytest.mark.parametrize("kind", ["zmq", "zmq-ipc", "udp", "shm"])
def test_listen_side_reads_the_handshake_sent_before_it_started(kind):
    """The orchestrator spawns the controller and sends at once: nothing may get lost."""
    endpoint = endpoint_for(kind)
    with connect(endpoint) as channel:
        channel.send(b'{"hello": 1}')
        with EchoServer(endpoint) as server:
            assert channel.recv(TIMEOUT) == echo_reply(1, b'{"hello": 1}')
            exchange_many(channel, 10, seed=6, first_count=2)
            server.quit(channel, 12)


# ----------------------------------------------------------------- UDP reliability

@pytest.mark.slow
@pytest.mark.parametrize("poll", ["", "?poll=busy"])
def test_udp_exchanges_survive_5_percent_loss_each_way(poll):
    server_endpoint = free_endpoint("udp") + poll
    proxy = LossyProxy(parse_endpoint(server_endpoint).port, drop=0.05, seed=2024)
    proxy.start()
    try:
        with EchoServer(server_endpoint) as server, connect(proxy.endpoint + poll) as channel:
            exchange_many(channel, EXCHANGES, seed=11)  # the reply count proves single delivery
            server.quit(channel, EXCHANGES + 1)
    finally:
        proxy.stop()
    assert proxy.dropped["request"] > 20 and proxy.dropped["reply"] > 20, proxy.dropped


@pytest.mark.slow
def test_udp_exchanges_survive_loss_duplicates_and_reordering():
    server_endpoint = free_endpoint("udp")
    proxy = LossyProxy(parse_endpoint(server_endpoint).port, drop=0.05, duplicate=0.05, seed=7)
    proxy.start()
    try:
        with EchoServer(server_endpoint) as server, connect(proxy.endpoint) as channel:
            exchange_many(channel, 1000, seed=12)
            server.quit(channel, 1001)
    finally:
        proxy.stop()
    assert proxy.duplicated["request"] > 10 and proxy.duplicated["reply"] > 10, proxy.duplicated


def test_udp_listen_side_answers_duplicates_from_cache_and_drops_stale_requests():
    endpoint = free_endpoint("udp")
    pack, REQUEST, REPLY = udp_channel.pack, udp_channel.REQUEST, udp_channel.REPLY
    with EchoServer(endpoint) as server, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        raw.connect(("127.0.0.1", parse_endpoint(endpoint).port))
        raw.settimeout(TIMEOUT)
        session, other = 0xC0FFEE, 0xBEEF

        raw.send(pack(REQUEST, session, 1, b"a"))
        first = raw.recv(65536)
        assert first == pack(REPLY, session, 1, echo_reply(1, b"a"))
        raw.send(pack(REQUEST, session, 1, b"a"))            # duplicate: cached reply, no delivery
        assert raw.recv(65536) == first
        for junk in [b"xx", b"XXXX" + first[4:], pack(REPLY, session, 2, b"b"),
                     pack(REQUEST, session, 3, b"gap"), pack(REQUEST, other, 2, b"not a start")]:
            raw.send(junk)                                   # all dropped without an answer
        raw.send(pack(REQUEST, session, 2, b"b"))
        assert raw.recv(65536) == pack(REPLY, session, 2, echo_reply(2, b"b"))
        raw.send(pack(REQUEST, session, 1, b"a"))            # stale: dropped
        raw.send(pack(REQUEST, other, 1, b"new"))            # a new session takes over
        assert raw.recv(65536) == pack(REPLY, other, 1, echo_reply(3, b"new"))
        raw.send(pack(REQUEST, session, 3, b"old session"))  # dropped
        with connect(endpoint) as channel:                   # and another new session
            exchange_many(channel, 5, seed=13, first_count=4)
            server.quit(channel, 9)


def test_udp_refuses_payloads_over_the_datagram_limit():
    with connect(free_endpoint("udp")) as channel:
        with pytest.raises(TransportError, match="exceeds"):
            channel.send(bytes(udp_channel.MAX_PAYLOAD + 1))
        channel.send(bytes(udp_channel.MAX_PAYLOAD))  # the limit itself is fine


# ----------------------------------------------------------------- shm specifics

def test_shm_refuses_payloads_over_the_slot_capacity():
    endpoint = free_endpoint("shm") + "?size=1024"
    with listen(endpoint) as server, connect(endpoint) as client:
        client.send(bytes(1024))
        assert server.recv(TIMEOUT) == bytes(1024)
        with pytest.raises(TransportError, match="capacity"):
            server.send(bytes(1025))
        server.send(b"ok")
        assert client.recv(TIMEOUT) == b"ok"
        with pytest.raises(TransportError, match="capacity"):
            client.send(bytes(1025))


def test_shm_in_one_process_and_a_bytes_like_payload():
    endpoint = free_endpoint("shm")
    with listen(endpoint) as server, connect(endpoint) as client:
        for i in range(50):
            client.send(memoryview(bytearray([i]) * 100))
            assert server.recv(TIMEOUT) == bytes([i]) * 100
            server.send(bytearray(b"r%d" % i))
            assert client.recv(TIMEOUT) == b"r%d" % i


@pytest.mark.parametrize("kind", ["shm", "udp-busy"])
def test_late_answers_reach_a_reader_that_stopped_spinning(kind):
    """Each answer comes 20 ms late, long after any spin: the reader sleeps (futex, poll) and
    still receives every one, and both sides keep taking turns."""
    endpoint = endpoint_for(kind)
    with listen(endpoint) as server, connect(endpoint) as client:
        def answer_late():
            for _ in range(5):
                request = server.recv(TIMEOUT)
                time.sleep(0.02)
                server.send(request + b"!")
        peer = threading.Thread(target=answer_late)
        peer.start()
        for i in range(5):
            client.send(b"%d" % i)
            assert client.recv(TIMEOUT) == b"%d!" % i
        peer.join()


# ----------------------------------------------------------------- turn-taking, closing, endpoints

@pytest.mark.parametrize("kind", ["zmq", "udp", "shm"])
def test_out_of_turn_calls_and_closed_channels_raise(kind):
    endpoint = endpoint_for(kind)
    with listen(endpoint) as server, connect(endpoint) as client:
        with pytest.raises(TransportError, match="out of turn"):
            client.recv(0.1)
        with pytest.raises(TransportError, match="out of turn"):
            server.send(b"unasked")
        client.send(b"q")
        with pytest.raises(TransportError, match="out of turn"):
            client.send(b"q2")
        assert server.recv(TIMEOUT) == b"q"
        with pytest.raises(TransportError, match="out of turn"):
            server.recv(0.1)
        server.send(b"r")
        assert client.recv(TIMEOUT) == b"r"
        client.close()
        client.close()
        with pytest.raises(TransportError, match="closed"):
            client.send(b"after close")


@pytest.mark.parametrize("url, expected", [
    ("zmq+tcp://127.0.0.1:5555", ("zmq+tcp", "127.0.0.1", 5555, "")),
    ("zmq+ipc:///tmp/x.sock", ("zmq+ipc", "", 0, "/tmp/x.sock")),
    ("udp://localhost:9?poll=busy", ("udp", "localhost", 9, "")),
    ("shm://rover-1_a.b", ("shm", "", 0, "rover-1_a.b")),
])
def test_endpoint_urls_parse(url, expected):
    parsed = parse_endpoint(url)
    assert (parsed.scheme, parsed.host, parsed.port, parsed.path) == expected


@pytest.mark.parametrize("url", [
    "tcp://127.0.0.1:5555", "zmq+tcp://127.0.0.1", "udp://127.0.0.1:99999", "udp://:5",
    "zmq+ipc://relative.sock", "shm://a/b", "shm://", "udp://127.0.0.1:5?poll=fast",
    "udp://127.0.0.1:5?speed=1", "shm://x?size=big", "zmq+tcp://127.0.0.1:5#frag",
])
def test_bad_endpoint_urls_are_refused_with_the_url_in_the_message(url):
    with pytest.raises(TransportError, match=re.escape(url)):
        parse_endpoint(url)


def test_free_endpoints_are_distinct_and_parse():
    for kind in ["zmq", "zmq-ipc", "udp", "shm"]:
        first, second = free_endpoint(kind), free_endpoint(kind)
        assert first != second or kind in ("zmq", "udp")  # ports may repeat once released
        parse_endpoint(first)
    with pytest.raises(TransportError, match="unknown kind"):
        free_endpoint("carrier-pigeon")


def test_shm_checked_mode_round_trips_and_rejects_a_torn_read(monkeypatch):
    """Weakly ordered CPUs (aarch64) verify each message's CRC; exercised here on any CPU."""
    from cosim.core.transport import shm_channel
    monkeypatch.setattr(shm_channel, "CHECKED", True)
    endpoint = free_endpoint("shm")
    with listen(endpoint) as server, connect(endpoint) as client:
        for i in range(20):
            client.send(b"request %d" % i)
            assert server.recv(TIMEOUT) == b"request %d" % i
            server.send(b"reply %d" % i)
            assert client.recv(TIMEOUT) == b"reply %d" % i
        request_slot = server._slots[0]
        assert request_slot.checked and client._slots[0].checked
        seq = request_slot.meta[0]
        assert request_slot.read(seq) == b"request 19"
        request_slot.data[0:1] = b"X"       # payload not (yet) what the CRC was computed over
        assert request_slot.read(seq) is None
        request_slot.data[0:1] = b"r"
        assert request_slot.read(seq + 1) is None  # a stale CRC does not pass for the next seq
