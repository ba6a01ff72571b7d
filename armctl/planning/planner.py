"""From waypoints and an arm to a checked, timed trajectory: `plan`.

Each waypoint is turned into joint angles (group IK, or position IK for tool targets),
refused with its name and line if it cannot be reached; segments without a time are
timed from the joints' velocity and acceleration limits. Each group then gets a path
that follows its geometry: a 3-joint group's orientation on S³ (slerp or a smooth
spherical spline), a 2-joint group's pointing direction on S² (geometric slerp), a
1-joint group's angle. Finally the whole path is solved by IK at `check_rate` and
checked against joint limits and velocity limits: a segment the planner timed itself
is stretched until it fits, a segment whose time the file fixed is refused, naming
the segment, the joint and the speed it would need. A segment arriving at a `joints:` pin
whose IK along the path would end on another branch than the pin is interpolated in
joint space instead (`Plan.joint_space`), so it ends exactly on the pin. Every waypoint's
pose and then every check sample is checked for collisions (`armctl.scene.collisions`: the table, the arm
itself, the obstacles of the arm and waypoint files, within their clearance).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from armctl.config.waypoints import Waypoint, WaypointFile
from armctl.errors import PlanningError
from armctl.kinematics.arm import Arm
from armctl.planning.checks import (MAX_DURATION, MAX_STRETCH, check_collisions, check_duration, dense_check,
                                    joint_space_segments)
from armctl.planning.motion import Keyframe, Plan, build, segment_name
from armctl.planning.options import PlanOptions
from armctl.planning.timing import timed_keyframes
from armctl.planning.waypoint_poses import resolve

if TYPE_CHECKING:
    from armctl.scene.collisions import CollisionChecker

__all__ = ["plan", "collision_checker", "Plan", "Keyframe", "PlanOptions", "MAX_DURATION"]

log = logging.getLogger(__name__)


def plan(waypoints: WaypointFile | Sequence[Waypoint], arm: Arm, *, start=None,
         interpolation: str | None = None, easing: str | None = None,
         options: PlanOptions = PlanOptions()) -> Plan:
    """Plan the motion through `waypoints`; PlanningError lists every problem, by waypoint.

    start: (n,) joint angles [rad] the arm is at; when it differs from the first waypoint a
    lead-in segment comes first, timed by the first waypoint's `duration` or else from the limits
    (it may leave contacts the start pose is in, not deepen them). Default: the first waypoint itself.
    """
    obstacles, clearance = arm.spec.obstacles, arm.spec.clearance
    if isinstance(waypoints, WaypointFile):
        where = str(waypoints.path)
        interpolation = interpolation or waypoints.interpolation
        easing = easing or waypoints.easing
        items = list(waypoints.waypoints)
        obstacles = obstacles + waypoints.obstacles
        clearance = waypoints.clearance if waypoints.clearance is not None else clearance
    else:
        where, items = "waypoints", list(waypoints)
    checker = collision_checker(arm, obstacles, clearance)
    interpolation, easing = interpolation or "slerp", easing or "minimum-jerk"
    if not items:
        raise PlanningError(f"{where}: no waypoints")

    def located(wp: Waypoint) -> str:
        return f"{where}:{wp.line}" if wp.line else where

    problems: list[str] = []
    previous = np.zeros(len(arm.joints)) if start is None else np.asarray(start, dtype=float)
    targets = []
    for wp in items:
        previous = resolve(wp, arm, previous, options, located(wp), problems, checker)
        targets.append(previous)
    if problems:
        raise PlanningError("\n".join(problems))

    keyframes = timed_keyframes(items, targets, arm, start, easing, options, located, problems)
    if problems:
        raise PlanningError("\n".join(problems))
    if len(keyframes) == 1:  # one waypoint, where the arm already is: hold it a moment
        only = keyframes[0]
        keyframes.append(Keyframe(f"{only.name} (hold)", only.time + options.min_segment, only.angles, "hold",
                                  only.easing, only.waypoint))
    for _ in range(options.stretch_rounds):
        check_duration(keyframes, where, located)
        result = build(arm, keyframes, interpolation)
        result.joint_space = joint_space_segments(result, options)
        stretched = dense_check(result, options, located, problems)
        if problems:
            raise PlanningError("\n".join(problems))
        if not stretched:
            check_collisions(result, checker, located, problems)
            if problems:
                raise PlanningError("\n".join(problems))
            for k in sorted(result.joint_space):
                log.info("%s: interpolated in joint space: along the path of orientations the IK would arrive "
                         "on another branch than the pinned joints", segment_name(result.keyframes, k, located))
            return result
        keyframes, before = stretched, keyframes
    k = next(k for k in range(1, len(keyframes))  # the first segment the last round still stretched
             if keyframes[k].time - keyframes[k - 1].time > before[k].time - before[k - 1].time)
    rounds = f"{options.stretch_rounds} round{'s' * (options.stretch_rounds != 1)}"
    raise PlanningError(f"{segment_name(keyframes, k, located)}: its joint speeds stay above their limits "
                        f"after {rounds} of stretching it (at most {MAX_STRETCH:g} x each); give it a "
                        "`duration:`, or add a waypoint between these two")


def collision_checker(arm: Arm, obstacles=(), clearance: float | None = None) -> CollisionChecker:
    """The checker of `arm` with `obstacles` (config.obstacles.Obstacle) and `clearance` [m];
    one per arm file, obstacle list and clearance in a process (compiling the model costs ms)."""
    return _checker(arm.spec, tuple(obstacles), clearance)


@lru_cache(maxsize=8)
def _checker(spec, obstacles: tuple, clearance: float | None) -> CollisionChecker:
    from armctl.scene.collisions import CollisionChecker  # MuJoCo loads when a plan is made, not on import

    return CollisionChecker(spec, obstacles, clearance)
