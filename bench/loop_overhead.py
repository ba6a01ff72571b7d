"""Control-loop overhead per cycle, excluding the backend, and the real-time factor of a demo.

For armctl-4 and armctl-6, the wave demo (configs/waypoints/wave.yaml, planned by
`armctl.planning.planner.plan`) is run by `armctl.control.loop.run` on `MujocoBackend`, headless, with
a CSV run log, in the same process:

- ``loop``: the controller's own time per cycle outside backend calls (clamps, tracking
  check, log row, progress), as `RunSummary.loop_time` measures it, at 100 Hz and 1 kHz;
- ``prepare``: sampling and IK of every cycle in one batch before the loop, per cycle;
- ``per-cycle``: the peer: `Trajectory.sample(t)` and `Arm.ik` for one time per cycle, as a
  loop without the batch would do it; the ratio per-cycle / prepare is what the batch saves;
- ``rtf``: simulated time / wall time of the whole `run` (backend included); a run that
  stops on a tracking fault is reported with the cycles it ran, their rtf and the reason,
  and misses the rtf target (at 1 kHz the rtf is shown, not judged).

Targets: loop + prepare <= 150 us per cycle (so 1 kHz fits in Python), rtf >= 50.

Run from the repository root: ``python -m bench loop_overhead`` or ``python -m
bench.loop_overhead [--repeats N] [--quick]``. Prints a table, writes
bench/results/loop_overhead.json; exit status 0 when every row meets its targets.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from armctl.config import find_arm, load_arm
from armctl.config.waypoints import load_waypoints
from armctl.control.loop import cycle_times, run
from armctl.errors import HardwareError
from armctl.hardware.mujoco.backend import MujocoBackend
from armctl.kinematics.arm import Arm
from armctl.planning.planner import plan
from bench import write_results

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "waypoints" / "wave.yaml"
PRESETS = ("armctl-4", "armctl-6")
RATES = (100.0, 1000.0)  # [Hz]
OVERHEAD_TARGET = 150e-6  # [s] per cycle
RTF_TARGET = 50.0


def per_cycle_sample_ik(trajectory, arm, times: np.ndarray) -> float:
    """[s] per cycle: sample one time and solve IK from the previous solution, cycle by cycle."""
    previous = np.zeros(len(arm.joints))
    start = time.perf_counter()
    for t in times.tolist():
        previous = arm.ik(trajectory.sample(t, clamp=True), previous, check_limits=False).angles
    return (time.perf_counter() - start) / len(times)


def timed_run(spec, arm, trajectory, rate: float, log: Path):
    """(summary, wall time [s]) of one headless run with a log; a fault gives the partial summary."""
    start = time.perf_counter()
    try:
        summary = run(trajectory, arm, MujocoBackend(spec), rate=rate, log=log)
    except HardwareError as e:
        summary = e.summary
    return summary, time.perf_counter() - start


def measure(preset: str, repeats: int, rates, workdir: Path) -> list[dict]:
    spec = load_arm(find_arm(preset))
    arm = Arm.from_config(spec)
    trajectory = plan(load_waypoints(DEMO), arm)
    rows = []
    for rate in rates:
        times = cycle_times(trajectory.duration, rate)
        runs = [timed_run(spec, arm, trajectory, rate, workdir / f"{preset}-{rate:g}.csv") for _ in range(repeats)]
        loop = min(s.overhead_per_cycle for s, _ in runs)
        prepare = min(s.prepare_time for s, _ in runs) / len(times)
        wall = min(w for _, w in runs)
        simulated = runs[0][0].cycles / rate  # [s] of the demo actually run (less after a fault)
        peer = min(per_cycle_sample_ik(trajectory, arm, times[:: max(1, len(times) // 400)])
                   for _ in range(repeats))
        rows.append({
            "preset": preset, "joints": len(arm.joints), "rate_hz": rate, "cycles": len(times), "cycles_run": runs[0][0].cycles,
            "demo_s": round(trajectory.duration, 3), "loop_us": round(loop * 1e6, 1),
            "prepare_us": round(prepare * 1e6, 1), "overhead_us": round((loop + prepare) * 1e6, 1),
            "per_cycle_sample_ik_us": round(peer * 1e6, 1), "per_cycle_over_batch": round(peer / prepare, 1),
            "rtf": round(simulated / wall, 1),
            "meets_overhead": loop + prepare <= OVERHEAD_TARGET,
            # the rtf target is for the whole demo at 100 Hz: a demo that faulted has not met it
            "meets_rtf": rate != 100.0 or (runs[0][0].stopped == "completed" and simulated / wall >= RTF_TARGET),
            "stopped": runs[0][0].stopped, "reason": runs[0][0].reason,
        })
    return rows


def print_table(rows: list[dict]) -> None:
    print(f"{'preset':<10}{'rate':>7}{'cycles':>8}{'loop':>8}{'prep':>7}{'total':>8}{'1-by-1':>8}"
          f"{'ratio':>7}{'rtf':>8}  targets (us per cycle <= {OVERHEAD_TARGET * 1e6:g}, rtf >= {RTF_TARGET:g})")
    for r in rows:
        ok = "ok" if r["meets_overhead"] and r["meets_rtf"] else "MISSED"
        if r["stopped"] != "completed":
            ok += f" (demo {r['stopped']} after {r['cycles_run']} cycles, rtf of those: {r['reason']})"
        print(f"{r['preset']:<10}{r['rate_hz']:>7g}{r['cycles']:>8}{r['loop_us']:>8.1f}{r['prepare_us']:>7.1f}"
              f"{r['overhead_us']:>8.1f}{r['per_cycle_sample_ik_us']:>8.1f}{r['per_cycle_over_batch']:>7.1f}"
              f"{r['rtf']:>8.1f}  {ok}")
    print("loop: in-loop work outside the backend; prep: batch sample+IK; 1-by-1: sample+IK per cycle "
          "(peer); ratio: 1-by-1 / prep; rtf: demo s per wall s at that rate")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.loop_overhead", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="best of N (default 3)")
    parser.add_argument("--quick", action="store_true", help="one repeat, 100 Hz only (a smoke run)")
    args = parser.parse_args(argv)
    repeats, rates = (1, RATES[:1]) if args.quick else (max(1, args.repeats), RATES)
    with tempfile.TemporaryDirectory() as workdir:
        rows = [row for preset in PRESETS for row in measure(preset, repeats, rates, Path(workdir))]
    print_table(rows)
    path = write_results("loop_overhead", rows, quick=args.quick, demo=DEMO.name,
                         overhead_target_us=OVERHEAD_TARGET * 1e6, rtf_target=RTF_TARGET)
    print(f"wrote {path}")
    return 0 if all(r["meets_overhead"] and r["meets_rtf"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
