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
from typing import NamedTuple

import numpy as np

from armctl.kinematics.branch_choice import candidate_cost, into_limits, outside_limits
from armctl.kinematics.chain import ArmGeometry, joint_position
from armctl.kinematics.compiled import kernel
from armctl.kinematics.group_ik import GroupProblem, davenport, solve_group
from armctl.kinematics.reach import (DOWN_ONLY, FREE, GEOMETRY_TOLERANCE, REFINE_ROUNDS, ZOOM_ROUNDS, PositionRequest,
                                     PositionSolution, SearchRounds, Trial, elbow_angles, evenly_spaced, miss, searcher, within)
from armctl.kinematics.scalar_ops import (across, add, axis_angle, cross, dot, finite, from_frames, length, qmul,
                                          rotate_about, row3, scale, sub, unit, vec3, wrap)

POSITION_GIMBAL_TOLERANCE = 1e-9  # [rad] hold the yaw only this close to lock, so the point is exact
SWIVEL_SEARCH = 12  # swivel angles tried when the default one passes a limit
WRIST_SEARCH = 16  # first-wrist-joint angles tried when the held wrist cannot reach (tool target)


class SphericalSample(NamedTuple):
    """One sample of `solve_points`, but for its start (which the wrist search varies)."""

    arm: ArmGeometry
    centre: tuple  # (3,) [m] world: where the shoulder axes meet
    zero: np.ndarray  # (n, 3) [m] world joint positions at zero angles
    elbow: int  # chain index of the elbow joint
    point: tuple  # (3,) [m] world: the target
    from_previous: bool  # the start was given (its elbow's swivel is the default)
    swivel_given: bool
    swivel: float  # [rad] the swivel asked for, where given
    side: int  # the elbow side: FREE, UP_ONLY or DOWN_ONLY
    wrist: bool  # the target is the wrist centre (else the tool)


class PointReach(NamedTuple):
    """How the arm stretches from the shoulder centre to a sample's point."""

    line: tuple  # unit vector, shoulder centre -> point
    upper_arm: tuple  # [m] shoulder centre -> elbow joint
    forearm: tuple  # [m] elbow joint -> point, elbow link frame (the wrist at the start's angles)
    bends: tuple  # the two elbow angles [rad] that set the distance
    distance: float  # [m] shoulder centre -> point
    bounds: tuple  # the (nearest, farthest) distance [m] the elbow reaches


class SwivelContext(NamedTuple):
    """What the solves of one reached sample at any swivel share."""

    arm: ArmGeometry
    elbow: int  # chain index of the elbow joint
    line: tuple  # unit vector, shoulder centre -> point
    thetas: np.ndarray  # (2,) [rad] the elbow angle of each elbow branch
    rotations: np.ndarray  # (2, 4) the shoulder rotation at swivel 0 of each elbow branch
    previous: np.ndarray  # (n,) [rad] the start
    miss: float  # [m] how far the point lies out of reach (within the slack of `reach.within`)


class Attempt(NamedTuple):
    """One sample's answer with its wrist at the start's angles."""

    angles: np.ndarray  # (n,) [rad]
    reached: bool
    distance: float  # [m] shoulder centre -> point
    bounds: tuple  # the (nearest, farthest) distance [m] the elbow reaches


class WristContext(NamedTuple):
    """What the wrist search's solves of one sample share."""

    sample: SphericalSample
    previous: np.ndarray  # (n,) [rad] the start (its first wrist joint is what is searched)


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
def _point_reach(sample, previous):
    """The `PointReach` of a sample whose wrist is at previous (n,) [rad]."""
    arm, e = sample.arm, sample.elbow
    n = arm.axes.shape[0]
    upper_arm = sub(row3(sample.zero, e), sample.centre)
    if sample.wrist:
        forearm = row3(arm.origins, e + 1)
    elif e + 1 == n:
        forearm = vec3(arm.tool)
    else:  # the tool with the wrist at its previous angles
        rest = previous.copy()
        rest[:e + 1] = 0.0
        forearm = sub(joint_position(arm, rest, n), row3(sample.zero, e))
    toward = sub(sample.point, sample.centre)
    distance = length(toward)
    bends, bounds = elbow_angles(upper_arm, forearm, row3(arm.axes, e), distance)
    return PointReach(scale(1.0 / distance, toward), upper_arm, forearm, bends, distance, bounds)


@kernel
def _default_swivel(sample, line, previous):
    """ψ [rad]: the sample's swivel if given, else the previous elbow's (about the unit `line`),
    else 0; +π for elbow "down"."""
    turn = math.pi if sample.side == DOWN_ONLY else 0.0
    if sample.swivel_given:
        return sample.swivel + turn
    if not sample.from_previous:
        return turn
    up = _reference_up(line)
    last = across(sub(joint_position(sample.arm, previous, sample.elbow), sample.centre), line)
    if length(last) <= GEOMETRY_TOLERANCE:
        return turn
    return math.atan2(dot(cross(line, up), last), dot(up, last))


