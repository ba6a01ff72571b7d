"""Position IK of the "planar" layout (openmanipulator-x), compiled, one point at a time.

A 2-joint shoulder (waist yaw + pitch, the pitch joint on the yaw axis), then elbow pitch and
wrist pitch parallel to the shoulder pitch, all links in one plane. Waist yaw turns the plane
to the target; a planar two-link solution places the wrist; the tool pitch (the sum of the
three pitch angles: the tool link's pitch) is the redundancy. Entry: `solve_points`, called
by `armctl.position_ik.ik_position`; `annulus` for its errors. Points world frame [m], angles
[rad].
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from armctl.branch_choice import nearest, outside_limits
from armctl.compiled import kernel
from armctl.reach import (DOWN_ONLY, FREE, GEOMETRY_TOLERANCE, UP_ONLY, ZOOM_ROUNDS, elbow_angles, evenly_spaced,
                          miss, searcher, within)
from armctl.scalar_ops import across, add, angle_about, cross, dot, length, rotate_about, row3, sub, unit, vec3, wrap

if TYPE_CHECKING:
    from armctl.kinematics import Arm

PITCH_SEARCH = 72  # tool pitches tried when the default one cannot reach or passes a limit


@kernel
def _is_up(elbow_at, line, up, normal):
    """True where the elbow point lies on the `up` side of the line (the `normal` rule if vertical)."""
    line = unit(line)
    height = dot(across(elbow_at, line), up)
    if abs(height) < GEOMETRY_TOLERANCE:
        return dot(cross(line, elbow_at), normal) < 0.0
    return height > 0.0


@kernel
def _lift(origins, yaw_axis, pitch_axis, bend, toward):
    """Shoulder pitch [rad] that aims the two links (elbow at `bend`) along `toward`, and whether
    the elbow is then on the up side."""
    link = add(row3(origins, 2), rotate_about(pitch_axis, bend, row3(origins, 3)))
    lift = angle_about(pitch_axis, link, toward)
    return lift, _is_up(rotate_about(pitch_axis, lift, row3(origins, 2)), toward, yaw_axis, pitch_axis)


@kernel
def _waist_yaw(axes, zero, point, previous):
    """The waist angle [rad] that turns the arm's plane to the point (`previous`'s where the point
    lies on the waist axis)."""
    yaw_axis, pitch_axis = row3(axes, 0), row3(axes, 1)
    level = across(sub(vec3(point), row3(zero, 0)), yaw_axis)
    if length(level) < GEOMETRY_TOLERANCE:
        return previous[0]
    return angle_about(yaw_axis, cross(pitch_axis, yaw_axis), level)


@kernel
def _planar_reach(context, tool_pitch, turn):
    """Facing the target (turn 0) or reaching back over the top (1): the waist heading [rad],
    the pitch joint -> wrist joint vector (yaw link frame), its length, the two elbow angles and
    the (nearest, farthest) reach [m]."""
    axes, origins, tool, lower, upper, zero, point, previous, wrist_target, sides, yaw = context
    yaw_axis, pitch_axis = row3(axes, 0), row3(axes, 1)
    offset = sub(vec3(point), row3(zero, 0))
    heading = previous[0] + wrap(yaw + turn * math.pi - previous[0])
    local = rotate_about(yaw_axis, -heading, offset)
    if not wrist_target:
        local = sub(local, rotate_about(pitch_axis, tool_pitch, vec3(tool)))
    toward = sub(local, row3(origins, 1))
    distance = length(toward)
    bends, bounds = elbow_angles(row3(origins, 2), row3(origins, 3), pitch_axis, distance)
    return heading, toward, distance, bends, bounds


@kernel
def _planar_solve(context, tool_pitch):
    """Angles (4,), reached and miss [m] for a tool pitch [rad]: of the candidates facing the target
    and reaching back over the top, with the elbow on the context's side(s), the nearest."""
    axes, origins, tool, lower, upper, zero, point, previous, wrist_target, sides, yaw = context
    yaw_axis, pitch_axis = row3(axes, 0), row3(axes, 1)
    candidates, reached = np.empty((4, 4)), np.empty(4, np.bool_)
    reached[:] = True
    count, shortest = 0, np.inf
    for turn in range(2):
        heading, toward, distance, bends, bounds = _planar_reach(context, tool_pitch, turn)
        hit = within(bounds, distance)
        shortest = min(shortest, miss(bounds, distance))
        if not hit:  # out of reach this way: only its miss counts
            continue
        lift0, up0 = _lift(origins, yaw_axis, pitch_axis, bends[0], toward)
        lift1 = _lift(origins, yaw_axis, pitch_axis, bends[1], toward)[0]
        for up in (True, False):  # the two branches lie on opposite sides of the shoulder -> wrist line
            if (sides == UP_ONLY and not up) or (sides == DOWN_ONLY and up):
                continue
            first = up0 == up
            lift = previous[1] + wrap((lift0 if first else lift1) - previous[1])
            bend = previous[2] + wrap((bends[0] if first else bends[1]) - previous[2])
            hand = previous[3] if wrist_target else previous[3] + wrap(tool_pitch - lift - bend - previous[3])
            candidates[count, 0], candidates[count, 1], candidates[count, 2] = heading, lift, bend
            candidates[count, 3] = hand
            count += 1
    if count == 0:  # neither way reaches
        return previous.copy(), False, shortest
    return candidates[nearest(candidates[:count], previous, lower, upper, reached[:count])].copy(), True, shortest


