"""Position IK of the "planar" layout (openmanipulator-x), compiled, one point at a time.

A 2-joint shoulder (waist yaw + pitch, the pitch joint on the yaw axis), then elbow pitch and
wrist pitch parallel to the shoulder pitch, all links in one plane. Waist yaw turns the plane
to the target; a planar two-link solution places the wrist; the tool pitch (the sum of the
three pitch angles: the tool link's pitch) is the redundancy. Once the waist heading is set,
the pitch chain is solved in the arm's plane with complex numbers (a turn about the pitch
axis is a product with e^{iθ}), so a tool pitch costs one sin/cos, one square root and a few
atan2. Entry: `solve_points`, called by `armctl.kinematics.position_ik.ik_position`; `annulus` for its
errors. Points world frame [m], angles [rad].
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from armctl.kinematics.branch_choice import candidate_cost, into_limits, outside_limits
from armctl.kinematics.chain import ArmGeometry
from armctl.kinematics.compiled import kernel
from armctl.kinematics.reach import (DOWN_ONLY, FREE, GEOMETRY_TOLERANCE, REFINE_ROUNDS, UP_ONLY, ZOOM_ROUNDS,
                                     PositionRequest, PositionSolution, SearchRounds, Trial, elbow_opening, elbow_reach, elbow_shape,
                                     evenly_spaced, miss, searcher, within)
from armctl.kinematics.scalar_ops import across, angle_about, cross, dot, finite, length, rotate_about, row3, sub, unit, vec3, wrap

if TYPE_CHECKING:
    from armctl.kinematics.arm import Arm

PITCH_SEARCH = 36  # tool pitches tried when the default one cannot reach or passes a limit (then refined)


@kernel
def _plane(axes):
    """The arm plane's basis: unit forward f (where waist heading 0 points the arm) and pitch × f.
    In the complex coordinates z = v·f + i v·(pitch × f) of an in-plane vector v, a turn θ about
    the pitch axis multiplies z by e^{iθ}."""
    yaw_axis, pitch_axis = row3(axes, 0), row3(axes, 1)
    forward = unit(cross(pitch_axis, yaw_axis))
    return forward, cross(pitch_axis, forward)


@kernel
def _in_plane(v, plane):
    """The complex coordinates of the vector v in the arm's plane (its part along the pitch axis dropped)."""
    return dot(v, plane[0]) + 1j * dot(v, plane[1])


@kernel
def _turn(angle):
    """e^{i angle}: a turn by `angle` [rad] about the pitch axis."""
    return math.cos(angle) + 1j * math.sin(angle)


@kernel
def _arg(z):
    return math.atan2(z.imag, z.real)


@kernel
def _is_up(elbow_at, line, up):
    """True where the elbow point (in-plane, from the pitch joint) lies on the `up` side of the unit
    line pitch joint -> wrist (where the line is vertical: on its clockwise side about the pitch axis)."""
    side = (line.conjugate() * elbow_at).imag
    height = side * ((1j * line).conjugate() * up).real
    if abs(height) < GEOMETRY_TOLERANCE:
        return side < 0.0
    return height > 0.0


@kernel
def _waist_yaw(axes, zero, point, previous):
    """The waist angle [rad] that turns the arm's plane to the point (`previous`'s where the point
    lies on the waist axis)."""
    yaw_axis, pitch_axis = row3(axes, 0), row3(axes, 1)
    level = across(sub(point, row3(zero, 0)), yaw_axis)
    if length(level) < GEOMETRY_TOLERANCE:
        return previous[0]
    return angle_about(yaw_axis, cross(pitch_axis, yaw_axis), level)


class Facing(NamedTuple):
    """One way the waist can turn for a point."""

    heading: float  # [rad] the waist angle
    point: complex  # [m] the point from the pitch joint, in the arm's plane


@kernel
def _facing(arm, zero, point, previous_heading, aim, plane):
    """Facing the heading `aim` [rad] (the target's, or reaching back over the top: + π): the waist
    heading [rad] unwrapped from `previous_heading`: a `Facing`."""
    heading = previous_heading + wrap(aim - previous_heading)
    local = rotate_about(row3(arm.axes, 0), -heading, sub(point, row3(zero, 0)))
    return Facing(heading, _in_plane(sub(local, row3(arm.origins, 1)), plane))