@kernel
def _held_shoulder(arm, q, previous):
    """The shoulder angles for rotation q at gimbal lock, by the 3-joint IK's rule (the yaw held)."""
    targets, start = np.empty((1, 1, 4)), np.empty((1, previous.shape[0]))
    targets[0, 0, 0], targets[0, 0, 1], targets[0, 0, 2], targets[0, 0, 3] = q
    start[0] = previous
    shoulder = GroupProblem(0, arm.axes[:3], arm.axes[0], arm.lower[:3], arm.upper[:3], False,
                            POSITION_GIMBAL_TOLERANCE)
    angles = solve_group(shoulder, targets, start).angles
    return angles[0, 0, 0], angles[0, 0, 1], angles[0, 0, 2]


@kernel
def _elbow_links(axes, e, reach, previous):
    """Per elbow branch: the elbow angle [rad] (unwrapped from `previous`'s) and the shoulder rotation
    at swivel 0 that points the arm from the shoulder centre along the reach's line (world frame)."""
    axis = row3(axes, e)
    world = _frame(reach.line, _reference_up(reach.line))
    thetas, rotations = np.empty(2), np.empty((2, 4))
    for b in range(2):
        theta = previous[e] + wrap(reach.bends[b] - previous[e])
        link = add(reach.upper_arm, rotate_about(axis, theta, reach.forearm))
        link_line = unit(link)
        link_side = across(reach.upper_arm, link_line)
        if length(link_side) < GEOMETRY_TOLERANCE:
            link_side = cross(link, axis)
        thetas[b] = theta
        link_frame = _frame(link_line, link_side)
        rotations[b, 0], rotations[b, 1], rotations[b, 2], rotations[b, 3] = from_frames(world, link_frame)
    return thetas, rotations


@kernel
def _spherical_solve(context, psi):
    """The `Trial` of swivel ψ [rad]: of both elbow branches and both shoulder branches the angles (n,)
    within the limits nearest `previous` (the swivel does not change the reach)."""
    arm, e, previous = context.arm, context.elbow, context.previous
    axes, lower, upper = arm.axes, arm.lower, arm.upper
    n = axes.shape[0]
    a1, a2, a3 = row3(axes, 0), row3(axes, 1), row3(axes, 2)
    swivel = axis_angle(context.line, psi)  # the swivel turns the arm about the line
    candidate, best, best_cost = np.empty(n), previous.copy(), np.inf
    for j in range(n):  # the joints after the elbow keep theirs
        candidate[j] = into_limits(previous[j], lower[j], upper[j])
    for b in range(2):
        rotation = context.rotations[b]
        q = qmul(swivel, (rotation[0], rotation[1], rotation[2], rotation[3]))
        triple1, triple2, lock = davenport(q, a1, a2, a3)
        held = lock < POSITION_GIMBAL_TOLERANCE
        candidate[e] = into_limits(context.thetas[b], lower[e], upper[e])
        for option in range(1 if held else 2):
            triple = _held_shoulder(arm, q, previous) if held else (triple1 if option == 0 else triple2)
            for j in range(3):
                candidate[j] = into_limits(previous[j] + wrap(triple[j] - previous[j]), lower[j], upper[j])
            cost = candidate_cost(candidate, previous, lower, upper)
            if cost < best_cost:
                best[:], best_cost = candidate, cost
    return Trial(best, True, context.miss)


_search_swivel = searcher(_spherical_solve)


@kernel
def _spherical_attempt(sample, previous, rounds):
    """The sample's `Attempt` from previous (n,) [rad], the wrist held there; the swivel (and elbow
    side) searched, as far as `rounds` (`reach.SearchRounds`) say, where not given and the
    default fails."""
    reach = _point_reach(sample, previous)
    reached = within(reach.bounds, reach.distance)
    psi = _default_swivel(sample, reach.line, previous)
    if not reached:  # no swivel changes the reach; the angles do not matter
        return Attempt(previous.copy(), reached, reach.distance, reach.bounds)
    thetas, rotations = _elbow_links(sample.arm.axes, sample.elbow, reach, previous)
    context = SwivelContext(sample.arm, sample.elbow, reach.line, thetas, rotations, previous,
                            miss(reach.bounds, reach.distance))
    first = _spherical_solve(context, psi)
    if sample.swivel_given and sample.side != FREE:  # nothing to search
        return Attempt(first.angles, reached, reach.distance, reach.bounds)
    if not sample.swivel_given:
        values = evenly_spaced(psi, 2.0 * math.pi, SWIVEL_SEARCH)
    else:  # the swivel given, the elbow side free
        values = np.array([psi + math.pi])
    found = _search_swivel(context, first, previous, sample.arm.lower, sample.arm.upper, values, rounds)
    return Attempt(found.angles, reached, reach.distance, reach.bounds)


@kernel
def _wrist_solve(context, value):
    """The `Trial` of the first wrist joint at `value` [rad]: `_spherical_attempt`, coarse."""
    start = context.previous.copy()
    start[context.sample.elbow + 1] = value
    attempt = _spherical_attempt(context.sample, start, SearchRounds(0, 0))
    return Trial(attempt.angles, attempt.reached, miss(attempt.bounds, attempt.distance))