@kernel
def _pitch_bound(context, tool_pitch):
    """Every candidate for a tool pitch is at least this far from `previous`: its three pitch
    angles add up to the tool pitch (+ 2πk), so by Cauchy–Schwarz Σ Δ² >= (wrapped Δ sum)² / 3."""
    axes, origins, tool, lower, upper, zero, point, previous, wrist_target, sides, yaw = context
    if wrist_target:  # the hand is held: no bound
        return 0.0
    return wrap(tool_pitch - previous[1] - previous[2] - previous[3]) ** 2 / 3.0


_search_pitch = searcher(_planar_solve, _pitch_bound)


@kernel
def solve_points(axes, origins, tool, lower, upper, zero, points, previous, given, elbow, wrist_target, pitch_given,
                pitches):
    """Per sample: angles (S, 4), reached (S,), and the facing solution's distance (S,) and reach (S, 2) [m];
    and whether every sample is reached within the limits (distance and reach are reported, for the
    others 0). pitches: (S,) or (1,) for all [rad]."""
    count = previous.shape[0]
    ok = True
    angles, reached, distance, bounds = np.empty((count, 4)), np.empty(count, np.bool_), np.empty(count), \
        np.empty((count, 2))
    searched = not pitch_given and not wrist_target
    first_sides = FREE if elbow == FREE and given else (DOWN_ONLY if elbow == DOWN_ONLY else UP_ONLY)
    for s in range(count):
        before = previous[s]
        pitch = (pitches[s] if pitches.shape[0] > 1 else pitches[0]) if pitch_given else (before[1] + before[2] + before[3] if given else 0.0)
        yaw = _waist_yaw(axes, zero, points[s], before)  # whatever the tool pitch
        context = (axes, origins, tool, lower, upper, zero, points[s], before, wrist_target, first_sides, yaw)
        solved, hit, _ = _planar_solve(context, pitch)
        if searched or elbow == FREE:
            wider = (axes, origins, tool, lower, upper, zero, points[s], before, wrist_target, elbow, yaw)
            values = evenly_spaced(pitch - math.pi, 2.0 * math.pi, PITCH_SEARCH) if searched else np.full(1, pitch)
            solved, hit = _search_pitch(wider, solved, hit, before, lower, upper, values, ZOOM_ROUNDS)
        angles[s], reached[s] = solved, hit
        if hit and not outside_limits(solved, lower, upper):
            distance[s], bounds[s, 0], bounds[s, 1] = 0.0, 0.0, 0.0  # nothing to report
        else:  # the facing solution's reach, to report
            ok = False
            facing = _planar_reach(context, pitch, 0)
            distance[s], bounds[s, 0], bounds[s, 1] = facing[2], facing[4][0], facing[4][1]
    return angles, reached, distance, bounds, ok


def annulus(arm: Arm, centre: np.ndarray, points) -> tuple[np.ndarray, np.ndarray]:
    """Distance (...) from the pitch joint and the reach (..., 2) over every tool pitch [m]."""
    lengths = np.linalg.norm([arm.origins[2], arm.origins[3], arm.tool], axis=-1)
    outer = lengths.sum()
    inner = max(0.0, 2 * lengths.max() - outer)
    distance = np.linalg.norm(points - centre, axis=-1)
    return distance, np.broadcast_to([inner, outer], distance.shape + (2,))
