"""End-to-end latency of a served arm's joint states on localhost, beside bare Zenoh.

- ``served``: an `armctl serve --sim` process (a Zenoh router on a free local port) runs the wave
  demo at RATE Hz, sent by a client of this process; the client's subscriber callback takes the
  latency of each joint state as its arrival (UNIX time) less the message's `header.stamp` (the
  served arm's UNIX time when it had the reading). Both clocks are this machine's.
- ``bare Zenoh``: the peer: a plain Zenoh router process puts payloads of the same size (a
  JointState of armctl-4 in CDR) at the same rate, its UNIX time in the first 8 bytes, to a
  subscriber of this process connected the same way; the latency is arrival less that time.

Median and p99 over MESSAGES messages each (the first WARMUP dropped); the ratio is bare /
served (below 1: armctl adds to Zenoh's own latency: encoding the reading, the control loop's
thread). No target: the numbers are reported, never asserted.

Run from the repository root: ``python -m bench remote_latency`` or ``python -m
bench.remote_latency [--quick]`` (--quick: 100 messages each, a smoke run).
Writes bench/results/remote_latency.json.
"""

from __future__ import annotations

import argparse
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from bench import Row, format_table, write_results

ROOT = Path(__file__).resolve().parents[1]
MESSAGES = 1000
QUICK_MESSAGES = 100
WARMUP = 20
RATE = 500.0  # [Hz] the served arm's control rate, and the bare publisher's
START_TIMEOUT = 180.0  # [s]
BARE_PUBLISHER = """
import struct, sys, time, zenoh
from armctl.remote.session import Endpoints, open_session
session = open_session("router", Endpoints((), (sys.argv[1],)))
publisher = session.declare_publisher("bench/bare", congestion_control=zenoh.CongestionControl.DROP, express=True)
size, period = int(sys.argv[2]), 1.0 / float(sys.argv[3])
print("ready", flush=True)
sys.stdin.readline()  # go
pad = bytes(size - 8)
next_put = time.monotonic()
while True:
    publisher.put(struct.pack("<d", time.time()) + pad)
    next_put += period
    time.sleep(max(0.0, next_put - time.monotonic()))
"""


def collect(session, key: str, count: int, latency_of) -> np.ndarray:
    """(count,) latencies [s] of the next WARMUP + count samples on `key`, the first WARMUP dropped."""
    arrived: queue.Queue = queue.Queue()
    done = threading.Event()
    latencies: list[float] = []

    def on_sample(sample) -> None:
        now = time.time()
        if done.is_set():
            return
        latencies.append(latency_of(sample.payload.to_bytes(), now))
        if len(latencies) >= WARMUP + count:
            done.set()
            arrived.put(None)

    subscriber = session.declare_subscriber(key, on_sample)
    try:
        arrived.get(timeout=START_TIMEOUT)
    finally:
        subscriber.undeclare()
    return np.array(latencies[WARMUP:WARMUP + count])


def served_latencies(count: int) -> tuple[np.ndarray, int]:
    """Latencies of a served arm's joint states while a run moves it, and the payload size."""
    from armctl.remote.client import RemoteArm
    from armctl.remote.joint_state import joint_state_decoder
    from armctl.remote.session import Endpoints, client_session, free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    serve = subprocess.Popen([sys.executable, "-m", "armctl", "serve", "--arm", "armctl-4", "--sim", "--name",
                              "bench", "--rate", f"{RATE:g}", "--listen", endpoint], cwd=ROOT, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    try:
        line = serve.stdout.readline()
        if not line.startswith("serving"):
            raise RuntimeError(f"armctl serve did not start: {line}{serve.stderr.read()}")
        decode = joint_state_decoder()
        sizes: list[int] = []

        def latency(data: bytes, now: float) -> float:
            sizes.append(len(data))
            stamp = decode(data).header.stamp
            return now - (stamp.sec + stamp.nanosec * 1e-9)

        endpoints = Endpoints((endpoint,))
        with RemoteArm("bench", endpoints) as arm:
            # accepted once planned; then it moves (11 s at RATE Hz: more than enough messages)
            arm.run(ROOT / "configs" / "waypoints" / "wave.yaml", detach=True)
            session = client_session(endpoints)
            try:
                latencies = collect(session, "armctl/bench/joint_states", count, latency)
            finally:
                session.close()
            arm.stop("the bench")
        return latencies, sizes[0]
    finally:
        serve.terminate()
        serve.wait(timeout=60)


def bare_latencies(count: int, size: int) -> np.ndarray:
    """Latencies of plain Zenoh puts of `size` bytes at RATE Hz from another process."""
    import struct

    from armctl.remote.session import Endpoints, client_session, free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    publisher = subprocess.Popen([sys.executable, "-c", BARE_PUBLISHER, endpoint, str(size), f"{RATE:g}"], cwd=ROOT,
                                 text=True, stdout=subprocess.PIPE, stdin=subprocess.PIPE)
    try:
        assert publisher.stdout.readline().strip() == "ready"
        session = client_session(Endpoints((endpoint,)))
        try:
            publisher.stdin.write("go\n")
            publisher.stdin.flush()
            return collect(session, "bench/bare", count, lambda data, now: now - struct.unpack("<d", data[:8])[0])
        finally:
            session.close()
    finally:
        publisher.kill()
        publisher.wait(timeout=60)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.remote_latency", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_MESSAGES} messages each (a smoke run)")
    args = parser.parse_args(argv)
    count = QUICK_MESSAGES if args.quick else MESSAGES
    served, size = served_latencies(count)
    bare = bare_latencies(count, size)
    case = f"{size} B at {RATE:g} Hz, {count} messages"
    rows = []
    for stat, value in (("median", 50), ("p99", 99)):
        ours, peer = np.percentile(served, value) * 1e6, np.percentile(bare, value) * 1e6
        rows += [Row(f"{stat}: {case}", "armctl serve -> client callback", ours, "us"),
                 Row(f"{stat}: {case}", "bare Zenoh put -> subscriber", peer, "us", ratio=peer / ours)]
    print(format_table("== bench.remote_latency: joint state, served reading -> client callback (localhost)", rows))
    write_results("remote_latency", rows, quick=args.quick, payload_bytes=size, messages=count)
    return 0


if __name__ == "__main__":
    sys.exit(main())
