"""Round-trip floor of each transport, raw and through cosim.core.transport's channels.

Two Python processes ping-pong a request and a reply payload (by default of
the RoverPlant lockstep frames' sizes with the openloop controller, 1088 and 64 bytes): this process is the
client and times each send + receive; the server (it copies each request out
and sends the reply) is this script started again with ``--serve``. "raw" is the least a transport can do from
Python (pyzmq REQ/REP; plain UDP sockets, blocking or busy-polled; two spinning
counters in shared memory); "channel" is the same traffic through
``cosim.core.transport.listen``/``connect``. Both run in the same invocation,
alternating (raw, channel, raw, channel, ...; ``--repeat``), so the ratio
channel/raw is what to compare across machines (these machines are shared
and noisy).

By default client and server are pinned to two different CPUs (``--cpus
split``), as an orchestrator and a controller would run: a blocking
transport's round trip then includes a cross-core wake-up. Left to the
scheduler (``--cpus any``) the two processes sometimes share a core, which
makes blocking round trips several times faster and busy-waiting ones
slower, and the numbers bimodal.

Usage: ``python benchmarks/bench_transport_floor.py [--round-trips N] [--repeat R]
[--cpus split|any] [--request-bytes B] [--reply-bytes B] [--only NAME ...] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import select
import socket
import subprocess
import sys
import time
from multiprocessing import resource_tracker
from multiprocessing.shared_memory import SharedMemory
from pathlib import Path

import numpy as np
import zmq

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.core.transport import connect, free_endpoint, listen  # noqa: E402

REQUEST_BYTES, REPLY_BYTES = 1088, 64  # the RoverPlant sensor and command frames (120 outputs)
WARMUP = 1000
# transport name -> (raw case, channel case, endpoint kind)
TRANSPORTS = {
    "zmq-tcp": ("raw-zmq", "channel", "zmq"),
    "zmq-ipc": ("raw-zmq", "channel", "zmq-ipc"),
    "udp-block": ("raw-udp-block", "channel", "udp"),
    "udp-busy": ("raw-udp-busy", "channel", "udp-busy"),
    "shm": ("raw-shm", "channel", "shm"),
}


def endpoint_for(kind: str) -> str:
    return free_endpoint("udp") + "?poll=busy" if kind == "udp-busy" else free_endpoint(kind)


def host_port(endpoint: str) -> tuple[str, int]:
    host, port = endpoint.split("://", 1)[1].split("?")[0].rsplit(":", 1)
    return host, int(port)


def payloads(request_bytes: int, reply_bytes: int) -> tuple[bytes, bytes]:
    """The request and reply payloads of the given sizes (distinct, recognisable bytes)."""
    return bytes(i % 251 for i in range(request_bytes)), bytes(i % 241 for i in range(reply_bytes))


# ----------------------------------------------------------------- raw shared memory ping-pong

def shm_views(shm: SharedMemory):
    """Request counter, reply counter (one cache line each) and two 4 KiB payload areas."""
    buf = shm.buf
    return buf[0:8].cast("Q"), buf[64:72].cast("Q"), buf[128:4224], buf[4224:8320]


def raw_shm_serve(name: str, total: int, request: bytes, reply: bytes) -> None:
    shm = SharedMemory(name=name, create=True, size=8320)
    req, rep, req_data, rep_data = shm_views(shm)
    n_request, n_reply = len(request), len(reply)
    ready()
    for k in range(1, total + 1):
        while req[0] != k:
            pass
        received = bytes(req_data[:n_request])
        rep_data[:n_reply] = reply
        rep[0] = k
    assert received == request
    for view in (req, rep, req_data, rep_data):
        view.release()
    shm.close()
    shm.unlink()


def raw_shm_client(name: str, total: int, request: bytes, reply: bytes) -> np.ndarray:
    shm = SharedMemory(name=name)
    resource_tracker.unregister(shm._name, "shared_memory")
    req, rep, req_data, rep_data = shm_views(shm)
    n_request, n_reply = len(request), len(reply)
    clock, samples = time.perf_counter_ns, np.empty(total, dtype=np.int64)
    for k in range(1, total + 1):
        start = clock()
        req_data[:n_request] = request
        req[0] = k
        while rep[0] != k:
            pass
        received = bytes(rep_data[:n_reply])
        samples[k - 1] = clock() - start
    assert received == reply
    for view in (req, rep, req_data, rep_data):
        view.release()
    shm.close()
    return samples


# ----------------------------------------------------------------- raw UDP and zmq ping-pong

def raw_udp_serve(endpoint: str, total: int, busy: bool, request: bytes, reply: bytes) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(host_port(endpoint))
    sock.setblocking(not busy)
    ready()
    for _ in range(total):
        while True:
            try:
                data, address = sock.recvfrom(2048)
                break
            except BlockingIOError:
                pass
        sock.sendto(reply, address)
    assert data == request
    sock.close()


def raw_udp_client(endpoint: str, total: int, busy: bool, request: bytes, reply: bytes) -> np.ndarray:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(host_port(endpoint))
    sock.setblocking(not busy)
    clock, samples = time.perf_counter_ns, np.empty(total, dtype=np.int64)
    for i in range(total):
        start = clock()
        sock.send(request)
        while True:
            try:
                received = sock.recv(2048)
                break
            except BlockingIOError:
                pass
        samples[i] = clock() - start
    assert received == reply
    sock.close()
    return samples


def raw_zmq_serve(endpoint: str, total: int, request: bytes, reply: bytes) -> None:
    sock = zmq.Context.instance().socket(zmq.REP)
    sock.bind(zmq_address(endpoint))
    ready()
    for _ in range(total):
        received = sock.recv()
        sock.send(reply)
    assert received == request
    sock.close(linger=1000)
    if endpoint.startswith("zmq+ipc://"):
        os.unlink(endpoint[len("zmq+ipc://"):])  # libzmq leaves the socket file behind


def raw_zmq_client(endpoint: str, total: int, request: bytes, reply: bytes) -> np.ndarray:
    sock = zmq.Context.instance().socket(zmq.REQ)
    sock.connect(zmq_address(endpoint))
    clock, samples = time.perf_counter_ns, np.empty(total, dtype=np.int64)
    for i in range(total):
        start = clock()
        sock.send(request)
        received = sock.recv()
        samples[i] = clock() - start
    assert received == reply
    sock.close(linger=0)
    return samples


def zmq_address(endpoint: str) -> str:
    return endpoint.replace("zmq+", "", 1)


# ----------------------------------------------------------------- through cosim.core.transport

def channel_serve(endpoint: str, total: int, request: bytes, reply: bytes) -> None:
    with listen(endpoint) as channel:
        ready()
        for _ in range(total):
            received = channel.recv(60.0)
            channel.send(reply)
    assert received == request


def channel_client(endpoint: str, total: int, request: bytes, reply: bytes) -> np.ndarray:
    clock, samples = time.perf_counter_ns, np.empty(total, dtype=np.int64)
    with connect(endpoint) as channel:
        for i in range(total):
            start = clock()
            channel.send(request)
            received = channel.recv(60.0)
            samples[i] = clock() - start
    assert received == reply
    return samples


# ----------------------------------------------------------------- driver

def ready() -> None:
    print("ready", flush=True)


def serve(case: str, endpoint: str, total: int, request: bytes, reply: bytes) -> None:
    if case == "raw-shm":
        raw_shm_serve(endpoint.split("://", 1)[1], total, request, reply)
    elif case.startswith("raw-udp"):
        raw_udp_serve(endpoint, total, case == "raw-udp-busy", request, reply)
    elif case == "raw-zmq":
        raw_zmq_serve(endpoint, total, request, reply)
    else:
        channel_serve(endpoint, total, request, reply)


def client(case: str, endpoint: str, total: int, request: bytes, reply: bytes) -> np.ndarray:
    if case == "raw-shm":
        return raw_shm_client(endpoint.split("://", 1)[1], total, request, reply)
    if case.startswith("raw-udp"):
        return raw_udp_client(endpoint, total, case == "raw-udp-busy", request, reply)
    if case == "raw-zmq":
        return raw_zmq_client(endpoint, total, request, reply)
    return channel_client(endpoint, total, request, reply)


def pin(cpu: int | None) -> None:
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})


def split_cpus() -> tuple[int, int] | tuple[None, None]:
    """Two distinct CPUs this process may use (client, server), or no pinning."""
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    return (cpus[0], cpus[1]) if len(cpus) >= 2 else (None, None)


def measure(case: str, kind: str, round_trips: int, server_cpu: int | None,
            request_bytes: int = REQUEST_BYTES, reply_bytes: int = REPLY_BYTES) -> np.ndarray:
    """Start the server for ``case``; the durations (ns) of ``round_trips`` after the warm-up."""
    endpoint = endpoint_for(kind)
    total = WARMUP + round_trips
    command = [sys.executable, __file__, "--serve", case, endpoint, str(total), str(server_cpu),
               str(request_bytes), str(reply_bytes)]
    server = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    try:
        readable, _, _ = select.select([server.stdout], [], [], 60.0)
        if not readable or server.stdout.readline().strip() != "ready":
            raise RuntimeError(f"{case} server on {endpoint} did not start")
        samples = client(case, endpoint, total, *payloads(request_bytes, reply_bytes))[WARMUP:]
        server.wait(timeout=60.0)
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()
        server.stdout.close()
    if server.returncode != 0:
        raise RuntimeError(f"{case} server on {endpoint} failed (exit {server.returncode})")
    return samples


def summary(samples: list[np.ndarray]) -> dict[str, float]:
    joined = np.concatenate(samples)
    return {"median_us": float(np.median(joined)) / 1e3, "p99_us": float(np.percentile(joined, 99)) / 1e3}


def run(names: list[str], round_trips: int, repeat: int, cpus: str,
        request_bytes: int, reply_bytes: int) -> dict[str, dict]:
    client_cpu, server_cpu = split_cpus() if cpus == "split" else (None, None)
    pin(client_cpu)
    results = {}
    for name in names:
        raw_case, channel_case, kind = TRANSPORTS[name]
        raw_samples, channel_samples = [], []
        for _ in range(repeat):
            for case, samples in ((raw_case, raw_samples), (channel_case, channel_samples)):
                samples.append(measure(case, kind, round_trips, server_cpu, request_bytes, reply_bytes))
        raw, channel = summary(raw_samples), summary(channel_samples)
        results[name] = {"raw": raw, "channel": channel,
                         "ratio_median": channel["median_us"] / raw["median_us"],
                         "ratio_p99": channel["p99_us"] / raw["p99_us"]}
    return results


def main() -> int:
    if len(sys.argv) == 8 and sys.argv[1] == "--serve":
        pin(None if sys.argv[5] == "None" else int(sys.argv[5]))
        serve(sys.argv[2], sys.argv[3], int(sys.argv[4]), *payloads(int(sys.argv[6]), int(sys.argv[7])))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--round-trips", type=int, default=10_000, help="timed round trips per run")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case, raw and channel alternating")
    parser.add_argument("--cpus", choices=["split", "any"], default="split",
                        help="pin client and server to two CPUs, or leave them to the scheduler")
    parser.add_argument("--request-bytes", type=int, default=REQUEST_BYTES, help="request payload size (<= 4096)")
    parser.add_argument("--reply-bytes", type=int, default=REPLY_BYTES, help="reply payload size (<= 4096)")
    parser.add_argument("--only", nargs="+", choices=list(TRANSPORTS), default=list(TRANSPORTS),
                        help="transports to measure")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    results = run(args.only, args.round_trips, args.repeat, args.cpus,
                  args.request_bytes, args.reply_bytes)
    if args.json:
        print(json.dumps({"request_bytes": args.request_bytes, "reply_bytes": args.reply_bytes,
                          "round_trips": args.round_trips,
                          "repeat": args.repeat, "warmup": WARMUP, "cpus": args.cpus,
                          "transports": results}, indent=2))
        return 0
    print(f"Round trip of {args.request_bytes} + {args.reply_bytes} bytes between two processes "
          f"(CPUs: {args.cpus}), "
          f"{args.repeat} x {args.round_trips} timed after {WARMUP} warm-up each (us)")
    print(f"  {'transport':10s} {'raw median':>11s} {'raw p99':>9s} {'chan median':>12s} "
          f"{'chan p99':>9s} {'ratio med':>10s} {'ratio p99':>10s}")
    for name, r in results.items():
        print(f"  {name:10s} {r['raw']['median_us']:11.1f} {r['raw']['p99_us']:9.1f} "
              f"{r['channel']['median_us']:12.1f} {r['channel']['p99_us']:9.1f} "
              f"{r['ratio_median']:10.2f} {r['ratio_p99']:10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
