"""Closed-form position IK: shoulder and elbow angles that put the tool (or wrist centre) at a point.

Two arm layouts are solved; any other raises PlanningError (never a wrong answer):

- "spherical" (armctl-4, armctl-6): a 3-joint shoulder group whose axes meet at one point C,
  then a 1-joint elbow. The elbow angle follows from the distance |target - C|; the shoulder
  orientation points the arm at the target, with the swivel angle ψ of the elbow about the
  line C -> target as the free parameter, and is decomposed by the 3-joint IK. Joints after
  the elbow (a wrist) keep their `previous` angles; for a tool target the first of them is
  searched where the held wrist cannot reach the point.
- "planar" (openmanipulator-x): a 2-joint shoulder (waist yaw + pitch, the pitch joint on the
  yaw axis), then elbow pitch and wrist pitch parallel to the shoulder pitch, all links in
  one plane. Waist yaw turns the plane to the target; a planar two-link solution places the
  wrist; `tool_pitch` (the sum of the three pitch angles: the tool link's pitch) is the
  redundancy.

Frames: points in the world (base) frame [m]; angles [rad]. Batches: the target's leading
axes broadcast with `previous`'s; each sample is solved from its `previous` on its own.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from armctl.branch_choice import nearest, outside_limits
from armctl.chain import joint_position
from armctl.compiled import kernel
from armctl.errors import InputError, PlanningError, ShapeError, UnreachableError
from armctl.group_ik import solve_group
from armctl.reach import (GEOMETRY_TOLERANCE, ZOOM_ROUNDS, elbow_angles, evenly_spaced, miss, raise_unreachable,
                          searcher, within)
from armctl.scalar_ops import (across, add, angle_about, combine, cross, dot, from_frames, length, rotate_about,
                               row3, scale, sub, unit, vec3, wrap)

if TYPE_CHECKING:
    from armctl.kinematics import Arm

ELBOWS = ("up", "down")
TARGETS = ("tool", "wrist")
POSITION_GIMBAL_TOLERANCE = 1e-9  # [rad] hold the yaw only this close to lock, so the point is exact
SWIVEL_SEARCH = 36  # swivel angles tried when the default one passes a limit
PITCH_SEARCH = 72  # tool pitches tried when the default one cannot reach or passes a limit
WRIST_SEARCH = 24  # first-wrist-joint angles tried when the held wrist cannot reach (tool target)
FREE, UP_ONLY, DOWN_ONLY = 0, 1, 2  # elbow choice in the kernels: searched, "up", "down"
_SIDES = {None: FREE, "up": UP_ONLY, "down": DOWN_ONLY}


class Layout(NamedTuple):
    """What `position_layout` found: the kind and the fixed geometry it uses."""

    kind: str  # "spherical" | "planar"
    centre: np.ndarray  # (3,) [m] world: shoulder centre (spherical) or pitch joint (planar)
    elbow: int  # chain index of the elbow joint
    zero: np.ndarray  # (n, 3) [m] world joint positions at zero angles


def _meeting_point(points: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares point nearest lines (point, unit direction) and its largest distance to them."""
    projectors = np.eye(3) - directions[:, :, None] * directions[:, None, :]
    centre = np.linalg.lstsq(projectors.sum(0), np.einsum("kij,kj->i", projectors, points), rcond=None)[0]
    return centre, float(max(np.linalg.norm(p @ (centre - x)) for p, x in zip(projectors, points)))