@kernel
def _wrist_bound(context, value):
    """Every candidate with the first wrist joint at `value` (or a 2π copy) is at least this far from
    `previous`."""
    return wrap(value - context.previous[context.sample.elbow + 1]) ** 2


_search_wrist = searcher(_wrist_solve, _wrist_bound)


@kernel
def _nearest_miss(sample, previous, grid, held):
    """The (distance [m], reach bounds) to report of a sample no wrist reaches: of the first wrist
    joint at each value of `grid` and straight (0, where within its limits), the one missing the
    point least (the `held` attempt's if none is nearer than infinity)."""
    wrist, arm = sample.elbow + 1, sample.arm
    straight = 1 if arm.lower[wrist] < 0.0 < arm.upper[wrist] else 0
    best, distance, bounds = np.inf, held.distance, held.bounds
    for i in range(grid.shape[0] + straight):
        start = previous.copy()
        start[wrist] = grid[i] if i < grid.shape[0] else 0.0
        tried = _point_reach(sample, start)
        short = miss(tried.bounds, tried.distance)
        if short < best:
            best, distance, bounds = short, tried.distance, tried.bounds
    return distance, bounds


@kernel
def _solve_sample(sample, previous):
    """One sample's `Attempt` from previous (n,) [rad], the first wrist joint searched too for a tool
    target where the held one fails (then distance and reach: those of the wrist missing least)."""
    arm, wrist = sample.arm, sample.elbow + 1
    free_wrist = not sample.wrist and wrist < arm.axes.shape[0]
    # with a free wrist, narrow swivel windows of the held wrist are zoomed into only if bending
    # the wrist finds nothing (the zoom costs more than the wrist search)
    held = _spherical_attempt(sample, previous, SearchRounds(0 if free_wrist else ZOOM_ROUNDS, REFINE_ROUNDS))
    if not free_wrist:
        return held
    grid = np.linspace(arm.lower[wrist], arm.upper[wrist], WRIST_SEARCH)  # evenly spaced: zoomable
    start = Trial(held.angles, held.reached, miss(held.bounds, held.distance))
    found = _search_wrist(WristContext(sample, previous), start, previous, arm.lower, arm.upper, grid,
                          SearchRounds(1, 1))
    angles, reached = found.angles, found.reached
    if held.reached and outside_limits(angles, arm.lower, arm.upper):
        zoomed = _spherical_attempt(sample, previous, SearchRounds(ZOOM_ROUNDS, REFINE_ROUNDS)).angles
        if not outside_limits(zoomed, arm.lower, arm.upper):
            angles, reached = zoomed, True
    if reached:
        return Attempt(angles, reached, held.distance, held.bounds)
    distance, bounds = _nearest_miss(sample, previous, grid, held)
    return Attempt(angles, reached, distance, bounds)


def solve_points(arm: ArmGeometry, centre: np.ndarray, zero: np.ndarray, elbow: int, request: PositionRequest
                 ) -> PositionSolution:
    """A `reach.PositionRequest` on an arm of shoulder centre (3,) [m], joint positions at zero
    angles (n, 3) [m] and elbow joint `elbow`; a `reach.PositionSolution` (distance, reach: from
    the shoulder centre)."""
    return PositionSolution(*_solve_points_fields(tuple(arm), centre, zero, elbow, tuple(request)))


@kernel
def _solve_points_fields(arm, centre, zero, elbow, request):
    """`_solve_points` on and to plain tuples (see `compiled`: entry kernels)."""
    return _solve_points(ArmGeometry(*arm), centre, zero, elbow, PositionRequest(*request))[:]


@kernel
def _solve_points(arm, centre, zero, elbow, request):
    points, previous = request.points, request.previous
    count, n = previous.shape
    valid, points_finite, previous_finite = True, True, True
    angles, reached, distance, bounds = np.empty((count, n)), np.empty(count, np.bool_), np.empty(count), \
        np.empty((count, 2))
    for s in range(count):
        point_finite, start_finite = finite(points[s]), finite(previous[s])
        points_finite, previous_finite = points_finite and point_finite, previous_finite and start_finite
        if not (point_finite and start_finite):  # not solved: the caller words the error
            angles[s], reached[s], distance[s], bounds[s] = np.nan, False, 0.0, 0.0
            valid = False
            continue
        swivel = request.parameter[s] if request.parameter.shape[0] > 1 else request.parameter[0]
        sample = SphericalSample(arm, vec3(centre), zero, elbow, vec3(points[s]), request.from_previous,
                                 request.parameter_given, swivel, request.elbow, request.wrist)
        solved = _solve_sample(sample, previous[s])
        angles[s], reached[s], distance[s] = solved.angles, solved.reached, solved.distance
        bounds[s, 0], bounds[s, 1] = solved.bounds
        valid = valid and solved.reached and not outside_limits(solved.angles, arm.lower, arm.upper)
    return PositionSolution(angles, reached, distance, bounds, valid, points_finite, previous_finite)