class PitchContext(NamedTuple):
    """What the solves of one point at any tool pitch share (in-plane vectors as complex numbers [m])."""

    lower: np.ndarray  # (4,) [rad] joint limits
    upper: np.ndarray  # (4,) [rad]
    previous: np.ndarray  # (4,) [rad] the start
    wrist: bool  # the target is the wrist joint (else the tool)
    sides: int  # the elbow side(s) searched: FREE, UP_ONLY or DOWN_ONLY
    upper_arm: complex  # pitch joint -> elbow joint
    forearm: complex  # elbow joint -> wrist joint
    tool: complex  # wrist joint -> tool
    up: complex  # the waist axis
    shape: tuple  # the elbow's (phi [rad], rho, fixed [m²]) of `reach.elbow_shape`
    reach: tuple  # the (nearest, farthest) distance [m] the elbow reaches
    facing: tuple  # the `Facing` toward the target, and reaching back over the top
    yaw_floor: float  # [rad²] the least squared waist move either heading needs


@kernel
def _planar_context(arm, zero, point, previous, wrist, sides):
    """The `PitchContext` of a point (3,) [m] from previous (4,) [rad] on an arm (`chain.ArmGeometry`)
    of joint positions at zero angles (4, 3) [m]."""
    axes, origins = arm.axes, arm.origins
    plane = _plane(axes)
    yaw = _waist_yaw(axes, zero, point, previous)
    facing = (_facing(arm, zero, point, previous[0], yaw, plane),
              _facing(arm, zero, point, previous[0], yaw + math.pi, plane))
    shape = elbow_shape(row3(origins, 2), row3(origins, 3), row3(axes, 1))
    yaw_floor = min((facing[0].heading - previous[0]) ** 2, (facing[1].heading - previous[0]) ** 2)
    return PitchContext(arm.lower, arm.upper, previous, wrist, sides, _in_plane(row3(origins, 2), plane),
                        _in_plane(row3(origins, 3), plane), _in_plane(vec3(arm.tool), plane),
                        _in_plane(row3(axes, 0), plane), shape, elbow_reach(shape), facing, yaw_floor)


@kernel
def _wrist_at(context, tool_pitch, turn):
    """The wrist joint from the pitch joint in the plane (complex) [m] for a tool pitch [rad], facing
    (turn 0) or reaching back (1)."""
    target = context.facing[turn].point
    return target if context.wrist else target - _turn(tool_pitch) * context.tool


@kernel
def _pitch_candidates(context, tool_pitch, sides):
    """The `Trial` of a tool pitch [rad] (angles (4,)): of the candidates facing the target and
    reaching back over the top, with the elbow on `sides`, the nearest within the limits."""
    lower, upper, previous, shape = context.lower, context.upper, context.previous, context.shape
    best, best_cost, shortest = (0.0, 0.0, 0.0, 0.0), np.inf, np.inf
    for turn in range(2):
        heading = context.facing[turn].heading
        wrist = _wrist_at(context, tool_pitch, turn)
        distance = abs(wrist)
        shortest = min(shortest, miss(context.reach, distance))
        if not within(context.reach, distance):  # out of reach this way: only its miss counts
            continue
        cosine, sine = elbow_opening(shape, distance)
        first_up = True
        for branch in range(2):  # elbow angle phi ± opening: on opposite sides of the pitch joint -> wrist line
            bend_turn = _turn(shape[0]) * (cosine + 1j * (sine if branch == 0 else -sine))
            aim = wrist * (context.upper_arm + bend_turn * context.forearm).conjugate()  # its argument: the lift
            if branch == 0:
                first_up = _is_up(aim / abs(aim) * context.upper_arm, wrist / distance, context.up)
            is_up = first_up == (branch == 0)
            if (sides == UP_ONLY and not is_up) or (sides == DOWN_ONLY and is_up):
                continue
            lift = previous[1] + wrap(_arg(aim) - previous[1])
            bend = previous[2] + wrap(_arg(bend_turn) - previous[2])
            hand = previous[3] if context.wrist else previous[3] + wrap(tool_pitch - lift - bend - previous[3])
            candidate = (into_limits(heading, lower[0], upper[0]), into_limits(lift, lower[1], upper[1]),
                         into_limits(bend, lower[2], upper[2]), into_limits(hand, lower[3], upper[3]))
            cost = candidate_cost(candidate, previous, lower, upper)
            if cost < best_cost:
                best, best_cost = candidate, cost
    if best_cost == np.inf:  # neither way reaches
        return Trial(previous.copy(), False, shortest)
    angles = np.empty(4)
    angles[0], angles[1], angles[2], angles[3] = best
    return Trial(angles, True, shortest)


