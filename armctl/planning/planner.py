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

import dataclasses
import logging
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING

import numpy as np

from armctl import rotation
from armctl.trajectory.angle_path import AnglePath
from armctl.config.waypoints import Waypoint, WaypointFile
from armctl.errors import PlanningError, UnreachableError
from armctl.kinematics.arm import Arm
from armctl.kinematics.position_ik import position_layout
from armctl.trajectory.timing import scale
from armctl.trajectory.paths import DirectionPath, OrientationPath

if TYPE_CHECKING:
    from armctl.scene.collisions import CollisionChecker

log = logging.getLogger(__name__)

_MAX_STRETCH = 3.0  # a segment grows at most this much per round of the speed check
_CHECK_SAMPLES = 101  # fewest samples per moving segment in the post-IK check
# most samples per segment: a segment slower than check_rate allows is checked this densely, so a
# long slow one costs no more than a quick one (0.09 ° per sample for a whole turn)
_MOST_CHECK_SAMPLES = 4001
MAX_DURATION = 24 * 3600.0  # [s] the longest motion planned
_PIN_TOLERANCE = 1e-6  # [rad] a path's IK ending this close to a `joints:` pin ends on it
_JUMP = math.radians(30.0)  # [rad] a joint step this large between two check samples is a jump
_CHUNK_SAMPLES = 2 ** 16  # check samples solved and checked at once (~25 MB of working memory)
# The free parameter's offsets tried, nearest first, when the default pose of a tool target
# collides: every 10° round the circle (the elbow's swivel, or a planar arm's tool pitch).
_ALTERNATIVES = tuple(math.radians(sign * a) for a in range(10, 181, 10) for sign in (1, -1))[:-1]


@dataclass(frozen=True)
class PlanOptions:
    """Tolerances and margins of the planner."""

    residual_tolerance: float = math.radians(1.0)  # [rad] what an under-actuated group may miss
    speed_margin: float = 0.8  # auto timing uses this fraction of each joint's max_velocity
    min_segment: float = 0.25  # [s] shortest auto-timed segment
    check_rate: float = 200.0  # [Hz] density of the post-IK limit check
    stretch_rounds: int = 6  # how often an auto-timed segment may be stretched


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
            in_joint_space = np.isin(_arriving(self._times, t), list(self.joint_space))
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
        for k, rows in _segment_rows(self._times, t):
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
        slowed = _build(self.arm, keyframes, self.interpolation)
        slowed.check_times, slowed.check_angles = self.check_times / speed, self.check_angles
        slowed.joint_space = self.joint_space
        return slowed