@functools.lru_cache(maxsize=32)
def position_layout(arm: Arm) -> Layout:
    """The layout of `arm` that `ik_position` solves, or PlanningError saying why none fits."""
    groups = list(arm.groups.values())
    kinds = [g.kind for g in groups]
    zero = arm.fk(np.zeros(arm.n)).link_positions  # (n, 3): every frame parallel to the world
    if len(groups) >= 2 and kinds[:2] == ["S3", "S1"]:
        shoulder, elbow = groups[0], groups[1].joint_indices[0]
        centre, miss = _meeting_point(zero[shoulder.slice], shoulder.axes)
        if miss > GEOMETRY_TOLERANCE:
            raise PlanningError(f"arm {arm.name}: position IK needs the shoulder axes to meet at one "
                                f"point; they miss by {miss * 1000:.3g} mm")
        return Layout("spherical", centre, elbow, zero)
    if kinds == ["S2", "S1", "S1"] and arm.n == 4:
        yaw, pitch = arm.axes[0], arm.axes[1]
        parallel = all(np.linalg.norm(np.cross(pitch, arm.axes[i])) < GEOMETRY_TOLERANCE for i in (2, 3))
        planar = all(abs(v @ pitch) < GEOMETRY_TOLERANCE for v in (*arm.origins[2:], arm.tool))
        on_axis = np.linalg.norm(np.cross(arm.origins[1], yaw)) < GEOMETRY_TOLERANCE
        if abs(yaw @ pitch) < GEOMETRY_TOLERANCE and parallel and planar and on_axis:
            return Layout("planar", zero[1], 2, zero)
    raise PlanningError(
        f"arm {arm.name}: position IK solves a 3-joint spherical shoulder + 1-joint elbow, or a "
        f"waist yaw + three parallel pitch joints in one plane; this arm's groups are "
        f"{', '.join(f'{g.name} ({g.kind})' for g in groups)}")


# -- spherical shoulder + elbow ---------------------------------------------------------------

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
def _spherical_solve(context, psi):
    """Joint angles (n,) for swivel ψ [rad]: of both elbow branches the better one; and the
    context's reached flag and miss [m] (the swivel does not change the reach)."""
    axes, origins, tool, lower, upper, e, upper_arm, forearm, line, bends, previous, reached, short = context
    n = axes.shape[0]
    axis = row3(axes, e)
    up = _reference_up(line)
    world = _frame(line, combine(math.cos(psi), up, math.sin(psi), cross(line, up)))
    starts, q = np.empty((2, n)), np.empty((2, 1, 4))
    for b in range(2):
        theta = previous[e] + wrap(bends[b] - previous[e])
        link = add(upper_arm, rotate_about(axis, theta, forearm))
        link_line = unit(link)
        link_side = across(upper_arm, link_line)
        if length(link_side) < GEOMETRY_TOLERANCE:
            link_side = cross(link, axis)
        q[b, 0, 0], q[b, 0, 1], q[b, 0, 2], q[b, 0, 3] = from_frames(world, _frame(link_line, link_side))
        starts[b] = previous
        starts[b, e] = theta
    shoulder = solve_group(axes[:3], axes[0], q, starts, 0, lower, upper, POSITION_GIMBAL_TOLERANCE, False)[0]
    starts[:, :3] = shoulder[:, 0]
    both = np.empty(2, np.bool_)
    both[:] = True
    return starts[nearest(starts, previous, lower, upper, both)].copy(), reached, short


_search_swivel = searcher(_spherical_solve)


@kernel
def _spherical_attempt(axes, origins, tool, lower, upper, centre, zero, e, point, previous, given, swivel,
                       elbow, wrist_target, zoom_rounds):
    """Angles (n,), reached, distance and reach [m] with the wrist at `previous`; the swivel
    (and elbow side) searched where not given and the default fails."""
    line, upper_arm, forearm, bends, distance, bounds = _spherical_reach(axes, origins, tool, centre, zero, e,
                                                                         point, previous, wrist_target)
    reached = within(bounds, distance)
    psi = _default_swivel(axes, origins, tool, centre, e, line, previous, given, swivel, elbow)
    context = (axes, origins, tool, lower, upper, e, upper_arm, forearm, line, bends, previous, reached,
               miss(bounds, distance))
    angles = _spherical_solve(context, psi)[0]
    if not reached or (not math.isnan(swivel) and elbow != FREE):  # no swivel changes the reach
        return angles, reached, distance, bounds
    if math.isnan(swivel):
        values = evenly_spaced(psi, 2.0 * math.pi, SWIVEL_SEARCH)
    else:  # the swivel given, the elbow side free
        values = np.array([psi + math.pi])
    angles = _search_swivel(context, angles, reached, previous, lower, upper, values, zoom_rounds)[0]
    return angles, reached, distance, bounds


