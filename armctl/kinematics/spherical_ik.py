"""Position IK of the "spherical" layout (armctl-4, armctl-6), compiled, one point at a time.

A 3-joint shoulder group whose axes meet at one point C, then a 1-joint elbow. The elbow
angle follows from the distance |target - C|; the shoulder orientation points the arm at the
target, with the swivel angle ψ of the elbow about the line C -> target as the free
parameter, and is decomposed by the 3-joint IK (`group_ik.solve_group`). Joints after the
elbow (a wrist) keep their `previous` angles; for a tool target the first of them is searched
where the held wrist cannot reach the point or no swivel puts it within the limits. Entry:
`solve_points`, called by `armctl.kinematics.position_ik.ik_position`. Points world frame [m], angles [rad].
"""

from __future__ import annotations

import math

import numpy as np

from armctl.kinematics.branch_choice import candidate_cost, into_limits, outside_limits
from armctl.kinematics.chain import joint_position
from armctl.kinematics.compiled import kernel
from armctl.kinematics.group_ik import davenport, solve_group
from armctl.kinematics.reach import (DOWN_ONLY, FREE, GEOMETRY_TOLERANCE, REFINE_ROUNDS, ZOOM_ROUNDS, elbow_angles, evenly_spaced,
                          miss, searcher, within)
from armctl.kinematics.scalar_ops import (across, add, axis_angle, cross, dot, finite, from_frames, length, qmul, rotate_about,
                               row3, scale, sub, unit, vec3, wrap)

POSITION_GIMBAL_TOLERANCE = 1e-9  # [rad] hold the yaw only this close to lock, so the point is exact
SWIVEL_SEARCH = 12  # swivel angles tried when the default one passes a limit
WRIST_SEARCH = 16  # first-wrist-joint angles tried when the held wrist cannot reach (tool target)


@kernel
def _reference_up(line):
    """Unit world up made perpendicular to the unit line (world x where the line is vertical)."""
    up = across((0.0, 0.0, 1.0), line)
    if length(up) < GEOMETRY_TOLERANCE:
        up = across((1.0, 0.0, 0.0), line)
    return unit(up)


@kernel
def _frame(first, second):
    """Right-handed orthonormal columns: unit `first`, `second` made perpendicular, their cross."""
    second = unit(across(second, first))
    return first, second, cross(first, second)


@kernel
def _spherical_reach(axes, origins, tool, centre, zero, e, point, previous, wrist_target):
    """Unit line shoulder centre -> point, the upper arm (centre -> elbow joint) and forearm
    (elbow joint -> point, elbow link frame, the wrist at `previous`), the two elbow angles,
    the distance and the (nearest, farthest) reach [m]."""
    n = axes.shape[0]
    upper_arm = sub(row3(zero, e), vec3(centre))
    if wrist_target:
        forearm = row3(origins, e + 1)
    elif e + 1 == n:
        forearm = vec3(tool)
    else:  # the tool with the wrist at its previous angles
        rest = previous.copy()
        rest[:e + 1] = 0.0
        forearm = sub(joint_position(axes, origins, tool, rest, n), row3(zero, e))
    toward = sub(vec3(point), vec3(centre))
    distance = length(toward)
    bends, bounds = elbow_angles(upper_arm, forearm, row3(axes, e), distance)
    return scale(1.0 / distance, toward), upper_arm, forearm, bends, distance, bounds


@kernel
def _default_swivel(axes, origins, tool, centre, e, line, previous, given, swivel, elbow):
    """ψ [rad]: `swivel` (NaN: none), else the previous elbow's, else 0; +π for elbow "down"."""
    turn = math.pi if elbow == DOWN_ONLY else 0.0
    if not math.isnan(swivel):
        return swivel + turn
    if not given:
        return turn
    up = _reference_up(line)
    last = across(sub(joint_position(axes, origins, tool, previous, e), vec3(centre)), line)
    if length(last) <= GEOMETRY_TOLERANCE:
        return turn
    return math.atan2(dot(cross(line, up), last), dot(up, last))


