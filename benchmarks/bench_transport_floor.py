"""Round-trip floor of each transport, raw and through cosim.transport's channels.

Two Python processes ping-pong an 80-double (640-byte) payload: this process
is the client and times each send + receive; the echo server is this script
started again with ``--serve``. "raw" is the least a transport can do from
Python (pyzmq REQ/REP; plain UDP sockets, blocking or busy-polled; two spinning
counters in shared memory); "channel" is the same traffic through
``cosim.transport.listen``/``connect``. Both run in the same invocation,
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
[--cpus split|any] [--only NAME ...] [--json]``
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

from cosim.transport import connect, free_endpoint, listen  # noqa: E402

PAYLOAD = np.arange(80, dtype=np.float64).tobytes()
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


# ----------------------------------------------------------------- raw shared memory ping-pong

def shm_views(shm: SharedMemory):
    """Request counter, reply counter (one cache line each) and two 4 KiB payload areas."""
    buf = shm.buf
    return buf[0:8].cast("Q"), buf[64:72].cast("Q"), buf[128:4224], buf[4224:8320]


def raw_shm_serve(name: str, total: int) -> None:
    shm = SharedMemory(name=name, create=True, size=8320)
    req, rep, req_data, rep_data = shm_views(shm)
    n = len(PAYLOAD)
    ready()
    for k in range(1, total + 1):
        while req[0] != k:
            pass
        rep_data[:n] = bytes(req_data[:n])
        rep[0] = k
    for view in (req, rep, req_data, rep_data):
        view.release()
    shm.close()
    shm.unlink()


def raw_shm_client(name: str, total: int) -> np.ndarray:
    shm = SharedMemory(name=name)
    resource_tracker.unregister(shm._name, "shared_memory")
    req, rep, req_data, rep_data = shm_views(shm)
    n, clock, samples = len(PAYLOAD), time.perf_counter_ns, np.empty(total, dtype=np.int64)
    for k in range(1, total + 1):
        start = clock()
        req_data[:n] = PAYLOAD
        req[0] = k
        while rep[0] != k:
            pass
        reply = bytes(rep_data[:n])
        samples[k - 1] = clock() - start
    assert reply == PAYLOAD
    for view in (req, rep, req_data, rep_data):
        view.release()
    shm.close()
    return samples


# ----------------------------------------------------------------- raw UDP and zmq ping-pong

def raw_udp_serve(endpoint: str, total: int, busy: bool) -> None:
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
        sock.sendto(data, address)
    sock.close()


def raw_udp_client(endpoint: str, total: int, busy: bool) -> np.ndarray:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(host_port(endpoint))
    sock.setblocking(not busy)
    clock, samples = time.perf_counter_ns, np.empty(total, dtype=np.int64)
    for i in range(total):
        start = clock()
        sock.send(PAYLOAD)
        while True:
            try:
                reply = sock.recv(2048)
                break
            except BlockingIOError:
                pass
        samples[i] = clock() - start
    assert reply == PAYLOAD
    sock.close()
    return samples


def raw_zmq_serve(endpoint: str, total: int) -> None:
    sock = zmq.Context.instance().socket(zmq.REP)
    sock.bind(zmq_address(endpoint))
    ready()
    for _ in range(total):
        sock.send(sock.recv())
    sock.close(linger=1000)
    if endpoint.startswith("zmq+ipc://"):
        os.unlink(endpoint[len("zmq+ipc://"):])  # libzmq leaves the socket file behind


def raw_zmq_client(endpoint: str, total: int) -> np.ndarray:
    sock = zmq.Context.instance().socket(zmq.REQ)
    sock.connect(zmq_address(endpoint))
    clock, samples = time.perf_counter_ns, np.empty(total, dtype=np.int64)
    for i in range(total):
        start = clock()
        sock.send(PAYLOAD)
        reply = sock.recv()
        samples[i] = clock() - start
    assert reply == PAYLOAD
    sock.close(linger=0)
    return samples


def zmq_address(endpoint: str) -> str:
    return endpoint.replace("zmq+", "", 1)


# ----------------------------------------------------------------- through cosim.transport

def channel_serve(endpoint: str, total: int) -> None:
    with listen(endpoint) as channel:
        ready()
        for _ in range(total):
            channel.send(channel.recv(60.0))


def channel_client(endpoint: str, total: int) -> np.ndarray:
    clock, samples = time.perf_counter_ns, np.empty(total, dtype=np.int64)
    with connect(endpoint) as channel:
        for i in range(total):
            start = clock()
            channel.send(PAYLOAD)
            reply = channel.recv(60.0)
            samples[i] = clock() - start
    assert reply == PAYLOAD
    return samples


# ----------------------------------------------------------------- driver

def ready() -> None:
    print("ready", flush=True)


def serve(case: str, endpoint: str, total: int) -> None:
    if case == "raw-shm":
        raw_shm_serve(endpoint.split("://", 1)[1], total)
    elif case.startswith("raw-udp"):
        raw_udp_serve(endpoint, total, busy=case == "raw-udp-busy")
    elif case == "raw-zmq":
        raw_zmq_serve(endpoint, total)
    else:
        channel_serve(endpoint, total)


def client(case: str, endpoint: str, total: int) -> np.ndarray:
    if case == "raw-shm":
        return raw_shm_client(endpoint.split("://", 1)[1], total)
    if case.startswith("raw-udp"):
        return raw_udp_client(endpoint, total, busy=case == "raw-udp-busy")
    if case == "raw-zmq":
        return raw_zmq_client(endpoint, total)
    return channel_client(endpoint, total)


def pin(cpu: int | None) -> None:
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})


def split_cpus() -> tuple[int, int] | tuple[None, None]:
    """Two distinct CPUs this process may use (client, server), or no pinning."""
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    return (cpus[0], cpus[1]) if len(cpus) >= 2 else (None, None)


def measure(case: str, kind: str, round_trips: int, server_cpu: int | None) -> np.ndarray:
    """Start the echo server for ``case``; the durations (ns) of ``round_trips`` after the warm-up."""
    endpoint = endpoint_for(kind)
    total = WARMUP + round_trips
    command = [sys.executable, __file__, "--serve", case, endpoint, str(total), str(server_cpu)]
    server = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    try:
        readable, _, _ = select.select([server.stdout], [], [], 60.0)
        if not readable or server.stdout.readline().strip() != "ready":
            raise RuntimeError(f"{case} server on {endpoint} did not start")
        samples = client(case, endpoint, total)[WARMUP:]
        server.wait(timeout=60.0)
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()
        server.stdout.close()
    return samples


def summary(samples: list[np.ndarray]) -> dict[str, float]:
    joined = np.concatenate(samples)
    return {"median_us": float(np.median(joined)) / 1e3, "p99_us": float(np.percentile(joined, 99)) / 1e3}


def run(names: list[str], round_trips: int, repeat: int, cpus: str) -> dict[str, dict]:
    client_cpu, server_cpu = split_cpus() if cpus == "split" else (None, None)
    pin(client_cpu)
    results = {}
    for name in names:
        raw_case, channel_case, kind = TRANSPORTS[name]
        raw_samples, channel_samples = [], []
        for _ in range(repeat):
            raw_samples.append(measure(raw_case, kind, round_trips, server_cpu))
            channel_samples.append(measure(channel_case, kind, round_trips, server_cpu))
        raw, channel = summary(raw_samples), summary(channel_samples)
        results[name] = {"raw": raw, "channel": channel,
                         "ratio_median": channel["median_us"] / raw["median_us"],
                         "ratio_p99": channel["p99_us"] / raw["p99_us"]}
    return results


def main() -> int:
    if len(sys.argv) == 6 and sys.argv[1] == "--serve":
        pin(None if sys.argv[5] == "None" else int(sys.argv[5]))
        serve(sys.argv[2], sys.argv[3], int(sys.argv[4]))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--round-trips", type=int, default=10_000, help="timed round trips per run")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case, raw and channel alternating")
    parser.add_argument("--cpus", choices=["split", "any"], default="split",
                        help="pin client and server to two CPUs, or leave them to the scheduler")
    parser.add_argument("--only", nargs="+", choices=list(TRANSPORTS), default=list(TRANSPORTS),
                        help="transports to measure")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    results = run(args.only, args.round_trips, args.repeat, args.cpus)
    if args.json:
        print(json.dumps({"payload_bytes": len(PAYLOAD), "round_trips": args.round_trips,
                          "repeat": args.repeat, "warmup": WARMUP, "cpus": args.cpus,
                          "transports": results}, indent=2))
        return 0
    print(f"Round trip of {len(PAYLOAD)} bytes between two processes (CPUs: {args.cpus}), "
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
