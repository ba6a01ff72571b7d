"""Closed-form position IK: shoulder and elbow angles that put the tool (or wrist centre) at a point.

Two arm layouts are solved (`armctl.kinematics.spherical_ik`, `armctl.kinematics.planar_ik`: the compiled kernels);
any other raises PlanningError (never a wrong answer):

- "spherical" (armctl-4, armctl-6): a 3-joint shoulder group whose axes meet at one point C,
  then a 1-joint elbow. The elbow angle follows from the distance |target - C|; the shoulder
  orientation points the arm at the target, with the swivel angle ψ of the elbow about the
  line C -> target as the free parameter, and is decomposed by the 3-joint IK. Joints after
  the elbow (a wrist) keep their `previous` angles; for a tool target the first of them is
  searched where the held wrist cannot reach the point or no swivel puts it within the limits.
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
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from armctl.kinematics import planar_ik, spherical_ik
from armctl.errors import InputError, PlanningError, ShapeError, UnreachableError
from armctl.kinematics.reach import DOWN_ONLY, FREE, GEOMETRY_TOLERANCE, UP_ONLY, PositionRequest, raise_unreachable

if TYPE_CHECKING:
    from armctl.kinematics.arm import Arm

ELBOWS = ("up", "down")
TARGETS = ("tool", "wrist")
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
    layout = position_layout(arm)
    if target == "wrist" and layout.elbow + 1 >= arm.n:
        raise PlanningError(f"arm {arm.name} has no joint after its elbow, so no wrist centre; "
                            "use target='tool'")
    given = previous is not None
    previous = arm._rest if previous is None else arm._angles(previous, "previous", finite=False)  # finite: below
    shape = points.shape[:-1]
    if previous.shape[:-1] != shape:
        try:
            shape = np.broadcast_shapes(shape, previous.shape[:-1])
        except ValueError:
            raise ShapeError(f"previous: shape {previous.shape} does not broadcast with tool_position "
                             f"{points.shape}") from None
        points, previous = np.broadcast_to(points, shape + (3,)), np.broadcast_to(previous, shape + (arm.n,))
    spherical = layout.kind == "spherical"
    parameter_given, parameter = (_free_parameter("swivel", swivel, shape) if spherical
                                  else _free_parameter("tool_pitch", tool_pitch, shape))
    request = PositionRequest(np.ascontiguousarray(points.reshape(-1, 3)),
                              np.ascontiguousarray(previous.reshape(-1, arm.n)), given, parameter_given, parameter,
                              _SIDES[elbow], target == "wrist")
    if spherical:
        solution = spherical_ik.solve_points(arm._geometry, layout.centre, layout.zero, layout.elbow, request)
    else:
        solution = planar_ik.solve_points(arm._geometry, layout.zero, request)
    angles = solution.angles.reshape(shape + (arm.n,))
    if solution.valid:  # every sample reached within the limits
        return angles
    if not solution.points_finite:
        raise InputError("tool_position: contains NaN or infinity")
    if not solution.previous_finite:
        arm._angles(previous, "previous")  # raises, as for any angles not finite
    reached, distance = solution.reached.reshape(shape), solution.distance.reshape(shape)
    reach = solution.reach.reshape(shape + (2,))
    if layout.kind == "planar" and tool_pitch is None and target == "tool":  # every pitch tried: outside the shell?
        raise_unreachable(arm, points, *planar_ik.annulus(arm, layout.centre, points))
        if not reached.all():
            where = np.argwhere(~reached)[0]
            raise UnreachableError(f"arm {arm.name}: point {np.round(points[tuple(where)], 6).tolist()} lies "
                                   f"on the edge of the workspace, no searched tool pitch reaches it; "
                                   "give tool_pitch", distance=0.0)
    elif not reached.all():
        raise_unreachable(arm, points, np.where(reached, reach[..., 0], distance), reach)
    arm.check_limits(angles)
    return angles
