"""One Dynamixel control cycle (command + read) over the virtual bus, for 4 and 6 servos.

For each arm preset and read mode (Fast Sync Read, plain Sync Read) the cycle runs against
`armctl emulate --ideal` in a subprocess (its own interpreter, as a real bus is its own
hardware), through `DynamixelBackend`, and against the same bus through the bare
dynamixel-sdk 4.1.0 (stock `PortHandler` + `Protocol2PacketHandler`, `GroupSyncWrite` +
`GroupSyncRead`, no unit conversion) as the peer. Per cycle it reports:

- wall time split into the client's CPU time (Python and its system calls, without the
  reads that found nothing) and waiting for the reply (the emulator and the pty);
- the Python overhead alone: the same cycle with the replies, recorded from the bus,
  replayed from memory (no I/O), best of 3;
- bytes on the wire, counted at the port, beside the minimum for one Sync Write of
  Goal_Position plus one (Fast) Sync Read of the 10-byte present block (they must be equal);
- the loop rate these bytes allow at 57 600, 1 000 000 and 4 000 000 baud (10 bits a byte,
  return delay 0), and the same for a position-only (4-byte) read, the textbook case
  (4 servos at 1 Mbps: ~893 Hz with Sync Read, ~1087 Hz with Fast Sync Read).

Target: Python overhead (replayed) <= 150 us per cycle for 6 servos. Ratios against the bare
SDK in the same run are the robust figures on a shared machine. Run from the repository root:
``python -m bench.bus_cycle``. Prints a table and writes bench/results/bus_cycle.json.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np
from dynamixel_sdk import GroupSyncRead, GroupSyncWrite, PortHandler, Protocol2PacketHandler

from armctl.config import find_arm, load_arm
from armctl.dynamixel.table import model_named
from armctl.hardware.dynamixel.backend import DynamixelBackend

PRESETS = ("armctl-4", "armctl-6")
BAUDS = (57_600, 1_000_000, 4_000_000)
BITS_PER_BYTE = 10  # start + 8 data + stop
CYCLES = 2000  # live cycles per measurement
QUICK_CYCLES, QUICK_REPEATS = 150, 3  # --quick: a smoke run
REPLAY_CYCLES = 100  # replayed cycles per block (short: a quiet moment is enough)
REPEATS = 40  # replayed blocks per cycle function (best of)
WARMUP = 100
TARGET_OVERHEAD_US = 150.0  # for 6 servos
_MODEL = model_named("XM430-W350")  # the presets' servos
PRESENT = _MODEL.block("Present_Current", "Present_Position")  # the block DynamixelBackend reads
GOAL, POSITION = _MODEL.register("Goal_Position"), _MODEL.register("Present_Position")
RESULTS = Path(__file__).resolve().parent / "results" / "bus_cycle.json"
REPO = Path(__file__).resolve().parents[1]


def minimum_bytes(servos: int, data: int, fast: bool) -> dict[str, int]:
    """Bytes of one Sync Write of 4-byte goals and one (Fast) Sync Read of `data` bytes.

    Protocol 2.0 framing: header 4, id 1, length 2, instruction 1, CRC 2 = 10 bytes; Sync
    Write/Read add address 2 + length 2; a status packet adds its error byte.
    """
    sync_write = 14 + servos * (1 + 4)
    read_instruction = 14 + servos
    replies = 8 + servos * (data + 4) if fast else servos * (11 + data)
    return {"sync_write": sync_write, "read_instruction": read_instruction, "replies": replies,
            "total": sync_write + read_instruction + replies}


def rates(total_bytes: int) -> dict[str, float]:
    """Cycles per second the bytes allow at each baud rate [Hz]."""
    return {str(baud): round(baud / (BITS_PER_BYTE * total_bytes), 1) for baud in BAUDS}


class Meter:
    """Counts bytes at a port object's writePort/readPort, and the CPU time of idle reads.

    A readPort call that returns nothing is the client waiting (the stock SDK spins there,
    ours sleeps in select); its thread CPU time is not Python overhead.
    """

    def __init__(self, port):
        self.sent = self.received = 0
        self.idle_cpu = 0.0
        write, read = port.writePort, port.readPort

        def counting_write(packet):
            written = write(packet)
            self.sent += written
            return written

        def counting_read(length):
            start = time.thread_time()
            data = read(length)
            if data:
                self.received += len(data)
            else:
                self.idle_cpu += time.thread_time() - start
            return data

        port.writePort, port.readPort = counting_write, counting_read

    def reset(self):
        self.sent = self.received = 0
        self.idle_cpu = 0.0


class Replay:
    """Answers a port object's read instructions from memory: the cycle without any I/O.

    `record` captures the reply bytes of one real read; afterwards every Sync Read / Fast Sync
    Read instruction written gets that reply back. The cycle's time is then Python alone.
    """

    READS = (0x82, 0x8A)

    def __init__(self, port):
        self.port = port
        self.reply = b""
        self.pending = bytearray()

    def record(self, read, succeeded) -> None:
        """Capture the reply bytes of `read()`; try again until `succeeded(result)` (10 times)."""
        original = self.port.readPort
        for _ in range(10):
            captured = []

            def capture(length):
                data = original(length)
                captured.append(data)
                return data

            self.port.readPort = capture
            try:
                result = read()
            finally:
                self.port.readPort = original
            if succeeded(result):
                self.reply = b"".join(captured)
                return
        raise RuntimeError("no clean read to record in 10 attempts")

    def start(self):
        def write(packet):
            if len(packet) > 7 and packet[7] in self.READS:
                self.pending += self.reply
            return len(packet)

        def read(length):
            data = bytes(self.pending[:length])
            del self.pending[:length]
            return data

        self.port.writePort, self.port.readPort, self.port.clearPort = write, read, lambda: None


def replayed_us(cycles: dict, arm, repeats: int = REPEATS) -> dict[str, float]:
    """Best of `repeats` mean cycle CPU times [us] per named cycle, replies replayed from memory.

    The cycles take turns block by block, so a busy machine slows them alike.
    """
    goals = [_goals(arm, i) for i in range(REPLAY_CYCLES)]
    best = dict.fromkeys(cycles, float("inf"))
    for name, cycle in cycles.items():
        for goal in goals[:WARMUP]:
            cycle(goal)
    for _ in range(repeats):
        for name, cycle in cycles.items():
            start = time.thread_time()  # CPU time: time-slices lost to other processes do not count
            for goal in goals:
                cycle(goal)
            best[name] = min(best[name], (time.thread_time() - start) / REPLAY_CYCLES)
    return {name: round(value * 1e6, 1) for name, value in best.items()}


def _goals(arm, cycle: int) -> np.ndarray:
    lower = np.array([j.limits[0] for j in arm.joints])
    upper = np.array([j.limits[1] for j in arm.joints])
    return np.clip(0.3 * np.sin(0.01 * cycle + np.arange(len(arm.joints))), lower, upper)


def run_cycles(cycle, meter: Meter, arm, count: int = CYCLES) -> dict:
    """Time `cycle(goal)` `count` times; per-cycle medians [us] and mean bytes.

    Python overhead = the client thread's CPU time in the cycle minus that of idle reads;
    waiting = wall time minus Python overhead (the emulator's work and the pty).
    """
    for i in range(WARMUP):
        cycle(_goals(arm, i))
    walls, overheads, sizes = [], [], []
    meter.reset()
    for i in range(count):
        goal = _goals(arm, i)
        idle, moved = meter.idle_cpu, meter.sent + meter.received
        start, cpu = time.perf_counter(), time.thread_time()
        cycle(goal)
        walls.append(time.perf_counter() - start)
        overheads.append(time.thread_time() - cpu - (meter.idle_cpu - idle))
        sizes.append(meter.sent + meter.received - moved)
    waits = [w - o for w, o in zip(walls, overheads)]
    return {
        "wall_us": round(statistics.median(walls) * 1e6, 1),
        "waiting_us": round(statistics.median(waits) * 1e6, 1),
        "python_overhead_us": round(statistics.median(overheads) * 1e6, 1),
        "python_overhead_p90_us": round(float(np.percentile(overheads, 90)) * 1e6, 1),
        "bytes_median": statistics.median(sizes),
        "cycles_above_median_bytes": sum(size > statistics.median(sizes) for size in sizes),
        "bytes_per_cycle": (meter.sent + meter.received) / count,
        "bytes_sent": meter.sent / count,
        "bytes_received": meter.received / count,
    }


def armctl_rig(arm, port: str, fast: bool, stack: ExitStack):
    """`DynamixelBackend` on `port`, torque on; returns (cycle function, port object, backend)."""
    backend = stack.enter_context(DynamixelBackend(arm, port, fast_sync_read=fast))
    backend.enable()

    def cycle(goal):
        backend.command(goal)
        return backend.read()

    return cycle, backend.bus.port, backend.read, backend


def sdk_rig(arm, port_name: str, fast: bool, stack: ExitStack):
    """The peer: the same two transactions through the stock SDK classes, raw ticks only."""
    port, ph = PortHandler(port_name), Protocol2PacketHandler()
    port.openPort()
    stack.callback(port.closePort)
    ids = [j.servo.id for j in arm.joints]
    writer = GroupSyncWrite(port, ph, GOAL.address, GOAL.size)
    reader = GroupSyncRead(port, ph, PRESENT.address, PRESENT.size)
    for servo_id in ids:
        writer.addParam(servo_id, [0, 8, 0, 0])
        reader.addParam(servo_id)
    read = reader.fastSyncRead if fast else reader.txRxPacket
    results = []

    def cycle(goal):
        ticks = np.rint(2048 + goal * (4096 / (2 * np.pi))).astype(int)
        for servo_id, tick in zip(ids, ticks.tolist()):
            writer.changeParam(servo_id, list(tick.to_bytes(4, "little", signed=True)))
        writer.txPacket()
        results.append(read())
        return [reader.getData(i, POSITION.address, POSITION.size) for i in ids]

    cycle.results = results

    return cycle, port, read, None


def measure(preset: str, arm, fast: bool, cycles: int = CYCLES, repeats: int = REPEATS) -> dict:
    """Live cycles of armctl and the bare SDK on one emulated bus, then both replayed."""
    process, port_name = emulate(preset, "--ideal")
    live, replayable = {}, {}
    try:
        with ExitStack() as stack:
            for name, rig in (("armctl", armctl_rig), ("sdk_peer", sdk_rig)):
                cycle, port, read, backend = rig(arm, port_name, fast, stack)
                live[name] = run_cycles(cycle, Meter(port), arm, cycles)
                if backend is None:
                    live[name]["failed_reads"] = sum(result != 0 for result in cycle.results)
                else:
                    live[name]["retries"] = backend.stats.retries
                    backend.disable()
                    backend.hold_on_close = True  # torque is off; the port is about to be replayed
                replay = Replay(port)
                if backend is None:
                    replay.record(read, lambda result: result == 0)
                else:
                    retries = backend.stats.retries
                    replay.record(read, lambda result: backend.stats.retries == retries)
                replay.start()
                replayable[name] = cycle
            for name, value in replayed_us(replayable, arm, repeats).items():
                live[name]["replayed_us"] = value
    finally:
        process.terminate()
        process.wait(timeout=10)
    return live


def emulate(preset: str, *options: str):
    """`armctl emulate --arm preset [options]` in a subprocess; (process, device path)."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    process = subprocess.Popen([sys.executable, "-m", "armctl", "emulate", "--arm", preset, *options],
                               cwd=REPO, env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    port = process.stdout.readline().strip()
    if not port.startswith("/dev/"):
        process.kill()
        raise RuntimeError(f"armctl emulate did not print a device path (got {port!r})")
    return process, port


def main(argv: list[str] | None = None) -> int:
    quick = "--quick" in (argv or [])
    cycles, repeats = (QUICK_CYCLES, QUICK_REPEATS) if quick else (CYCLES, REPEATS)
    rows = []
    for preset in PRESETS[:1] if quick else PRESETS:  # --quick: a smoke run
        arm = load_arm(find_arm(preset))
        n = len(arm.joints)
        for fast in (True,) if quick else (True, False):
            measured = measure(preset, arm, fast, cycles, repeats)
            ours, peer = measured["armctl"], measured["sdk_peer"]
            minimum = minimum_bytes(n, PRESENT.size, fast)
            textbook = minimum_bytes(n, POSITION.size, fast)
            rows.append({
                "preset": preset, "servos": n, "read": "fast sync read" if fast else "sync read",
                "armctl": ours, "sdk_peer": peer,
                "overhead_ratio_armctl_over_sdk": round(ours["python_overhead_us"] / peer["python_overhead_us"], 2),
                "replayed_ratio_armctl_over_sdk": round(ours["replayed_us"] / peer["replayed_us"], 2),
                "minimum_bytes": minimum,
                "bytes_equal_minimum": ours["bytes_median"] == minimum["total"],
                "wire_us": {str(b): round(minimum["total"] * BITS_PER_BYTE / b * 1e6, 1) for b in BAUDS},
                "rate_hz_from_bytes": rates(minimum["total"]),
                "rate_hz_with_overhead": {str(b): round(1e6 / (minimum["total"] * BITS_PER_BYTE / b * 1e6
                                                                + ours["python_overhead_us"]), 1) for b in BAUDS},
                "position_only_rate_hz": rates(textbook["total"]),
                "meets_target": n < 6 or ours["replayed_us"] <= TARGET_OVERHEAD_US,
            })
    report = {
        "benchmark": "bus_cycle", "cycles": cycles, "target_overhead_us_6_servos": TARGET_OVERHEAD_US,
        "python": platform.python_version(), "machine": platform.machine(), "rows": rows,
    }
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=2) + "\n")
    header = (f"{'preset':<9} {'read':<15} {'wall us':>8} {'wait us':>8} {'cpu us':>7} {'sdk':>6} "
              f"{'replay us':>9} {'sdk':>6} {'bytes':>6} {'min':>5} " + " ".join(f"{b:>9}" for b in BAUDS))
    print(header)
    for r in rows:
        a, p = r["armctl"], r["sdk_peer"]
        print(f"{r['preset']:<9} {r['read']:<15} {a['wall_us']:>8} {a['waiting_us']:>8} "
              f"{a['python_overhead_us']:>7} {p['python_overhead_us']:>6} {a['replayed_us']:>9} {p['replayed_us']:>6} "
              f"{a['bytes_median']:>6g} {r['minimum_bytes']['total']:>5} "
              + " ".join(f"{r['rate_hz_from_bytes'][str(b)]:>7}Hz" for b in BAUDS))
    print("position-only read (textbook):", {f"{r['servos']} {r['read']}": r["position_only_rate_hz"]["1000000"]
                                             for r in rows}, "Hz at 1 Mbps")
    print(f"wrote {RESULTS.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
