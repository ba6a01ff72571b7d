"""How planning grows with the number of waypoints: load and plan N random waypoints, N and 10 N.

armctl-4, random reachable shoulder/elbow targets, each segment timed from the limits (so a
longer file is a longer motion, collision checks included). Reports CPU seconds of loading
and of `plan()` for N = 1000 and 10 000 (30 and 300 with --quick) and the growth ratio
(10 for linear growth), and the wall time of the command a user runs, `armctl plan FILE`
(start-up, loading, planning, printing), in a subprocess. Target: `armctl plan` of 10 000
waypoints in at most 10 s.

    python -m bench.plan_scaling [--quick]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from armctl.config import load_arm
from armctl.config.waypoints import load_waypoints
from armctl.kinematics.arm import Arm
from armctl.planning.planner import plan
from bench import Row, format_table, write_results

TARGET = 10.0  # [s] wall, `armctl plan` of 10 000 waypoints


def waypoint_file(count: int, folder: Path) -> Path:
    """A waypoint file of `count` random targets within armctl-4's reach and limits."""
    rng = np.random.default_rng(1)
    lines = ["arm: armctl-4", "units: deg", "waypoints:"]
    for i in range(count):
        yaw, pitch, elbow = rng.uniform(-30, 30), rng.uniform(-50, -20), rng.uniform(-60, -10)
        lines.append(f"  - name: w{i}\n    shoulder: {{euler: [{yaw:.2f}, {pitch:.2f}, 0], seq: ZYX}}\n"
                     f"    elbow: {{angle: {elbow:.2f}}}" + ("\n    time: 0" if i == 0 else ""))
    path = folder / f"waypoints-{count}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def measure(count: int, folder: Path, arm: Arm) -> tuple[float, float, int]:
    """(load [s], plan [s], check samples) in CPU time."""
    path = waypoint_file(count, folder)
    began = time.process_time()
    job = load_waypoints(path)
    loaded = time.process_time()
    planned = plan(job, arm)
    return loaded - began, time.process_time() - loaded, len(planned.check_times)


def command_seconds(path: Path) -> float:
    """Wall time [s] of `armctl plan path`, in a new process (its output discarded)."""
    began = time.perf_counter()
    subprocess.run([sys.executable, "-m", "armctl", "plan", str(path)], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - began


def main(argv: list[str] | None = None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="30 and 300 waypoints")
    args = parser.parse_args(argv)
    small = 30 if args.quick else 1000
    arm = Arm.from_config(load_arm("armctl-4"))
    plan(load_waypoints(waypoint_file(3, Path(tempfile.mkdtemp()))), arm)  # warm: kernels, the checker
    rows, totals, command = [], {}, {}
    with tempfile.TemporaryDirectory() as folder:
        for count in (small, 10 * small):
            load, planned, samples = measure(count, Path(folder), arm)
            totals[count] = load + planned
            command[count] = command_seconds(Path(folder) / f"waypoints-{count}.yaml")
            rows += [Row(f"{count} waypoints", "load", load, "s CPU"),
                     Row(f"{count} waypoints", "plan", planned, "s CPU", note=f"{samples} check samples"),
                     Row(f"{count} waypoints", "total", load + planned, "s CPU"),
                     Row(f"{count} waypoints", "armctl plan", command[count], "s wall", note="the command")]
    growth = totals[10 * small] / totals[small]
    rows.append(Row(f"{small} -> {10 * small}", "growth", growth, "x", note="10 = linear"))
    print(format_table("planning time against the number of waypoints (armctl-4)", rows))
    met = args.quick or command[10 * small] <= TARGET
    print(f"target 10 000 waypoints in <= {TARGET:g} s: {'met' if met else 'MISSED'}"
          + (" (not measured with --quick)" if args.quick else ""))
    write_results("plan_scaling", rows, quick=args.quick, target_seconds_for_10000=TARGET)
    return 0 if met else 1


if __name__ == "__main__":
    raise SystemExit(main())
