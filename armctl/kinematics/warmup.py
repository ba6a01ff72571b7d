"""Compile every kinematics kernel ahead of the first job: what `pip install` and `armctl compile` run.

Each kernel compiles for the argument types of its first call, so the warm-up makes every
call the planner and the control loop make, with the same types: forward kinematics of one
configuration and of many, group orientations in both frames, orientation IK of one sample
and of a path (orientations, and directions for 2-joint groups), and position IK with each
free parameter given or searched, for every preset arm (between them they have every group
kind and both position-IK layouts). The results go to the kernel cache
(`armctl.kinematics.compiled.CACHE_DIR`); a later process loads them instead of compiling.

    python -m armctl.kinematics.warmup       # prints how long it took
"""

from __future__ import annotations

import sys
import time
from contextlib import suppress

import numpy as np

from armctl.config import load_arm, preset_names
from armctl.config.waypoints import FRAMES
from armctl.errors import ArmctlError, PlanningError
from armctl.kinematics.arm import Arm
from armctl.kinematics.compiled import CACHE_DIR
from armctl.kinematics.position_ik import position_layout


def _orientation_ik(arm: Arm) -> None:
    """`Arm.ik` as the planner calls it: one sample per waypoint, paths per segment."""
    rest = np.zeros(arm.n)
    for frame in FRAMES:
        single = arm.group_orientations(rest, frame)
        path = arm.group_orientations(np.zeros((2, arm.n)), frame)
        for name in arm.groups:
            arm.ik({name: single[name]}, previous=rest, frame=frame)
        arm.ik(path, previous=rest, frame=frame, check_limits=False)
    directions = {name: np.tile(group.pointing, (2, 1)) for name, group in arm.groups.items() if group.kind == "S2"}
    if directions:
        arm.ik(directions, previous=rest, check_limits=False)


def _position_ik(arm: Arm) -> None:
    """`Arm.ik_position` with each free parameter given and left to the search."""
    try:
        layout = position_layout(arm)
    except PlanningError:
        return  # no position IK for this arm
    rest = np.zeros(arm.n)
    point = arm.fk(rest).tool_position
    targets = ("tool", "wrist") if layout.elbow + 1 < arm.n else ("tool",)
    given = {"swivel": 0.0} if layout.kind == "spherical" else {"tool_pitch": 0.0}
    for target in targets:
        for previous in (None, rest):
            for options in ({}, {**given, "elbow": "up"}):
                with suppress(ArmctlError):  # the kernel has run (and compiled) before any refusal
                    arm.ik_position(point, previous, target=target, **options)


def compile_kernels() -> float:
    """Compile (or load from the cache) every kernel with every argument type a job uses; the
    seconds it took."""
    start = time.perf_counter()
    for name in preset_names():
        arm = Arm(load_arm(name))
        arm.fk(np.zeros(arm.n))
        arm.fk(np.zeros((2, arm.n)))
        _orientation_ik(arm)
        _position_ik(arm)
    return time.perf_counter() - start


def main() -> int:
    seconds = compile_kernels()
    print(f"armctl: kinematics kernels ready in {seconds:.1f} s ({CACHE_DIR or 'not cached: no writable directory'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