@kernel
def _wrist_solve(context, value):
    """`_spherical_attempt` (coarse) with the first wrist joint at `value` [rad]."""
    axes, origins, tool, lower, upper, centre, zero, e, point, previous, given, swivel, elbow = context
    start = previous.copy()
    start[e + 1] = value
    angles, hit, distance, bounds = _spherical_attempt(axes, origins, tool, lower, upper, centre, zero, e, point,
                                                       start, given, swivel, elbow, False, 0)
    return angles, hit, miss(bounds, distance)


@kernel
def _wrist_bound(context, value):
    """Every candidate with the first wrist joint at `value` (or a 2π copy) is at least this far from
    `previous`."""
    axes, origins, tool, lower, upper, centre, zero, e, point, previous, given, swivel, elbow = context
    return wrap(value - previous[e + 1]) ** 2


_search_wrist = searcher(_wrist_solve, _wrist_bound)


@kernel
def _spherical_all(axes, origins, tool, lower, upper, centre, zero, e, points, previous, given, swivels, elbow,
                   wrist_target):
    """Per sample: angles (S, n), reached (S,), distance (S,) and reach (S, 2) [m] to report; and
    whether every sample is reached within the limits. swivels: (S,) or (1,) for all [rad], NaN: free."""
    count, n = previous.shape
    ok = True
    wrist = e + 1
    angles, reached, distance, bounds = np.empty((count, n)), np.empty(count, np.bool_), np.empty(count), \
        np.empty((count, 2))
    for s in range(count):
        swivel = swivels[s] if swivels.shape[0] > 1 else swivels[0]
        solved, hit, far, reach = _spherical_attempt(axes, origins, tool, lower, upper, centre, zero, e, points[s],
                                                     previous[s], given, swivel, elbow, wrist_target, ZOOM_ROUNDS)
        if not wrist_target and wrist < n:  # the wrist may bend where the held one fails
            context = (axes, origins, tool, lower, upper, centre, zero, e, points[s], previous[s], given, swivel, elbow)
            grid = np.linspace(lower[wrist], upper[wrist], WRIST_SEARCH)  # evenly spaced: zoomable
            solved, hit = _search_wrist(context, solved, hit, previous[s], lower, upper, grid, ZOOM_ROUNDS)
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


