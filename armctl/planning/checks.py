"""The planner's checks of a built plan, before anything moves: its length (`check_duration`),
the dense check of joint limits, jumps and joint speeds at `check_rate` (`dense_check`, which
stretches auto-timed segments), the `joints:` pins IK would miss (`joint_space_segments`) and
collisions at every check sample (`check_collisions`). Problems are said with the segment's
file and line.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from armctl.errors import PlanningError
from armctl.kinematics.arm import Arm
from armctl.planning.motion import Keyframe, Plan, arriving, segment_name, segment_rows
from armctl.planning.options import PlanOptions

if TYPE_CHECKING:
    from armctl.scene.collisions import CollisionChecker

log = logging.getLogger(__name__)

MAX_STRETCH = 3.0  # a segment grows at most this much per round of the speed check
_CHECK_SAMPLES = 101  # fewest samples per moving segment in the post-IK check
# most samples per segment: a segment slower than check_rate allows is checked this densely, so a
# long slow one costs no more than a quick one (0.09 ° per sample for a whole turn)
_MOST_CHECK_SAMPLES = 4001
MAX_DURATION = 24 * 3600.0  # [s] the longest motion planned
_PIN_TOLERANCE = 1e-6  # [rad] a path's IK ending this close to a `joints:` pin ends on it
_JUMP = math.radians(30.0)  # [rad] a joint step this large between two check samples is a jump
_CHUNK_SAMPLES = 2 ** 16  # check samples solved and checked at once (~25 MB of working memory)


def check_duration(keyframes: list[Keyframe], where: str, located) -> None:
    """PlanningError for a motion longer than MAX_DURATION (its samples would not fit in memory),
    said at the waypoint that ends its longest part."""
    if keyframes[-1].time > MAX_DURATION:
        longest = max(range(1, len(keyframes)), key=lambda k: keyframes[k].time - keyframes[k - 1].time)
        span = keyframes[longest].time - keyframes[longest - 1].time
        wp = keyframes[longest].waypoint
        raise PlanningError(f"{located(wp) if wp else where}: {keyframes[longest].label}: the motion would last "
                            f"{keyframes[-1].time / 3600:.3g} h; at most {MAX_DURATION / 3600:g} h are planned "
                            f"(its longest part, {span:.3g} s, arrives here)")


def dense_check(result: Plan, options: PlanOptions, located, problems: list[str]) -> list[Keyframe] | None:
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
    segment = arriving(times, t)
    outside = (angles < arm.lower - 1e-9) | (angles > arm.upper + 1e-9)
    if np.any(outside):
        i, j = np.argwhere(outside)[0]
        problems.append(
            f"{segment_name(frames, segment[i], located)}: joint {arm.joint_names[j]} would reach "
            f"{math.degrees(angles[i, j]):.1f}° at t = {t[i]:.2f} s, outside its limits "
            f"[{math.degrees(arm.lower[j]):.1f}°, {math.degrees(arm.upper[j]):.1f}°]: the interpolated "
            "orientation leaves the joint range; add a waypoint between these two")
        return False
    steps = np.abs(np.diff(angles, axis=0))  # interval i: t[i] .. t[i+1]
    jumps = steps > _JUMP
    if np.any(jumps):
        i, j = np.argwhere(jumps)[0]
        problems.append(
            f"{segment_name(frames, segment[i + 1], located)}: joint {arm.joint_names[j]} would jump "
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
    interval_segment = arriving(times, t)[1:]  # sorted: each segment's intervals are one run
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
                f"{segment_name(frames, k, located)} ({span:g} s): joint "
                f"{arm.joint_names[j]} would need {math.degrees(worst[j] * arm.max_velocity[j]):.0f}°/s, above "
                f"its limit {math.degrees(arm.max_velocity[j]):.0f}°/s; give this segment at least "
                f"{span * worst[j]:.2f} s, or leave its time out to have it timed from the limits")
        else:
            stretch[k] = min(worst[j] * 1.05, MAX_STRETCH)


def joint_space_segments(result: Plan, options: PlanOptions) -> frozenset[int]:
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


def check_collisions(result: Plan, checker: CollisionChecker, located, problems: list[str]) -> None:
    """Check the plan's samples segment by segment (the lead-in from the start pose, the file's
    segments, holds: a hold where nothing moves costs one check); record the first collision of
    each segment that has one. A lead-in may leave contacts the start pose is in, never deepen them."""
    frames, t = result.keyframes, result.check_times
    for k, rows in segment_rows(result._times, t):
        # the move from where the arm is may begin in contact (resting on the table): out, not deeper
        tolerated = checker.contacts(frames[0].angles) if frames[k - 1].timed_by == "start" else ()
        found = checker.first_collision(result.check_angles[rows], tolerated)
        if found is not None:
            problems.append(f"{segment_name(frames, k, located)}: at t = {t[rows][found.index]:.2f} s "
                            f"{checker.describe(found.contact)}; add a waypoint that steers "
                            "around it")
