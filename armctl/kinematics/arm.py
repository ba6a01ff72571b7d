"""The arm model: forward kinematics and joint-group orientation <-> joint angles.

Frames: the base frame is the world frame (z up). Joint i sits at ``origin`` in its parent
link's frame and turns its child link i about ``axis`` (parent frame); at zero angles every
link frame is parallel to the base frame, so the world orientation of link i is the product
of the joint rotations up to i. A group's orientation is the rotation its joints produce:
in the "local" frame (default) relative to the group's parent link, q(a1, θ1)·…·q(ak, θk);
in the "world" frame the parent link's world orientation times that.

Which groups are solved how (see `armctl.kinematics.group_ik`): 3 joints (S3) reach every orientation
(Davenport angles, a1 ⊥ a2 and a2 ⊥ a3); 2 joints (S2) point their link (`Group.pointing`)
and report the roll they cannot make as a residual (or take just a direction); 1 joint (S1)
takes the twist about its axis and reports the swing. Branches and 2π unwrapping along a
path: `armctl.kinematics.branch_choice`. FK: `armctl.kinematics.chain`. Position IK: `ik_position`
(`armctl.kinematics.position_ik`). The numeric work runs in compiled kernels (`armctl.kinematics.compiled`); this
module checks inputs and shapes.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from armctl import rotation
from armctl.kinematics.chain import ArmGeometry, chain_rotation, poses
from armctl.config.arm import ArmSpec, JointSpec
from armctl.config import find_arm, load_arm
from armctl.config.waypoints import FRAMES
from armctl.errors import InputError, JointLimitError, PlanningError, QuaternionError, ShapeError
from armctl.kinematics.group_ik import (DIRECTION, ORIENTATION, GroupTable, OrientationRequest,
                                        check_davenport_axes, check_pointing, default_pointing, solve_arm)

log = logging.getLogger(__name__)

KINDS = {3: "S3", 2: "S2", 1: "S1"}
GIMBAL_TOLERANCE = 1e-3  # [rad] distance from a singularity at which a group's first angle is held
LIMIT_ROUNDOFF = 1e-9  # [rad] an IK angle this little past a joint limit is on it (round-off)


@dataclass(frozen=True)
class Group:
    """A joint group: its joints (chain indices), kind and axes in its parent link's frame."""

    name: str
    joint_indices: tuple[int, ...]  # contiguous, chain order
    kind: str  # "S3" (3 joints) | "S2" (2) | "S1" (1)
    axes: np.ndarray  # (k, 3) unit joint axes in the parent link frame at zero angles
    pointing: np.ndarray | None = field(default=None)  # (3,) S2 only: unit link direction it points

    def __post_init__(self):
        k = len(self.joint_indices)
        if k not in KINDS or self.kind != KINDS[k]:
            raise ValueError(f"group {self.name}: {k} joints need kind {KINDS.get(k, 'none')}, got {self.kind!r}")
        if list(self.joint_indices) != list(range(self.joint_indices[0], self.joint_indices[0] + k)):
            raise ValueError(f"group {self.name}: joints {self.joint_indices} are not contiguous")
        axes = np.array(self.axes, dtype=float)
        if axes.shape != (k, 3) or not np.allclose(np.linalg.norm(axes, axis=1), 1.0):
            raise ValueError(f"group {self.name}: expected {k} unit axes, got {axes.tolist()}")
        axes.setflags(write=False)
        object.__setattr__(self, "axes", axes)
        if (self.pointing is None) != (self.kind != "S2"):
            raise ValueError(f"group {self.name}: a pointing direction is given exactly for S2 groups")
        if self.pointing is not None:
            pointing = np.array(self.pointing, dtype=float)
            if pointing.shape != (3,) or not math.isclose(np.linalg.norm(pointing), 1.0):
                raise ValueError(f"group {self.name}: pointing must be a unit 3-vector, got {pointing.tolist()}")
            pointing.setflags(write=False)
            object.__setattr__(self, "pointing", pointing)

    @property
    def parent(self) -> int:
        """Chain index of the joint whose link is the group's parent; -1 for the base."""
        return self.joint_indices[0] - 1

    @property
    def slice(self) -> slice:
        return slice(self.joint_indices[0], self.joint_indices[-1] + 1)


class Pose(NamedTuple):
    """World poses from `Arm.fk`."""

    link_positions: np.ndarray  # (..., n, 3) [m] world position of each joint's frame origin
    link_orientations: np.ndarray  # (..., n, 4) world orientation of each joint's child link
    tool_position: np.ndarray  # (..., 3) [m]
    tool_orientation: np.ndarray  # (..., 4)