# -- waist yaw + planar pitch chain ----------------------------------------------------------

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
def _planar_all(axes, origins, tool, lower, upper, zero, points, previous, given, elbow, wrist_target, pitch_given,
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


def _planar_annulus(arm: Arm, layout: Layout, points) -> tuple[np.ndarray, np.ndarray]:
    """Distance (...) from the pitch joint and the reach (..., 2) over every tool pitch [m]."""
    lengths = np.linalg.norm([arm.origins[2], arm.origins[3], arm.tool], axis=-1)
    outer = lengths.sum()
    inner = max(0.0, 2 * lengths.max() - outer)
    distance = np.linalg.norm(points - layout.centre, axis=-1)
    return distance, np.broadcast_to([inner, outer], distance.shape + (2,))


_NOT_GIVEN = np.full(1, np.nan)  # a free parameter left to the solver


def _free_parameter(name: str, value, shape: tuple[int, ...]) -> tuple[bool, np.ndarray]:
    """(given, values [rad] (S,) or (1,) for every sample) of an optional per-sample parameter."""
    if value is None:
        return False, _NOT_GIVEN
    value = np.asarray(value, dtype=float)
    if not np.isfinite(value).all():
        raise InputError(f"{name}: contains NaN or infinity")
    if value.ndim == 0:
        return True, value.reshape(1)
    try:
        return True, np.ascontiguousarray(np.broadcast_to(value, shape).reshape(-1))
    except ValueError:
        raise ShapeError(f"{name}: shape {value.shape} does not broadcast to the targets' {shape}") from None


def ik_position(arm: Arm, tool_position, previous=None, *, swivel=None, elbow: str | None = None,
                target: str = "tool", tool_pitch=None) -> np.ndarray:
    """Joint angles (..., n) [rad] putting the tool (`target="tool"`) or wrist centre at (..., 3) [m].

    swivel (spherical layout): ψ [rad] of the elbow about the line shoulder centre -> target,
    right-handed about that line, 0 = the elbow in the vertical plane above the line; default:
    the previous elbow's ψ when `previous` is given, else 0. elbow: "up" | "down" (ψ + π on the
    spherical layout; the side of the shoulder -> wrist line on the planar one); default None:
    "up" (planar with `previous`: the side nearer it). tool_pitch (planar layout, target
    "tool"): the tool link's pitch [rad] = the sum of the pitch angles; default: that of
    `previous`, else 0 (level). Parameters left at None are searched (swivel, tool pitch,
    elbow side; for a tool target also the first wrist joint), zooming in on narrow windows,
    where the default passes a limit or cannot reach, so points with a solution within the
    limits get one; the candidate nearest `previous` wins. UnreachableError (with `distance`
    [m]) outside the workspace shell; JointLimitError when no candidate is within the limits.
    """
    if elbow is not None and elbow not in ELBOWS:
        raise InputError(f"elbow must be one of {', '.join(ELBOWS)}, got {elbow!r}")
    if target not in TARGETS:
        raise InputError(f"target must be one of {', '.join(TARGETS)}, got {target!r}")
    points = np.asarray(tool_position, dtype=float)
    if points.ndim == 0 or points.shape[-1] != 3:
        raise ShapeError(f"tool_position: expected shape (..., 3), got shape {points.shape}")
    if not np.isfinite(points).all():
        raise InputError("tool_position: contains NaN or infinity")
    layout = position_layout(arm)
    if target == "wrist" and layout.elbow + 1 >= arm.n:
        raise PlanningError(f"arm {arm.name} has no joint after its elbow, so no wrist centre; "
                            "use target='tool'")
    given = previous is not None
    previous = arm._rest if previous is None else arm._angles(previous, "previous")
    shape = points.shape[:-1]
    if previous.shape[:-1] != shape:
        try:
            shape = np.broadcast_shapes(shape, previous.shape[:-1])
        except ValueError:
            raise ShapeError(f"previous: shape {previous.shape} does not broadcast with tool_position "
                             f"{points.shape}") from None
        points, previous = np.broadcast_to(points, shape + (3,)), np.broadcast_to(previous, shape + (arm.n,))
    flat_points = np.ascontiguousarray(points.reshape(-1, 3))
    flat_previous = np.ascontiguousarray(previous.reshape(-1, arm.n))
    side = _SIDES[elbow]
    fixed = (arm.axes, arm.origins, arm.tool, arm.lower, arm.upper)
    if layout.kind == "spherical":
        angles, reached, distance, reach, ok = _spherical_all(
            *fixed, layout.centre, layout.zero, layout.elbow, flat_points, flat_previous, given,
            _free_parameter("swivel", swivel, shape)[1], side, target == "wrist")
    else:
        pitch_given, pitches = _free_parameter("tool_pitch", tool_pitch, shape)
        angles, reached, distance, reach, ok = _planar_all(
            *fixed, layout.zero, flat_points, flat_previous, given, side, target == "wrist", pitch_given, pitches)
    angles = angles.reshape(shape + (arm.n,))
    if ok:  # every sample reached within the limits
        return angles
    reached, distance, reach = reached.reshape(shape), distance.reshape(shape), reach.reshape(shape + (2,))
    if layout.kind == "planar" and tool_pitch is None and target == "tool":  # every pitch tried: outside the shell?
        raise_unreachable(arm, points, *_planar_annulus(arm, layout, points))
        if not reached.all():
            where = np.argwhere(~reached)[0]
            raise UnreachableError(f"arm {arm.name}: point {np.round(points[tuple(where)], 6).tolist()} lies "
                                   f"on the edge of the workspace, no searched tool pitch reaches it; "
                                   "give tool_pitch", distance=0.0)
    elif not reached.all():
        raise_unreachable(arm, points, np.where(reached, reach[..., 0], distance), reach)
    arm.check_limits(angles)
    return angles