@kernel
def _held_shoulder(axes, q, previous, lower, upper):
    """The shoulder angles for rotation q at gimbal lock, by the 3-joint IK's rule (the yaw held)."""
    targets, start = np.empty((1, 1, 4)), np.empty((1, previous.shape[0]))
    targets[0, 0, 0], targets[0, 0, 1], targets[0, 0, 2], targets[0, 0, 3] = q
    start[0] = previous
    shoulder = solve_group(axes[:3], axes[0], targets, start, 0, lower, upper, POSITION_GIMBAL_TOLERANCE, False)[0]
    return shoulder[0, 0, 0], shoulder[0, 0, 1], shoulder[0, 0, 2]


@kernel
def _elbow_links(axes, e, upper_arm, forearm, line, bends, previous):
    """Per elbow branch: the elbow angle [rad] (unwrapped from `previous`'s) and the shoulder rotation
    at swivel 0 that points the arm from the shoulder centre along the unit line (world frame)."""
    axis = row3(axes, e)
    world = _frame(line, _reference_up(line))
    thetas, rotations = np.empty(2), np.empty((2, 4))
    for b in range(2):
        theta = previous[e] + wrap(bends[b] - previous[e])
        link = add(upper_arm, rotate_about(axis, theta, forearm))
        link_line = unit(link)
        link_side = across(upper_arm, link_line)
        if length(link_side) < GEOMETRY_TOLERANCE:
            link_side = cross(link, axis)
        thetas[b] = theta
        link_frame = _frame(link_line, link_side)
        rotations[b, 0], rotations[b, 1], rotations[b, 2], rotations[b, 3] = from_frames(world, link_frame)
    return thetas, rotations


@kernel
def _spherical_solve(context, psi):
    """Joint angles (n,) for swivel ψ [rad]: of both elbow branches and both shoulder branches the
    one within the limits nearest `previous`; and the context's reached flag and miss [m] (the
    swivel does not change the reach)."""
    axes, lower, upper, e, line, thetas, rotations, previous, reached, short = context
    n = axes.shape[0]
    a1, a2, a3 = row3(axes, 0), row3(axes, 1), row3(axes, 2)
    swivel = axis_angle(line, psi)  # the swivel turns the arm about the line
    candidate, best, best_cost = np.empty(n), previous.copy(), np.inf
    for j in range(n):  # the joints after the elbow keep theirs
        candidate[j] = into_limits(previous[j], lower[j], upper[j])
    for b in range(2):
        q = qmul(swivel, (rotations[b, 0], rotations[b, 1], rotations[b, 2], rotations[b, 3]))
        triple1, triple2, lock = davenport(q, a1, a2, a3)
        held = lock < POSITION_GIMBAL_TOLERANCE
        candidate[e] = into_limits(thetas[b], lower[e], upper[e])
        for option in range(1 if held else 2):
            triple = _held_shoulder(axes, q, previous, lower, upper) if held else (triple1 if option == 0 else triple2)
            for j in range(3):
                candidate[j] = into_limits(previous[j] + wrap(triple[j] - previous[j]), lower[j], upper[j])
            cost = candidate_cost(candidate, previous, lower, upper, True)
            if cost < best_cost:
                best[:], best_cost = candidate, cost
    return best, reached, short


_search_swivel = searcher(_spherical_solve)


@kernel
def _spherical_attempt(axes, origins, tool, lower, upper, centre, zero, e, point, previous, given, swivel,
                       elbow, wrist_target, zoom_rounds, refine_rounds):
    """Angles (n,), reached, distance and reach [m] with the wrist at `previous`; the swivel
    (and elbow side) searched where not given and the default fails."""
    line, upper_arm, forearm, bends, distance, bounds = _spherical_reach(axes, origins, tool, centre, zero, e,
                                                                         point, previous, wrist_target)
    reached = within(bounds, distance)
    psi = _default_swivel(axes, origins, tool, centre, e, line, previous, given, swivel, elbow)
    if not reached:  # no swivel changes the reach; the angles do not matter
        return previous.copy(), reached, distance, bounds
    thetas, rotations = _elbow_links(axes, e, upper_arm, forearm, line, bends, previous)
    context = (axes, lower, upper, e, line, thetas, rotations, previous, reached, miss(bounds, distance))
    angles = _spherical_solve(context, psi)[0]
    if not math.isnan(swivel) and elbow != FREE:  # nothing to search
        return angles, reached, distance, bounds
    if math.isnan(swivel):
        values = evenly_spaced(psi, 2.0 * math.pi, SWIVEL_SEARCH)
    else:  # the swivel given, the elbow side free
        values = np.array([psi + math.pi])
    angles = _search_swivel(context, angles, reached, previous, lower, upper, values, zoom_rounds, refine_rounds)[0]
    return angles, reached, distance, bounds


