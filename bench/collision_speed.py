"""Cost of the planner's collision check: MuJoCo kinematics + collision detection per sample.

Per demo (its arm, its declared obstacles and clearance), in one run:
- ``moving``: `CollisionChecker.first_collision` over 1000 samples of the demo's planned
  motion (evenly spaced in time over the whole plan; every sample is clear, so all 1000 are
  checked): ms per 1000 samples and µs per sample. Target: <= 50 ms per 1000 samples.
- ``hold``: the same call on 1000 copies of one pose (a stationary hold): one detection.
- ``plan``: `plan()` of the whole file, and the share of it the collision check takes (the
  check of the plan's own check samples, timed alone).
Times are CPU time of this process (best of several), robust to a shared machine.

Run from the repository root: ``python -m bench.collision_speed [--quick]``. Prints a table
and writes bench/results/collision_speed.json.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from armctl.config.waypoints import load_waypoints
from armctl.kinematics.arm import Arm
from armctl.planning.planner import collision_checker, plan
from bench import Row, best_seconds, format_table, write_results

DEMOS = Path(__file__).resolve().parents[1] / "configs" / "waypoints"
CASES = ("wave", "around-the-mug", "pick-and-place", "openmanipulator-x")
SAMPLES = 1000
TARGET = 0.050  # [s] per 1000 samples


def measure(name: str, repeat: int) -> list[Row]:
    job = load_waypoints(DEMOS / f"{name}.yaml")
    arm = Arm.from_config(Path(job.arm))
    obstacles = arm.spec.obstacles + job.obstacles
    clearance = job.clearance if job.clearance is not None else arm.spec.clearance
    checker = collision_checker(arm, obstacles, clearance)
    planned = plan(job, arm)
    moving = planned.joint_angles(np.linspace(0.0, planned.duration, SAMPLES))
    held = np.repeat(moving[:1], SAMPLES, axis=0)
    own = planned.check_angles
    assert checker.first_collision(moving) is None  # clear: every sample is checked
    times = best_seconds({"moving": lambda: checker.first_collision(moving),
                          "hold": lambda: checker.first_collision(held),
                          "own": lambda: checker.first_collision(own),
                          "plan": lambda: plan(job, arm)}, repeat=repeat, repeats={"plan": max(1, repeat // 2)})
    per_1000 = times["moving"].cpu
    note = "meets" if per_1000 <= TARGET else "MISSES"
    return [
        Row(name, "moving, 1000 samples", per_1000 * 1e3, "ms", note=f"{note} target {TARGET * 1e3:g} ms"),
        Row(name, "moving, per sample", per_1000 / SAMPLES * 1e6, "µs"),
        Row(name, "hold, 1000 equal samples", times["hold"].cpu * 1e3, "ms", note="one detection"),
        Row(name, f"plan() ({len(own)} check samples)", times["plan"].cpu * 1e3, "ms"),
        Row(name, "collision check share of plan()", 100 * times["own"].cpu / times["plan"].cpu, "%",
            note=f"{times['own'].cpu * 1e3:.2f} ms"),
    ]


def main(argv: list[str] | None = None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = parser.parse_args(argv)
    rows = [row for name in CASES for row in measure(name, 2 if args.quick else 7)]
    print(format_table("collision check (CPU time, best of several)", rows))
    write_results("collision_speed", rows, quick=args.quick, target_ms_per_1000=TARGET * 1e3)
    return 0 if all(r.value <= TARGET * 1e3 for r in rows if r.implementation == "moving, 1000 samples") else 1


if __name__ == "__main__":
    raise SystemExit(main())