class IKSolution(NamedTuple):
    """Result of `Arm.ik`."""

    angles: np.ndarray  # (..., n) [rad], every joint
    residual: dict[str, np.ndarray]  # group -> (...) [rad] angle between asked and reached orientation
    #                                  (0 for S3 groups except where `singular` held the first angle)
    singular: dict[str, np.ndarray]  # group -> (...) bool, the first angle was held at a singularity


def _groups(spec: ArmSpec) -> dict[str, Group]:
    groups, start = {}, 0
    for name, joints in spec.groups.items():
        indices = tuple(range(start, start + len(joints)))
        axes = np.array([j.axis for j in joints])
        pointing = None
        if len(joints) == 2:
            after = indices[-1] + 1
            link = spec.joints[after].origin if after < len(spec.joints) else spec.tool
            pointing = default_pointing(axes, np.asarray(link, dtype=float))
        groups[name] = Group(name, indices, KINDS[len(joints)], axes, pointing)
        start += len(joints)
    return groups


def _solver_problem(group: Group) -> str:
    """Why the orientation IK cannot solve `group`, or "" when it can."""
    try:
        if group.kind == "S3":
            check_davenport_axes(group.name, group.axes)
        elif group.kind == "S2":
            check_pointing(group.name, group.axes, group.pointing)
    except PlanningError as e:
        return str(e)
    return ""


def _degrees(angle: float) -> str:
    return f"{math.degrees(angle):.1f}°"