@kernel
def _wrist_solve(context, value):
    """`_spherical_attempt` (coarse) with the first wrist joint at `value` [rad]."""
    axes, origins, tool, lower, upper, centre, zero, e, point, previous, given, swivel, elbow = context
    start = previous.copy()
    start[e + 1] = value
    angles, hit, distance, bounds = _spherical_attempt(axes, origins, tool, lower, upper, centre, zero, e, point,
                                                       start, given, swivel, elbow, False, 0, 0)
    return angles, hit, miss(bounds, distance)


@kernel
def _wrist_bound(context, value):
    """Every candidate with the first wrist joint at `value` (or a 2π copy) is at least this far from
    `previous`."""
    axes, origins, tool, lower, upper, centre, zero, e, point, previous, given, swivel, elbow = context
    return wrap(value - previous[e + 1]) ** 2


_search_wrist = searcher(_wrist_solve, _wrist_bound)


@kernel
def solve_points(axes, origins, tool, lower, upper, centre, zero, e, points, previous, given, swivels, elbow,
                   wrist_target):
    """Per sample: angles (S, n), reached (S,), distance (S,) and reach (S, 2) [m] to report; and
    whether every sample is reached within the limits. swivels: (S,) or (1,) for all [rad], NaN: free."""
    count, n = previous.shape
    ok = True
    wrist = e + 1
    angles, reached, distance, bounds = np.empty((count, n)), np.empty(count, np.bool_), np.empty(count), \
        np.empty((count, 2))
    for s in range(count):
        if not (finite(points[s]) and finite(previous[s])):  # not ok: the caller words the error
            angles[s], reached[s], distance[s], bounds[s] = np.nan, False, 0.0, 0.0
            ok = False
            continue
        swivel = swivels[s] if swivels.shape[0] > 1 else swivels[0]
        free_wrist = not wrist_target and wrist < n
        # with a free wrist, narrow swivel windows of the held wrist are zoomed into only if bending
        # the wrist finds nothing (the zoom costs more than the wrist search)
        solved, hit, far, reach = _spherical_attempt(axes, origins, tool, lower, upper, centre, zero, e, points[s],
                                                     previous[s], given, swivel, elbow, wrist_target,
                                                     0 if free_wrist else ZOOM_ROUNDS, REFINE_ROUNDS)
        if free_wrist:  # the wrist may bend where the held one fails
            context = (axes, origins, tool, lower, upper, centre, zero, e, points[s], previous[s], given, swivel, elbow)
            grid = np.linspace(lower[wrist], upper[wrist], WRIST_SEARCH)  # evenly spaced: zoomable
            held_reached = hit
            solved, hit = _search_wrist(context, solved, hit, previous[s], lower, upper, grid, 1, 1)
            if held_reached and outside_limits(solved, lower, upper):
                zoomed = _spherical_attempt(axes, origins, tool, lower, upper, centre, zero, e, points[s],
                                            previous[s], given, swivel, elbow, False, ZOOM_ROUNDS, REFINE_ROUNDS)[0]
                if not outside_limits(zoomed, lower, upper):
                    solved, hit = zoomed, True
            if not hit:  # report the nearest miss over the wrist grid and straight
                best = np.inf
                straight = 1 if lower[wrist] < 0.0 < upper[wrist] else 0
                for i in range(WRIST_SEARCH + straight):
                    start = previous[s].copy()
                    start[wrist] = grid[i] if i < WRIST_SEARCH else 0.0
                    tried = _spherical_reach(axes, origins, tool, centre, zero, e, points[s], start, False)
                    short = miss(tried[5], tried[4])
                    if short < best:
                        best, far, reach = short, tried[4], tried[5]
        angles[s], reached[s], distance[s] = solved, hit, far
        bounds[s, 0], bounds[s, 1] = reach
        ok = ok and hit and not outside_limits(solved, lower, upper)
    return angles, reached, distance, bounds, ok
