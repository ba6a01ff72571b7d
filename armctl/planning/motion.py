"""A planned motion: its keyframes (`Keyframe`), each group's path through them and the joint
angles the planner checked (`Plan`), and the per-segment bookkeeping the planner's steps share.

Times [s] from the start of the motion; angles [rad] in the arm's chain order; quaternions
(w, x, y, z), each group's in its local frame.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from armctl import rotation
from armctl.config.waypoints import Waypoint
from armctl.errors import PlanningError
from armctl.kinematics.arm import Arm
from armctl.trajectory.angle_path import AnglePath
from armctl.trajectory.paths import DirectionPath, OrientationPath


@dataclass(frozen=True)
class Keyframe:
    """A waypoint as planned: when it is reached and the joint angles there."""

    name: str
    time: float  # [s] arrival
    angles: np.ndarray  # (n,) [rad]
    timed_by: str  # "file" (time/duration given) | "limits" (from velocity limits) | "hold" | "start"
    easing: str = "minimum-jerk"  # time scaling of the segment that arrives here
    waypoint: Waypoint | None = None

    @property
    def label(self) -> str:
        return self.waypoint.label if self.waypoint is not None else self.name


@dataclass
class Plan:
    """A planned motion: `duration`, `sample(t)` as a Trajectory, plus the keyframes."""

    arm: Arm
    keyframes: list[Keyframe]
    paths: dict[str, OrientationPath | DirectionPath | AnglePath]
    interpolation: str
    check_times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [s]
    check_angles: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (m, n) [rad]
    # keyframes whose arriving segment is interpolated in joint space (a `joints:` pin on another branch)
    joint_space: frozenset[int] = frozenset()

    @property
    def duration(self) -> float:
        return self.keyframes[-1].time

    def sample(self, t, *, clamp: bool = False) -> dict[str, np.ndarray]:
        """{group: (..., 4) quaternion} at times t [s], each in its group's local frame."""
        t = np.asarray(t, dtype=float)
        if not clamp and (np.any(t < 0) or np.any(t > self.duration)):
            raise PlanningError(f"time outside the plan's range [0, {self.duration:g}] s")
        t = np.clip(t, 0.0, self.duration)
        out = {name: self._group_quaternion(name, t) for name in self.paths}
        if self.joint_space:
            in_joint_space = np.isin(arriving(self._times, t), list(self.joint_space))
            if np.any(in_joint_space):
                moved = self.arm.group_orientations(self._joint_space_angles(t[in_joint_space]))
                for name, q in out.items():
                    q[in_joint_space] = moved[name]
        return out

    def joint_angles(self, t) -> np.ndarray:
        """(m, n) joint angles [rad] at sorted times t (m,) [s], clamped to [0, duration].

        Each segment is solved as a path (IK continuity sample to sample) starting from the
        joint angles of the keyframe it leaves, so a branch can never carry over from one
        segment to the next.
        """
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        if t.ndim != 1 or np.any(np.diff(t) < 0):
            raise PlanningError("joint_angles: expected times sorted in increasing order, shape (m,)")
        angles = np.empty((len(t), len(self.arm.joints)))
        targets = self._ik_targets(t)  # every segment's at once: the paths are evaluated in one call each
        by_length: dict[int, list[tuple[int, slice]]] = {}  # segments of as many rows: one batch of paths
        for k, rows in segment_rows(self._times, t):
            if rows.start == rows.stop:
                continue
            if k in self.joint_space:
                angles[rows] = self._joint_space_angles(t[rows])
            else:
                by_length.setdefault(rows.stop - rows.start, []).append((k, rows))
        for segments in by_length.values():
            index = np.stack([np.arange(rows.start, rows.stop) for _, rows in segments])  # (segments, rows)
            start = np.stack([self.keyframes[k - 1].angles for k, _ in segments])
            angles[index] = self.arm.ik({name: target[index] for name, target in targets.items()},
                                        previous=start, check_limits=False).angles
        return angles

    @cached_property
    def _times(self) -> np.ndarray:
        return np.array([k.time for k in self.keyframes])

    @cached_property
    def _joint_paths(self) -> list[AnglePath]:
        """Each joint's angle through the keyframes, for the segments in `joint_space`."""
        angles = np.stack([k.angles for k in self.keyframes])
        easings = [k.easing for k in self.keyframes[1:]]
        return [AnglePath(self._times, angles[:, j], interpolation=self.interpolation, easing=easings)
                for j in range(self.arm.n)]

    def _joint_space_angles(self, t: np.ndarray) -> np.ndarray:
        """(..., n) joint angles [rad] at times t (...) [s], interpolated joint by joint."""
        return np.stack([path.evaluate(t, clamp=True).angle for path in self._joint_paths], axis=-1)

    def _ik_targets(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """What IK solves at times t: orientations, but a 2-joint group its pointing direction."""
        return {name: path.evaluate(t).direction if isinstance(path, DirectionPath)
                else self._group_quaternion(name, t) for name, path in self.paths.items()}

    def _group_quaternion(self, name: str, t: np.ndarray) -> np.ndarray:
        path, group = self.paths[name], self.arm.groups[name]
        if isinstance(path, AnglePath):
            return rotation.from_axis_angle(group.axes[0], path.evaluate(t).angle)
        if isinstance(path, DirectionPath):
            return _pointing_quaternion(path, self._keyframe_orientations(name), t)
        return path.evaluate(t).orientation

    @cached_property
    def _keyframe_orientations_by_group(self) -> dict[str, np.ndarray]:
        return self.arm.group_orientations(np.stack([k.angles for k in self.keyframes]))

    def _keyframe_orientations(self, name: str) -> np.ndarray:
        return self._keyframe_orientations_by_group[name]

    def slowed(self, speed: float) -> Plan:
        """The same motion with every segment 1/speed as long (0 < speed <= 1): the same poses and
        checked joint path, every joint speed times `speed`, accelerations times speed²."""
        if not (math.isfinite(speed) and 0 < speed <= 1):
            raise PlanningError(f"speed: expected a fraction 0 < F <= 1, got {speed!r}")
        keyframes = [dataclasses.replace(k, time=k.time / speed) for k in self.keyframes]
        slowed = build(self.arm, keyframes, self.interpolation)
        slowed.check_times, slowed.check_angles = self.check_times / speed, self.check_angles
        slowed.joint_space = self.joint_space
        return slowed


def _pointing_quaternion(path: DirectionPath, keyframe_q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """An orientation that points along the direction path: the keyframe's, swung by the
    smallest rotation from the keyframe's direction to d(t) (the joints reach it exactly)."""
    segment = np.clip(np.searchsorted(path.times, t, side="right") - 1, 0, len(path.times) - 2)
    d0, d = path.directions[segment], path.evaluate(t).direction
    return rotation.qmul(rotation.from_two_vectors(d0, d), keyframe_q[segment])


def build(arm: Arm, keyframes: list[Keyframe], interpolation: str) -> Plan:
    """Per-group paths through the keyframes, each on its group's own manifold."""
    times = np.array([k.time for k in keyframes])
    angles = np.stack([k.angles for k in keyframes])
    easings = [k.easing for k in keyframes[1:]]
    orientations = arm.group_orientations(angles)
    paths = {}
    for name, group in arm.groups.items():
        if group.kind == "S1":
            paths[name] = AnglePath(times, angles[:, group.joint_indices[0]],
                                    interpolation=interpolation, easing=easings)
        elif group.kind == "S2":
            directions = rotation.rotate(orientations[name], group.pointing)
            paths[name] = DirectionPath(times, directions, interpolation=interpolation,
                                        **({"easing": easings} if interpolation == "slerp" else {}))
        else:
            paths[name] = OrientationPath(times, orientations[name], interpolation=interpolation,
                                          **({"easing": easings} if interpolation == "slerp" else {}))
    return Plan(arm=arm, keyframes=keyframes, paths=paths, interpolation=interpolation)


def arriving(times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the keyframe each time t arrives at (its segment), 1 .. len(times) - 1."""
    return np.clip(np.searchsorted(times, t, side="left"), 1, len(times) - 1)


def segment_rows(times: np.ndarray, t: np.ndarray) -> list[tuple[int, slice]]:
    """For each segment from the first to the last that the sorted times t (m,) [s] reach (the
    keyframe k, 1 .. len(times) - 1, it arrives at), the rows of t inside it; a slice may be empty."""
    if not len(t):
        return []
    segment = arriving(times, t)
    first, last = int(segment[0]), int(segment[-1])
    bounds = np.searchsorted(segment, np.arange(first, last + 2)).tolist()
    return [(k, slice(bounds[i], bounds[i + 1])) for i, k in enumerate(range(first, last + 1))]


def segment_name(frames: list[Keyframe], k: int, located) -> str:
    """`file:line: segment a → b` for the segment arriving at keyframe k."""
    wp = frames[k].waypoint
    return f"{located(wp) if wp else 'plan'}: segment {frames[k - 1].label} → {frames[k].label}"