class Arm:
    """A kinematic arm built from an `ArmSpec`: FK, group orientations, IK, limits, servo mapping."""

    def __init__(self, spec: ArmSpec):
        if not isinstance(spec, ArmSpec):
            raise TypeError(f"Arm needs an ArmSpec, got {type(spec).__name__}")
        self.spec = spec
        self.name = spec.name
        self.joints: tuple[JointSpec, ...] = spec.joints
        self.joint_names: tuple[str, ...] = spec.joint_names
        self.n = len(spec.joints)
        self.groups: dict[str, Group] = _groups(spec)
        self.axes = np.array([j.axis for j in spec.joints])  # (n, 3)
        self.origins = np.array([j.origin for j in spec.joints])  # (n, 3) [m] in the parent link frame
        self.tool = np.array(spec.tool, dtype=float)  # (3,) [m] in the last link frame
        self.lower, self.upper = spec.limits[:, 0].copy(), spec.limits[:, 1].copy()
        self.max_velocity = spec.max_velocities
        self.max_acceleration = spec.max_accelerations
        self.servo_ids = np.array(spec.servo_ids)
        self.servo_offsets = np.array([j.servo.offset for j in spec.joints])  # [rad]
        self.servo_directions = np.array([j.servo.direction for j in spec.joints])
        self._problems = {name: _solver_problem(group) for name, group in self.groups.items()}
        self._rest = np.zeros(self.n)  # the default `previous` (never written: copied into results)
        # what the IK kernels take of the arm
        self._geometry = ArmGeometry(self.axes, self.origins, self.tool, self.lower, self.upper)
        self._group_table = GroupTable(
            np.array([g.joint_indices[0] for g in self.groups.values()], np.int64),
            np.array([len(g.joint_indices) for g in self.groups.values()], np.int64),
            np.array([g.pointing if g.pointing is not None else g.axes[0] for g in self.groups.values()]))

    @classmethod
    def from_config(cls, spec_or_path: ArmSpec | str | Path) -> Arm:
        """An Arm from an ArmSpec, an arm file path, or a preset name ("armctl-4")."""
        if isinstance(spec_or_path, ArmSpec):
            return cls(spec_or_path)
        return cls(load_arm(find_arm(spec_or_path)))

    def __repr__(self) -> str:
        groups = ", ".join(f"{g.name}: {g.kind}" for g in self.groups.values())
        return f"Arm({self.name!r}, {self.n} joints, groups {{{groups}}})"

    # -- forward kinematics ---------------------------------------------------------------

    def _angles(self, angles, what: str = "angles", finite: bool = True) -> np.ndarray:
        """angles as a float array (..., n), or ShapeError; InputError where not finite (if `finite`)."""
        angles = np.asarray(angles, dtype=float)
        if angles.ndim == 0 or angles.shape[-1] != self.n:
            raise ShapeError(f"{what}: expected shape (..., {self.n}) for arm {self.name} "
                             f"({', '.join(self.joint_names)}), got shape {angles.shape}")
        if finite and not np.isfinite(angles).all():
            raise InputError(f"{what}: contains NaN or infinity")
        return angles

    def fk(self, angles) -> Pose:
        """World pose of every link and of the tool for joint angles (..., n) [rad]."""
        angles = self._angles(angles)
        links, positions = poses(self.axes, self.origins, self.tool, angles)
        return Pose(positions[..., :-1, :], links, positions[..., -1, :], links[..., -1, :].copy())

    def link_orientation(self, angles: np.ndarray, index: int) -> np.ndarray:
        """(..., 4) world orientation of link `index` (-1: the base) for angles (..., n) [rad]."""
        if index < 0:
            return np.broadcast_to(rotation.IDENTITY, angles.shape[:-1] + (4,))
        return chain_rotation(self.axes[:index + 1], angles[..., :index + 1])

    def group_orientations(self, angles, frame: str = "local") -> dict[str, np.ndarray]:
        """{group: (..., 4)} rotation each group's joints produce, in its parent link's frame
        ("local") or the world frame ("world"), for angles (..., n) [rad]."""
        angles = self._angles(angles)
        _check_frame(frame)
        out = {}
        for name, group in self.groups.items():
            local = chain_rotation(group.axes, angles[..., group.slice])
            out[name] = local if frame == "local" else rotation.qmul(
                self.link_orientation(angles, group.parent), local)
        return out

    # -- inverse kinematics of orientations ---------------------------------------------

    def ik(self, orientations: Mapping[str, np.ndarray], previous=None, *, frame: str = "local",
           check_limits: bool = True, sequence: bool = True,
           gimbal_tolerance: float = GIMBAL_TOLERANCE) -> IKSolution:
        """Joint angles that give each group its orientation.

        orientations: {group: (..., 4)}, one leading shape S; groups not given keep `previous`.
        An S2 group may get its pointing direction instead, (..., 3) in the same frame: both
        branches point it, continuity picks one, residual = asked vs reached direction. Given
        an orientation, a lone S2 sample takes the branch nearest it (residual: the roll it
        cannot make); along a path continuity picks, so the joints never jump by a half turn.
        previous: (..., n) [rad] (default zeros). With `sequence` (default) the last axis of S
        is a path: sample k continues from sample k-1, `previous` (S[:-1] + (n,), broadcast) is
        the configuration before sample 0; else each sample starts from `previous` (S + (n,)).
        One sample takes the branch within limits nearest `previous`, a path the one starting
        nearest; both 2π-unwrapped. Within `gimbal_tolerance` [rad] of a singularity the first
        angle is held (`singular`). JointLimitError (check_limits) names joint, angle, limit.
        """
        _check_frame(frame)
        shape, targets = self._orientations(orientations)
        rows_shape = shape[:-1] if sequence and shape else shape
        steps = shape[-1] if sequence and shape else 1
        previous = self._rest if previous is None else self._angles(previous, "previous", finite=False)  # kernel
        if previous.shape[:-1] != rows_shape:
            try:
                previous = np.broadcast_to(previous, rows_shape + (self.n,))
            except ValueError:
                raise ShapeError(f"previous: shape {previous.shape} does not broadcast to "
                                 f"{rows_shape + (self.n,)} for orientations of shape {shape + (4,)}") from None
        rows = math.prod(rows_shape)
        packed = np.empty((len(self.groups), rows, steps, 4))
        kinds = np.zeros(len(self.groups), np.int64)  # NOT_GIVEN, unless given below
        for g, name in enumerate(self.groups):
            if name in targets:
                target = targets[name]
                packed[g, ..., :target.shape[-1]] = target.reshape(rows, steps, target.shape[-1])
                kinds[g] = DIRECTION if target.shape[-1] == 3 else ORIENTATION
        solution = solve_arm(self._geometry, self._group_table, OrientationRequest(
            kinds, packed, np.ascontiguousarray(previous.reshape(rows, self.n)), frame == "world", gimbal_tolerance))
        if not solution.previous_finite:
            self._angles(previous, "previous")  # raises
        if solution.unusable >= 0:
            name = list(self.groups)[solution.unusable]
            self._target(name, targets[name])  # raises, naming what is wrong with it
            raise QuaternionError(f"{name}: a target is zero or not finite")
        given = [(g, name) for g, name in enumerate(self.groups) if name in targets]
        for g, name in given:
            if solution.held[g]:
                log.debug("group %s: %d sample(s) within %g rad of a singularity, first angle held",
                          name, solution.held[g], gimbal_tolerance)
        angles = solution.angles.reshape(shape + (self.n,))
        if not solution.within:
            angles = self._onto_limits(angles)
        if check_limits and not (solution.within and len(given) == len(self.groups)):  # else the solver checked
            self.check_limits(angles)
        residual, singular = solution.residual.reshape((-1,) + shape), solution.singular.reshape((-1,) + shape)
        return IKSolution(angles, {name: residual[g] for g, name in given}, {name: singular[g] for g, name in given})

    def _orientations(self, orientations) -> tuple[tuple[int, ...], dict[str, np.ndarray]]:
        """(leading shape, {group: targets}): quaternions (..., 4), for S2 groups also directions
        (..., 3), as given (the solver normalises them and reports unusable ones)."""
        if not isinstance(orientations, Mapping):
            raise InputError(f"orientations: expected a mapping {{group: quaternions}}, "
                             f"got {type(orientations).__name__}")
        unknown = [name for name in orientations if name not in self.groups]
        if unknown:
            raise PlanningError(f"arm {self.name} has no group {unknown[0]!r}; it has: "
                                f"{', '.join(self.groups)}")
        targets = {}
        for name, target in orientations.items():
            if self._problems[name]:
                raise PlanningError(self._problems[name])
            target = np.asarray(target, dtype=float)
            direction = self.groups[name].kind == "S2" and target.ndim and target.shape[-1] == 3
            targets[name] = target if direction or (target.ndim and target.shape[-1] == 4) else \
                self._target(name, target)  # raises: not a quaternion's shape
        shapes = {name: q.shape[:-1] for name, q in targets.items()}
        if len(set(shapes.values())) > 1:
            listed = ", ".join(f"{name} {s + (4,)}" for name, s in shapes.items())
            raise ShapeError(f"orientations: every group needs the same shape, got {listed}")
        return (next(iter(shapes.values())) if shapes else ()), targets

    def _target(self, name: str, target) -> np.ndarray:
        """A group's target checked in numpy, for its error: unit quaternions (..., 4), or for an S2
        group unit directions (..., 3)."""
        target = np.asarray(target, dtype=float)
        if self.groups[name].kind == "S2" and target.ndim and target.shape[-1] == 3:
            if not np.isfinite(target).all():
                raise InputError(f"{name}: direction contains NaN or infinity")
            length = np.linalg.norm(target, axis=-1, keepdims=True)
            if (length == 0).any():
                raise InputError(f"{name}: a zero vector is not a direction")
            return target / length
        return rotation.normalize(target)

    def _onto_limits(self, angles: np.ndarray) -> np.ndarray:
        """Angles less than LIMIT_ROUNDOFF past a limit put on it: the round-off of a target written
        exactly at the limit (euler [150, ...] for a ±150° joint came back 4e-16 rad past it)."""
        over = (angles > self.upper) & (angles <= self.upper + LIMIT_ROUNDOFF)
        under = (angles < self.lower) & (angles >= self.lower - LIMIT_ROUNDOFF)
        if not (over.any() or under.any()):
            return angles
        return np.where(over, self.upper, np.where(under, self.lower, angles))

    def check_limits(self, angles) -> None:
        """JointLimitError for the first joint angle (..., n) [rad] outside its limits."""
        angles = np.asarray(angles, dtype=float)
        outside = (angles < self.lower) | (angles > self.upper)
        if not outside.any():
            return
        where = np.unravel_index(np.argmax(outside), outside.shape)
        joint, angle = where[-1], float(angles[where])
        at = f" (sample {where[:-1] if len(where) > 2 else where[0]})" if len(where) > 1 else ""
        limit = (float(self.lower[joint]), float(self.upper[joint]))
        raise JointLimitError(
            f"joint {self.joint_names[joint]}: {_degrees(angle)} is outside its limits "
            f"[{_degrees(limit[0])}, {_degrees(limit[1])}]{at}",
            joint=self.joint_names[joint], angle=angle, limit=limit)

    # -- inverse kinematics of the tool position -----------------------------------------

    def ik_position(self, tool_position, previous=None, *, swivel=None, elbow: str | None = None,
                    target: str = "tool", tool_pitch=None) -> np.ndarray:
        """Joint angles (..., n) [rad] that put the tool (or the wrist centre) at (..., 3) [m].

        See `armctl.kinematics.position_ik.ik_position` for the arms it solves and the parameters.
        """
        from armctl.kinematics.position_ik import ik_position

        return ik_position(self, tool_position, previous, swivel=swivel, elbow=elbow, target=target,
                           tool_pitch=tool_pitch)


def _check_frame(frame: str) -> None:
    if frame not in FRAMES:
        raise InputError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}")
