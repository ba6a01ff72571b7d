"""When each waypoint is reached: the file's `time`/`duration`/`hold`, or the shortest time the
joints' velocity and acceleration limits allow (`timed_keyframes`)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from armctl.kinematics.arm import Arm
from armctl.planning.motion import Keyframe
from armctl.planning.options import PlanOptions
from armctl.trajectory.timing import scale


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


MIN_SPAN = 1e-3  # [s] the shortest segment or hold: a servo's control cycle, and time to sample it


def timed_keyframes(items, targets, arm: Arm, start, easing: str, options: PlanOptions, located,
                     problems: list[str]) -> list[Keyframe]:
    """Arrival times of every waypoint (plus start and hold keyframes)."""
    frames: list[Keyframe] = []

    def add(name, time, angles, timed_by, wp=None, segment_easing=easing):
        if frames and wp is not None and time - frames[-1].time < MIN_SPAN:  # 1e-310 s: two equal times
            what, lasting = ("its hold", wp.hold) if timed_by == "hold" else \
                (f"the segment from {frames[-1].label}", time - frames[-1].time)
            problems.append(f"{located(wp)}: {wp.label}: {what} would last {lasting:.3g} s; "
                            f"at least {MIN_SPAN * 1e3:g} ms (a servo's control cycle)")
            time = frames[-1].time + MIN_SPAN  # to judge the waypoints after it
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
