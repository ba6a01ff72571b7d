"""What `armctl move` and `run --end-pose` / `--speed` ask of the planner beyond `joints:` pins
(tests/planning/test_joint_pins.py): a pin planned from a start pose, the first waypoint's `duration`
timing the move from there, a colliding pin refused, and `Plan.slowed`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armctl.config.waypoints import JointPins, Waypoint
from armctl.errors import PlanningError
from armctl.kinematics.arm import Arm
from armctl.planning.planner import plan

ARM = Arm.from_config("armctl-4")
START = np.radians([10.0, 20.0, -5.0, -30.0])


def target(**angles_deg) -> Waypoint:
    return Waypoint(0, "move", None, joints=JointPins({name: math.radians(a) for name, a in angles_deg.items()}))


def test_a_joint_target_ends_on_the_asked_angles_and_keeps_the_others():
    motion = plan([target(shoulder_yaw=40.0, elbow_pitch=-60.0)], ARM, start=START)
    end = motion.joint_angles(np.array([motion.duration]))[0]
    expected = START.copy()
    expected[[0, 3]] = np.radians([40.0, -60.0])
    np.testing.assert_allclose(end, expected, atol=1e-9)
    np.testing.assert_allclose(motion.keyframes[-1].angles, expected, atol=0)
    assert motion.keyframes[0].timed_by == "start" and motion.keyframes[1].timed_by == "limits"


def test_the_first_waypoints_duration_times_the_move_from_the_start():
    timed = Waypoint(0, "move", None, joints=JointPins({"shoulder_yaw": math.radians(30.0)}), duration=1.5)
    motion = plan([timed], ARM, start=START)
    assert motion.keyframes[1].time == 1.5 and motion.keyframes[1].timed_by == "file"
    too_fast = Waypoint(0, "move", None, joints=JointPins({"shoulder_yaw": math.radians(140.0)}),
                       duration=0.2)
    with pytest.raises(PlanningError, match="shoulder_yaw would need .* give this segment at least"):
        plan([too_fast], ARM, start=START)


def test_a_pin_that_collides_is_refused_before_anything_moves():
    with pytest.raises(PlanningError, match="this pose collides: .*table"):
        plan([target(shoulder_pitch=100.0)], ARM, start=np.zeros(4))


def test_slowed_takes_one_over_f_as_long_through_the_same_poses():
    motion = plan([target(shoulder_yaw=40.0), Waypoint(1, "back", None, joints=JointPins({"shoulder_yaw": 0.0}))],
                  ARM, start=START)
    slow = motion.slowed(0.5)
    assert slow.duration == 2 * motion.duration
    for fast, slowed in zip(motion.keyframes, slow.keyframes):
        assert slowed.time == 2 * fast.time
    t = np.linspace(0, motion.duration, 57)
    np.testing.assert_allclose(slow.joint_angles(2 * t), motion.joint_angles(t), atol=1e-12)
    peak = np.max(np.abs(np.diff(slow.check_angles, axis=0)) / np.diff(slow.check_times)[:, None])
    fast_peak = np.max(np.abs(np.diff(motion.check_angles, axis=0)) / np.diff(motion.check_times)[:, None])
    assert peak == pytest.approx(fast_peak / 2)
    with pytest.raises(PlanningError, match="expected a fraction 0 < F <= 1"):
        motion.slowed(0.0)
