"""Each waypoint as joint angles: group IK of its orientations, `joints:` pins, position IK of a
tool target (searching its free parameter for a pose clear of collisions), every problem said
with the waypoint's file and line.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from armctl.config.waypoints import Waypoint
from armctl.errors import PlanningError, UnreachableError
from armctl.kinematics.arm import Arm
from armctl.kinematics.position_ik import position_layout
from armctl.planning.options import PlanOptions

if TYPE_CHECKING:
    from armctl.scene.collisions import CollisionChecker

log = logging.getLogger(__name__)

# The free parameter's offsets tried, nearest first, when the default pose of a tool target
# collides: every 10° round the circle (the elbow's swivel, or a planar arm's tool pitch).
_ALTERNATIVES = tuple(math.radians(sign * a) for a in range(10, 181, 10) for sign in (1, -1))[:-1]


def _fail(problems: list[str], where: str, waypoint: Waypoint, message: str) -> None:
    problems.append(f"{where}: {waypoint.label}: {message}")


def resolve(waypoint: Waypoint, arm: Arm, previous: np.ndarray, options: PlanOptions,
             where: str, problems: list[str], checker: CollisionChecker) -> np.ndarray:
    """Joint angles (n,) [rad] that reach `waypoint` starting from `previous`, clear of collisions.
    A waypoint refused gives its angles put within the limits, so that the waypoints after it
    are judged by their own targets (its out-of-limit angle is not said again for each)."""
    found = len(problems)
    angles = _resolved(waypoint, arm, previous, options, where, problems, checker)
    return angles if len(problems) == found else np.clip(angles, arm.lower, arm.upper)


def _resolved(waypoint: Waypoint, arm: Arm, previous: np.ndarray, options: PlanOptions,
              where: str, problems: list[str], checker: CollisionChecker) -> np.ndarray:
    angles = previous.copy()
    try:
        if waypoint.tool is not None:
            return _resolve_tool(waypoint, arm, previous, where, problems, checker)
        if waypoint.joints is not None:
            angles = _pinned(waypoint, arm, angles, where, problems)
        for name, target in waypoint.groups.items():
            group = arm.groups.get(name)
            if group is None:
                _fail(problems, where, waypoint, f"{name}: the arm {arm.spec.name} has no {name} group "
                                                 f"(groups: {', '.join(arm.groups)})")
                continue
            if target.angle is not None:
                if group.kind != "S1":
                    _fail(problems, where, waypoint, f"{name}: `angle` is for a 1-joint group; {name} has "
                                                     f"{len(group.joint_indices)} joints")
                    continue
                angles[group.joint_indices[0]] = target.angle
                arm.check_limits(angles)
                continue
            solution = arm.ik({name: target.orientation}, previous=angles, frame=target.frame)
            residual = float(solution.residual[name])
            if residual > options.residual_tolerance:
                _fail(problems, where, waypoint,
                      f"{name}: the {len(group.joint_indices)}-joint {name} cannot reach this orientation: "
                      f"it misses it by {math.degrees(residual):.2f}° (tolerance "
                      f"{math.degrees(options.residual_tolerance):.2f}°)")
                continue
            angles = solution.angles
    except UnreachableError as e:
        _fail(problems, where, waypoint, f"tool target unreachable: {e}")
    except PlanningError as e:  # JointLimitError and layouts IK cannot solve
        _fail(problems, where, waypoint, str(e))
    else:
        moved = waypoint.groups or waypoint.joints is not None
        contacts = checker.contacts(angles) if moved else []  # a hold alone: checked before
        if contacts:
            _fail(problems, where, waypoint, f"this pose collides: {checker.describe(contacts[0])}")
    return angles


def _pinned(waypoint: Waypoint, arm: Arm, angles: np.ndarray, where: str, problems: list[str]) -> np.ndarray:
    """`angles` (n,) [rad] with the waypoint's `joints:` pins set; each pin refused (named by its field)
    for a joint the arm lacks, one of a group the waypoint also targets, or one beyond its limits."""
    pinned = angles.copy()
    for name, angle in waypoint.joints.angles.items():
        field = f"waypoints[{waypoint.index}].joints.{name}"
        if name not in arm.joint_names:
            _fail(problems, where, waypoint, f"{field}: the arm {arm.spec.name} has no joint {name} "
                                             f"(joints: {', '.join(arm.joint_names)})")
            continue
        j = arm.joint_names.index(name)
        group = arm.joints[j].group
        if group in waypoint.groups:
            _fail(problems, where, waypoint, f"{field}: {name} is a joint of the {group} group, which this "
                                             f"waypoint also targets; give {group} or pin its joints, not both")
        elif not arm.lower[j] <= angle <= arm.upper[j]:
            _fail(problems, where, waypoint, f"{field}: {math.degrees(angle):.1f}° is outside its limits ["
                                             f"{math.degrees(arm.lower[j]):.1f}°, {math.degrees(arm.upper[j]):.1f}°]")
        else:
            pinned[j] = angle
    return pinned


def _resolve_tool(waypoint: Waypoint, arm: Arm, previous: np.ndarray, where: str, problems: list[str],
                  checker: CollisionChecker) -> np.ndarray:
    """Position IK of a tool target; where its free parameter (the swivel of a spherical arm, the
    tool pitch of a planar one) is left to armctl and the default pose collides, the nearest
    alternative of `_ALTERNATIVES` that is clear wins. UnreachableError/PlanningError propagate."""
    tool = waypoint.tool
    spherical = position_layout(arm).kind == "spherical"
    # swivel 0 (elbow in the vertical plane through the target) unless the file says:
    # predictable poses, rather than whatever swivel the previous pose happened to have
    kwargs = {"swivel": 0.0 if tool.swivel is None else tool.swivel, "elbow": tool.elbow}
    if tool.tool_pitch is not None:
        kwargs["tool_pitch"] = tool.tool_pitch
    angles = arm.ik_position(tool.position, previous=previous, **kwargs)
    first = checker.contacts(angles)
    if not first:
        return angles
    free = "swivel" if spherical and tool.swivel is None else \
        "tool_pitch" if not spherical and tool.tool_pitch is None else None
    if free is not None:
        start = kwargs["swivel"] if spherical else _tool_pitch(arm, angles)
        for step in _ALTERNATIVES:
            try:
                candidate = arm.ik_position(tool.position, previous=previous, **{**kwargs, free: start + step})
            except PlanningError:  # out of the limits or of reach at this value: try the next
                continue
            if not checker.contacts(candidate):
                log.info("%s: %s: %s %+.0f° keeps the arm clear", where, waypoint.label, free, math.degrees(step))
                return candidate
    tried = (f"; no {'swivel' if spherical else 'tool pitch'} within ±180° keeps the arm clear" if free
             else f"; leave out {'swivel' if spherical else 'tool_pitch'} to let armctl search for a clear pose")
    _fail(problems, where, waypoint, f"this pose collides: {checker.describe(first[0])}{tried}")
    return angles


def _tool_pitch(arm: Arm, angles: np.ndarray) -> float:
    """A planar arm's tool pitch [rad]: the sum of its pitch joints' angles (all but the waist)."""
    return float(np.sum(angles[1:]))