def _pointing_quaternion(path: DirectionPath, keyframe_q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """An orientation that points along the direction path: the keyframe's, swung by the
    smallest rotation from the keyframe's direction to d(t) (the joints reach it exactly)."""
    segment = np.clip(np.searchsorted(path.times, t, side="right") - 1, 0, len(path.times) - 2)
    d0, d = path.directions[segment], path.evaluate(t).direction
    return rotation.qmul(rotation.from_two_vectors(d0, d), keyframe_q[segment])


# --- resolving waypoints to joint angles ------------------------------------------------

def _fail(problems: list[str], where: str, waypoint: Waypoint, message: str) -> None:
    problems.append(f"{where}: {waypoint.label}: {message}")


def _resolve(waypoint: Waypoint, arm: Arm, previous: np.ndarray, options: PlanOptions,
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


# --- timing ---------------------------------------------------------------------------

@lru_cache(maxsize=None)
def _peaks(easing: str) -> tuple[float, float]:
    """Peak |s'(τ)| and |s''(τ)| of a time scaling (1.875 and 10/√3 for minimum-jerk).

    A linear segment's acceleration is an impulse at its ends: not bounded here."""
    profile = scale(easing, np.linspace(0.0, 1.0, 2001))
    return float(np.max(np.abs(profile.ds))), float(np.max(np.abs(profile.dds)))


def _auto_duration(arm: Arm, delta: np.ndarray, easing: str, options: PlanOptions) -> float:
    """Shortest segment time [s] whose peak joint speed and acceleration stay in the limits,
    assuming the joints move in proportion (the dense check afterwards corrects the rest)."""
    peak_speed, peak_accel = _peaks(easing)
    distance = np.abs(delta)
    by_speed = peak_speed * distance / (options.speed_margin * arm.max_velocity)
    by_accel = np.sqrt(peak_accel * distance / (options.speed_margin * arm.max_acceleration))
    return float(max(options.min_segment, np.max(by_speed), np.max(by_accel)))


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
        previous = _resolve(wp, arm, previous, options, located(wp), problems, checker)
        targets.append(previous)
    if problems:
        raise PlanningError("\n".join(problems))

    keyframes = _timed_keyframes(items, targets, arm, start, easing, options, located, problems)
    if problems:
        raise PlanningError("\n".join(problems))
    if len(keyframes) == 1:  # one waypoint, where the arm already is: hold it a moment
        only = keyframes[0]
        keyframes.append(Keyframe(f"{only.name} (hold)", only.time + options.min_segment, only.angles, "hold",
                                  only.easing, only.waypoint))
    for _ in range(options.stretch_rounds):
        _check_duration(keyframes, where, located)
        result = _build(arm, keyframes, interpolation)
        result.joint_space = _joint_space_segments(result, options)
        stretched = _check(result, options, located, problems)
        if problems:
            raise PlanningError("\n".join(problems))
        if not stretched:
            _check_collisions(result, checker, located, problems)
            if problems:
                raise PlanningError("\n".join(problems))
            for k in sorted(result.joint_space):
                log.info("%s: interpolated in joint space: along the path of orientations the IK would arrive "
                         "on another branch than the pinned joints", _segment_name(result.keyframes, k, located))
            return result
        keyframes, before = stretched, keyframes
    k = next(k for k in range(1, len(keyframes))  # the first segment the last round still stretched
             if keyframes[k].time - keyframes[k - 1].time > before[k].time - before[k - 1].time)
    raise PlanningError(f"{_segment_name(keyframes, k, located)}: its joint speeds stay above their limits "
                        f"after {options.stretch_rounds} round{'s' * (options.stretch_rounds != 1)} of stretching it (at most {_MAX_STRETCH:g} x each); "
                        "give it a `duration:`, or add a waypoint between these two")


def _check_duration(keyframes: list[Keyframe], where: str, located) -> None:
    """PlanningError for a motion longer than MAX_DURATION (its samples would not fit in memory),
    said at the waypoint that ends its longest part."""
    if keyframes[-1].time > MAX_DURATION:
        longest = max(range(1, len(keyframes)), key=lambda k: keyframes[k].time - keyframes[k - 1].time)
        span = keyframes[longest].time - keyframes[longest - 1].time
        wp = keyframes[longest].waypoint
        raise PlanningError(f"{located(wp) if wp else where}: {keyframes[longest].label}: the motion would last "
                            f"{keyframes[-1].time / 3600:.3g} h; at most {MAX_DURATION / 3600:g} h are planned "
                            f"(its longest part, {span:.3g} s, arrives here)")


def collision_checker(arm: Arm, obstacles=(), clearance: float | None = None) -> CollisionChecker:
    """The checker of `arm` with `obstacles` (config.obstacles.Obstacle) and `clearance` [m];
    one per arm file, obstacle list and clearance in a process (compiling the model costs ms)."""
    return _checker(arm.spec, tuple(obstacles), clearance)


@lru_cache(maxsize=8)
def _checker(spec, obstacles: tuple, clearance: float | None) -> CollisionChecker:
    from armctl.scene.collisions import CollisionChecker  # MuJoCo loads when a plan is made, not on import

    return CollisionChecker(spec, obstacles, clearance)


def _timed_keyframes(items, targets, arm: Arm, start, easing: str, options: PlanOptions, located,
                     problems: list[str]) -> list[Keyframe]:
    """Arrival times of every waypoint (plus start and hold keyframes)."""
    frames: list[Keyframe] = []

    def add(name, time, angles, timed_by, wp=None, segment_easing=easing):
        frames.append(Keyframe(name, time, np.asarray(angles, dtype=float), timed_by, segment_easing, wp))

    first, rest = items[0], list(zip(items[1:], targets[1:]))
    origin = targets[0] if start is None else np.asarray(start, dtype=float)
    moves = start is not None and np.max(np.abs(origin - targets[0])) > 1e-9
    if first.time is not None and first.time > 0:  # the file says when to be at the first waypoint
        add("start", 0.0, origin, "start")
        rest = [(first, targets[0])] + rest
        lead = 0.0
    else:  # the first waypoint is the file's time 0; a move from elsewhere comes before it, taking the
        # first waypoint's `duration` if it has one (the time after the "previous" pose: the start)
        timed = moves and first.duration is not None
        lead = first.duration if timed else _auto_duration(arm, targets[0] - origin, easing, options) if moves else 0.0
        if moves:
            add("start", 0.0, origin, "start")
        add(first.name, lead, targets[0], "file" if timed or not moves else "limits", first)
        if first.hold:
            add(f"{first.name} (hold)", lead + first.hold, targets[0], "hold", first)
    for wp, angles in rest:
        before = frames[-1]
        segment_easing = wp.easing or easing
        if wp.time is not None:
            span, timed_by = wp.time + lead - before.time, "file"
            if span <= 0:
                problems.append(f"{located(wp)}: {wp.label}: time {wp.time:g} s leaves no time to get there "
                                f"from {before.label}, reached at {before.time:g} s")
                span = options.min_segment
        elif wp.duration is not None:
            span, timed_by = wp.duration, "file"
        else:
            span = _auto_duration(arm, angles - before.angles, segment_easing, options)
            timed_by = "limits"
        add(wp.name, before.time + span, angles, timed_by, wp, segment_easing)
        if wp.hold:
            add(f"{wp.name} (hold)", frames[-1].time + wp.hold, angles, "hold", wp)
    return frames


def _build(arm: Arm, keyframes: list[Keyframe], interpolation: str) -> Plan:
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


def _check(result: Plan, options: PlanOptions, located, problems: list[str]) -> list[Keyframe] | None:
    """Solve the whole plan densely; record limit problems; stretched keyframes if any auto-timed
    segment is too fast, else None (the plan stands, with its check samples stored). Solved and
    checked a chunk of segments at a time, so the working memory is that of a chunk's samples."""
    arm, frames, times = result.arm, result.keyframes, result._times
    counts = [_check_samples(a, b, k.timed_by, options) for a, b, k in zip(times[:-1], times[1:], frames[1:])]
    stretch, too_fast = np.ones(len(frames)), []  # too_fast: the file-timed segments' problems
    kept_t, kept_q = [], []
    for ks in _chunks(counts):
        t = np.unique(np.concatenate([np.linspace(times[k - 1], times[k], counts[k - 1]) for k in ks]))
        t = t[1:] if kept_t else t  # the chunk's first time ends the chunk before
        angles = result.joint_angles(t)
        joined_t = t if not kept_t else np.concatenate([kept_t[-1][-1:], t])  # with the sample before
        joined_q = angles if not kept_q else np.concatenate([kept_q[-1][-1:], angles])
        if not _within_limits(arm, frames, times, joined_t, joined_q, located, problems):
            return None
        _stretches(arm, frames, times, joined_t, joined_q, ks, stretch, located, too_fast)
        kept_t.append(t)
        kept_q.append(angles)
    if too_fast:
        problems.extend(too_fast)
        return None
    if np.all(stretch == 1.0):
        result.check_times, result.check_angles = np.concatenate(kept_t), np.concatenate(kept_q)
        return None
    spans = np.diff(times) * stretch[1:]
    new_times = np.concatenate([[0.0], np.cumsum(spans)])
    log.info("stretched %d auto-timed segment(s) to keep joint speeds within their limits",
             int(np.sum(stretch > 1.0)))
    return [Keyframe(k.name, float(nt), k.angles, k.timed_by, k.easing, k.waypoint)
            for k, nt in zip(frames, new_times)]


def _chunks(counts: list[int]) -> Iterator[range]:
    """Runs of consecutive segments (keyframes k, 1-based, of `counts` check samples each) with at
    most _CHUNK_SAMPLES samples together, a longer segment alone."""
    start, total = 1, 0
    for k, count in enumerate(counts, start=1):
        if total and total + count > _CHUNK_SAMPLES:
            yield range(start, k)
            start, total = k, 0
        total += count
    yield range(start, len(counts) + 1)


def _within_limits(arm: Arm, frames: list[Keyframe], times: np.ndarray, t: np.ndarray, angles: np.ndarray,
                   located, problems: list[str]) -> bool:
    """Whether the samples t (m,) [s], angles (m, n) [rad] stay within the joint limits and never
    jump; else the first problem is recorded."""
    segment = _arriving(times, t)
    outside = (angles < arm.lower - 1e-9) | (angles > arm.upper + 1e-9)
    if np.any(outside):
        i, j = np.argwhere(outside)[0]
        problems.append(
            f"{_segment_name(frames, segment[i], located)}: joint {arm.joint_names[j]} would reach "
            f"{math.degrees(angles[i, j]):.1f}° at t = {t[i]:.2f} s, outside its limits "
            f"[{math.degrees(arm.lower[j]):.1f}°, {math.degrees(arm.upper[j]):.1f}°]: the interpolated "
            "orientation leaves the joint range; add a waypoint between these two")
        return False
    steps = np.abs(np.diff(angles, axis=0))  # interval i: t[i] .. t[i+1]
    jumps = steps > _JUMP
    if np.any(jumps):
        i, j = np.argwhere(jumps)[0]
        problems.append(
            f"{_segment_name(frames, segment[i + 1], located)}: joint {arm.joint_names[j]} would jump "
            f"{math.degrees(steps[i, j]):.0f}° between t = {t[i]:.3f} s and {t[i + 1]:.3f} s: the path passes "
            "through or very near a singularity of the arm, where the joint angles change branch; add a "
            "waypoint that steers around it")
        return False
    return True


def _stretches(arm: Arm, frames: list[Keyframe], times: np.ndarray, t: np.ndarray, angles: np.ndarray,
               ks: range, stretch: np.ndarray, located, problems: list[str]) -> None:
    """For each segment k in `ks` (its samples among t (m,) [s], angles (m, n) [rad]) faster than
    a joint's max_velocity: an auto-timed one gets `stretch[k]`, one timed by the file a problem."""
    speed = np.abs(np.diff(angles, axis=0)) / np.diff(t)[:, None]
    ratio = speed / arm.max_velocity
    interval_segment = _arriving(times, t)[1:]  # sorted: each segment's intervals are one run
    bounds = np.searchsorted(interval_segment, np.arange(ks.start, ks.stop + 1))
    for k, first, end in zip(ks, bounds[:-1], bounds[1:]):
        if first == end:
            continue
        worst = ratio[first:end].max(axis=0)
        j = int(np.argmax(worst))
        if worst[j] <= 1.0 + 1e-6:
            continue
        if frames[k].timed_by == "file":
            span = frames[k].time - frames[k - 1].time
            problems.append(
                f"{_segment_name(frames, k, located)} ({span:g} s): joint "
                f"{arm.joint_names[j]} would need {math.degrees(worst[j] * arm.max_velocity[j]):.0f}°/s, above "
                f"its limit {math.degrees(arm.max_velocity[j]):.0f}°/s; give this segment at least "
                f"{span * worst[j]:.2f} s, or leave its time out to have it timed from the limits")
        else:
            stretch[k] = min(worst[j] * 1.05, _MAX_STRETCH)


def _joint_space_segments(result: Plan, options: PlanOptions) -> frozenset[int]:
    """Keyframes arriving at a `joints:` pin whose segment, solved by IK along its orientation path
    from the keyframe it leaves, would end on another branch (or 2π away) than the pin. Segments of
    as many check samples are solved together, as one batch of paths."""
    frames, times = result.keyframes, result._times
    by_samples: dict[int, list[int]] = {}
    for k in range(1, len(frames)):
        wp = frames[k].waypoint
        if wp is not None and wp.joints is not None and frames[k].timed_by != "hold":
            count = _check_samples(times[k - 1], times[k], frames[k].timed_by, options)
            by_samples.setdefault(count, []).append(k)
    found = set()
    for count, ks in by_samples.items():
        t = np.linspace(times[np.array(ks) - 1], times[ks], count, axis=-1)  # (m, count)
        start = np.stack([frames[k - 1].angles for k in ks])
        ends = result.arm.ik(result._ik_targets(t), previous=start, check_limits=False).angles[:, -1]
        pins = np.stack([frames[k].angles for k in ks])
        found.update(k for k, off in zip(ks, np.max(np.abs(ends - pins), axis=-1)) if off > _PIN_TOLERANCE)
    return frozenset(found)


def _check_samples(start: float, end: float, timed_by: str, options: PlanOptions) -> int:
    """Check samples of the segment start .. end [s]: check_rate, at least _CHECK_SAMPLES and at
    most _MOST_CHECK_SAMPLES; a hold, where nothing moves, its two ends."""
    if timed_by == "hold":
        return 2
    wanted = math.ceil((end - start) * options.check_rate) + 1
    return int(min(max(_CHECK_SAMPLES, wanted), _MOST_CHECK_SAMPLES))


def _arriving(times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of the keyframe each time t arrives at (its segment), 1 .. len(times) - 1."""
    return np.clip(np.searchsorted(times, t, side="left"), 1, len(times) - 1)


def _segment_rows(times: np.ndarray, t: np.ndarray) -> list[tuple[int, slice]]:
    """For each segment from the first to the last that the sorted times t (m,) [s] reach (the
    keyframe k, 1 .. len(times) - 1, it arrives at), the rows of t inside it; a slice may be empty."""
    if not len(t):
        return []
    arriving = _arriving(times, t)
    first, last = int(arriving[0]), int(arriving[-1])
    bounds = np.searchsorted(arriving, np.arange(first, last + 2)).tolist()
    return [(k, slice(bounds[i], bounds[i + 1])) for i, k in enumerate(range(first, last + 1))]


def _segment_name(frames: list[Keyframe], k: int, located) -> str:
    """`file:line: segment a → b` for the segment arriving at keyframe k."""
    wp = frames[k].waypoint
    return f"{located(wp) if wp else 'plan'}: segment {frames[k - 1].label} → {frames[k].label}"


def _check_collisions(result: Plan, checker: CollisionChecker, located, problems: list[str]) -> None:
    """Check the plan's samples segment by segment (the lead-in from the start pose, the file's
    segments, holds: a hold where nothing moves costs one check); record the first collision of
    each segment that has one. A lead-in may leave contacts the start pose is in, never deepen them."""
    frames, t = result.keyframes, result.check_times
    for k, rows in _segment_rows(result._times, t):
        # the move from where the arm is may begin in contact (resting on the table): out, not deeper
        tolerated = checker.contacts(frames[0].angles) if frames[k - 1].timed_by == "start" else ()
        found = checker.first_collision(result.check_angles[rows], tolerated)
        if found is not None:
            problems.append(f"{_segment_name(frames, k, located)}: at t = {t[rows][found.index]:.2f} s "
                            f"{checker.describe(found.contact)}; add a waypoint that steers "
                            "around it")