@kernel
def _planar_solve(context, tool_pitch):
    """The search's solve: `_pitch_candidates` with the elbow on the context's sides."""
    return _pitch_candidates(context, tool_pitch, context.sides)


@kernel
def _pitch_bound(context, tool_pitch):
    """Every candidate for a tool pitch is at least this far from `previous`: the least waist move
    squared, plus, as its three pitch angles add up to the tool pitch (+ 2πk), by Cauchy–Schwarz
    (wrapped Δ sum)² / 3."""
    if context.wrist:  # the hand is held: the tool pitch plays no part
        return context.yaw_floor
    previous = context.previous
    return context.yaw_floor + wrap(tool_pitch - previous[1] - previous[2] - previous[3]) ** 2 / 3.0


_search_pitch = searcher(_planar_solve, _pitch_bound)


@kernel
def _facing_reach(context, tool_pitch):
    """Facing the target with a tool pitch [rad]: the wrist's distance from the pitch joint and the
    (nearest, farthest) the elbow reaches [m], for an error."""
    return abs(_wrist_at(context, tool_pitch, 0)), context.reach


def solve_points(arm: ArmGeometry, zero: np.ndarray, request: PositionRequest) -> PositionSolution:
    """A `reach.PositionRequest` on an arm of joint positions at zero angles (4, 3) [m]; a
    `reach.PositionSolution` (distance and reach: of the facing solution, from the pitch joint,
    for the samples not valid; 0 for the others)."""
    return PositionSolution(*_solve_points_fields(tuple(arm), zero, tuple(request)))


@kernel
def _solve_points_fields(arm, zero, request):
    """`_solve_points` on and to plain tuples (see `compiled`: entry kernels)."""
    return _solve_points(ArmGeometry(*arm), zero, PositionRequest(*request))[:]


@kernel
def _solve_points(arm, zero, request):
    points, previous = request.points, request.previous
    lower, upper, elbow = arm.lower, arm.upper, request.elbow
    count = previous.shape[0]
    valid, points_finite, previous_finite = True, True, True
    angles, reached, distance, bounds = np.empty((count, 4)), np.empty(count, np.bool_), np.empty(count), \
        np.empty((count, 2))
    searched = not request.parameter_given and not request.wrist
    first_sides = FREE if elbow == FREE and request.from_previous else (DOWN_ONLY if elbow == DOWN_ONLY else UP_ONLY)
    for s in range(count):
        point_finite, start_finite = finite(points[s]), finite(previous[s])
        points_finite, previous_finite = points_finite and point_finite, previous_finite and start_finite
        if not (point_finite and start_finite):  # not solved: the caller words the error
            angles[s], reached[s], distance[s], bounds[s] = np.nan, False, 0.0, 0.0
            valid = False
            continue
        before = previous[s]
        if request.parameter_given:
            pitch = request.parameter[s] if request.parameter.shape[0] > 1 else request.parameter[0]
        else:  # the default: that of `previous`, else level
            pitch = before[1] + before[2] + before[3] if request.from_previous else 0.0
        context = _planar_context(arm, zero, vec3(points[s]), before, request.wrist, elbow)
        solved = _pitch_candidates(context, pitch, first_sides)
        if searched or elbow == FREE:  # then with the elbow side(s) asked for
            values = evenly_spaced(pitch - math.pi, 2.0 * math.pi, PITCH_SEARCH) if searched else np.full(1, pitch)
            solved = _search_pitch(context, solved, before, lower, upper, values,
                                   SearchRounds(ZOOM_ROUNDS, REFINE_ROUNDS))
        angles[s], reached[s] = solved.angles, solved.reached
        if solved.reached and not outside_limits(solved.angles, lower, upper):
            distance[s], bounds[s, 0], bounds[s, 1] = 0.0, 0.0, 0.0  # nothing to report
        else:  # the facing solution's reach, to report
            valid = False
            distance[s], (bounds[s, 0], bounds[s, 1]) = _facing_reach(context, pitch)
    return PositionSolution(angles, reached, distance, bounds, valid, points_finite, previous_finite)


def annulus(arm: Arm, centre: np.ndarray, points) -> tuple[np.ndarray, np.ndarray]:
    """Distance (...) from the pitch joint and the reach (..., 2) over every tool pitch [m]."""
    lengths = np.linalg.norm([arm.origins[2], arm.origins[3], arm.tool], axis=-1)
    outer = lengths.sum()
    inner = max(0.0, 2 * lengths.max() - outer)
    distance = np.linalg.norm(points - centre, axis=-1)
    return distance, np.broadcast_to([inner, outer], distance.shape + (2,))
