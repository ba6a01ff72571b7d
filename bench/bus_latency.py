"""Reply latency of the virtual bus while a run is in progress: p50, p99 and max.

`armctl emulate --arm armctl-4` runs in a process of its own (MuJoCo, then `--ideal`); this
process runs the `wave` plan on it through `DynamixelBackend` and the real dynamixel-sdk at
100 Hz, as `armctl run --port` does (one Sync Write and one Fast Sync Read a cycle). For every
read it records, at the port:

- reply latency: from the read instruction written to the first reply byte read (the bus's
  turnaround: parsing, advancing the simulation if it must, building the reply);
- round trip: the whole `sync_read` call through the SDK (instruction, reply, parsing).

Target: reply latency <= 2 ms at the 99th percentile on a 2-core machine (issue 11; the SDK's
reply timeout is ~34 ms). The machine's load average is reported beside the numbers: on a shared
machine they are noisy. Run from the repository root: ``python -m bench.bus_latency [--quick]``.
Prints a table and writes bench/results/bus_latency.json.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from bench import write_results
from bench.bus_cycle import emulate
from armctl.cli.common import load_job
from armctl.control.loop import run as execute
from armctl.hardware.dynamixel.backend import DynamixelBackend
from armctl.kinematics.arm import Arm
from armctl.planning.planner import plan

PRESET, WAYPOINTS, RATE = "armctl-4", "wave", 100.0  # [Hz] the CLI's default loop rate
RUNS, QUICK_RUNS = 3, 1
TARGET_P99_MS = 2.0
READS = (0x82, 0x8A)  # Sync Read, Fast Sync Read: the instructions that get replies in a run


class LatencyMeter:
    """Times each read instruction's reply at a port object: to the first byte, and the whole call."""

    def __init__(self, port, bus):
        self.first_byte: list[float] = []
        self.round_trip: list[float] = []
        self._sent: float | None = None
        write, read, sync_read = port.writePort, port.readPort, bus.sync_read

        def timed_write(packet):
            written = write(packet)
            if len(packet) > 7 and packet[7] in READS:
                self._sent = time.perf_counter()
            return written

        def timed_read(length):
            data = read(length)
            if data and self._sent is not None:
                self.first_byte.append(time.perf_counter() - self._sent)
                self._sent = None
            return data

        def timed_sync_read(*args, **kwargs):
            start = time.perf_counter()
            try:
                return sync_read(*args, **kwargs)
            finally:
                self.round_trip.append(time.perf_counter() - start)

        port.writePort, port.readPort, bus.sync_read = timed_write, timed_read, timed_sync_read


def percentiles_ms(samples: list[float]) -> dict[str, float]:
    values = np.asarray(samples) * 1e3
    return {"p50_ms": round(float(np.percentile(values, 50)), 3), "p99_ms": round(float(np.percentile(values, 99)), 3),
            "max_ms": round(float(values.max()), 3), "samples": int(values.size)}


def measure(ideal: bool, runs: int) -> dict:
    """Latencies of `runs` runs of the plan on one `armctl emulate` (MuJoCo or ideal servos)."""
    process, port = emulate(PRESET, *(["--ideal"] if ideal else []))
    job, spec = load_job(WAYPOINTS, PRESET)
    arm = Arm.from_config(spec)
    first_byte, round_trip, retries = [], [], 0
    load_before = os.getloadavg()[0]
    try:
        for _ in range(runs):
            backend = DynamixelBackend(spec, port)
            backend.connect()
            meter = LatencyMeter(backend.bus.port, backend.bus)
            backend.enable()  # hold the arm while planning: a limp simulated arm falls under gravity
            present = np.asarray(backend.read().position, dtype=float)
            planned = plan(job, arm, start=present)
            execute(planned, arm, backend, rate=RATE)
            first_byte += meter.first_byte
            round_trip += meter.round_trip
            retries += backend.stats.retries
    finally:
        process.terminate()
        process.wait(timeout=10)
    return {"backend": "ideal" if ideal else "mujoco", "reply_latency": percentiles_ms(first_byte),
            "round_trip": percentiles_ms(round_trip), "retries": retries,
            "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
            "meets_target": bool(np.percentile(first_byte, 99) * 1e3 <= TARGET_P99_MS)}


def main(argv: list[str] | None = None) -> int:
    quick = "--quick" in (argv or [])
    runs = QUICK_RUNS if quick else RUNS
    rows = [measure(ideal, runs) for ideal in ((True,) if quick else (False, True))]  # --quick: a smoke run
    write_results("bus_latency", rows, quick=runs == QUICK_RUNS, target_p99_ms=TARGET_P99_MS, preset=PRESET, waypoints=WAYPOINTS,
                  rate_hz=RATE, cpus=os.cpu_count())
    print(f"{'backend':<8} {'reply p50':>10} {'p99':>8} {'max':>8} {'round trip p50':>15} {'p99':>8} "
          f"{'max':>8} {'reads':>6} {'retries':>7}  load (1 min, before/after)")
    for r in rows:
        a, b = r["reply_latency"], r["round_trip"]
        print(f"{r['backend']:<8} {a['p50_ms']:>8}ms {a['p99_ms']:>6}ms {a['max_ms']:>6}ms {b['p50_ms']:>13}ms "
              f"{b['p99_ms']:>6}ms {b['max_ms']:>6}ms {a['samples']:>6} {r['retries']:>7}  {r['load_average_1min']}")
    return 0 if all(r["meets_target"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
