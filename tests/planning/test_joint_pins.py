"""`joints:` targets: the pinned angles are reached exactly, on the branch they were pinned on;
a segment whose orientation path would arrive on another branch is interpolated in joint space."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from armctl.config.waypoints import load_waypoints
from armctl.errors import PlanningError
from armctl.kinematics.arm import Arm
from armctl.planning.planner import plan
from armctl.trajectory.timing import scale
from conftest import from_scipy, same_rotation_error, to_scipy

ARM = Arm.from_config("armctl-4")
HOME = "  - name: home\n    joints: {shoulder_yaw: 0, shoulder_pitch: 0, shoulder_roll: 0, elbow_pitch: 0}\n"
# (120, -100, 120)° of the ZYX shoulder: the slerp from home arrives at its other branch (-60, -80, -60)°
OTHER_BRANCH = "  - name: over\n    joints: {shoulder_yaw: 120, shoulder_pitch: -100, shoulder_roll: 120}\n"


def planned(tmp_path: Path, body: str, head: str = ""):
    path = tmp_path / "w.yaml"
    path.write_text(f"arm: armctl-4\nunits: deg\n{head}waypoints:\n{body}")
    return plan(load_waypoints(path), ARM)


def test_a_pin_on_the_branch_the_path_takes_is_reached_along_the_slerp(tmp_path):
    result = planned(tmp_path, HOME + "  - joints: {shoulder_yaw: 30, shoulder_pitch: -20}\n    duration: 1\n")
    assert result.joint_space == frozenset()
    end = result.joint_angles(np.array([result.duration]))[0]
    np.testing.assert_allclose(end, np.radians([30, -20, 0, 0]), atol=1e-9)  # roll and elbow kept
    q0, q1 = (ARM.group_orientations(k.angles)["shoulder"] for k in result.keyframes)
    tau = np.linspace(0, 1, 11)
    expected = from_scipy(Slerp([0, 1], to_scipy(np.stack([q0, q1])))(scale("minimum-jerk", tau).s))
    got = result.sample(tau * result.duration)["shoulder"]
    assert np.max(same_rotation_error(got, expected)) < 1e-9


def test_a_pin_the_path_would_reach_on_another_branch_is_reached_in_joint_space(tmp_path, caplog):
    with caplog.at_level(logging.INFO, logger="armctl"):
        result = planned(tmp_path, HOME + OTHER_BRANCH + "    duration: 1.5\n")
    assert result.joint_space == frozenset({1})
    pin = np.radians([120, -100, 120, 0])
    # the orientation path's IK would end elsewhere: on the branch (yaw + 180°, 180° - pitch, roll + 180°)
    t = np.linspace(0, result.duration, 301)
    along_slerp = ARM.ik(result._ik_targets(t), previous=np.zeros(4), check_limits=False).angles[-1]
    np.testing.assert_allclose(along_slerp, np.radians([-60, -80, -60, 0]), atol=1e-6)
    # the plan instead ends exactly on the pin, each joint eased from home to its pin
    angles = result.joint_angles(t)
    np.testing.assert_allclose(angles[-1], pin, atol=1e-12)
    np.testing.assert_allclose(angles, scale("minimum-jerk", t / result.duration).s[:, None] * pin, atol=1e-12)
    # sample() says the same motion as orientations
    np.testing.assert_allclose(result.sample(t)["shoulder"], ARM.group_orientations(angles)["shoulder"], atol=1e-12)
    assert ('w.yaml:6: segment waypoints[0] "home" → waypoints[1] "over": interpolated in joint space: along '
            "the path of orientations the IK would arrive on another branch than the pinned joints") in \
        caplog.text.replace(str(tmp_path) + "/", "")


@pytest.mark.parametrize("interpolation", ["c1", "c2"])
def test_a_joint_space_segment_ends_on_the_pin_with_the_smooth_interpolations(tmp_path, interpolation):
    result = planned(tmp_path, HOME + OTHER_BRANCH + "  - joints: {shoulder_yaw: 100}\n",
                     head=f"interpolation: {interpolation}\n")
    assert 1 in result.joint_space
    times = np.array([k.time for k in result.keyframes])
    np.testing.assert_allclose(result.joint_angles(times), np.stack([k.angles for k in result.keyframes]),
                               atol=1e-9)
    np.testing.assert_allclose(result.keyframes[-1].angles, np.radians([100, -100, 120, 0]), atol=1e-12)


def test_a_pin_and_a_group_target_of_other_groups_combine(tmp_path):
    result = planned(tmp_path, HOME + "  - joints: {elbow_pitch: -40}\n"
                                      "    shoulder: {euler: [20, -30, 0], seq: ZYX}\n")
    expected = Rotation.from_euler("ZYX", [20, -30, 0], degrees=True)
    got = result.keyframes[-1].angles
    assert got[3] == pytest.approx(math.radians(-40))
    assert same_rotation_error(ARM.group_orientations(got)["shoulder"], from_scipy(expected)) < 1e-9


@pytest.mark.parametrize("pin, message", [
    ("{wrist_roll: 10}", 'w.yaml:6: waypoints[1] "#1": waypoints[1].joints.wrist_roll: the arm armctl-4 has '
                         "no joint wrist_roll (joints: shoulder_yaw, shoulder_pitch, shoulder_roll, elbow_pitch)"),
    ("{elbow_pitch: 150}", 'w.yaml:6: waypoints[1] "#1": waypoints[1].joints.elbow_pitch: 150.0° is outside '
                           "its limits [-145.0°, 145.0°]"),
    ("{shoulder_roll: 10}\n    shoulder: {quat: [1, 0, 0, 0]}",
     'w.yaml:6: waypoints[1] "#1": waypoints[1].joints.shoulder_roll: shoulder_roll is a joint of the shoulder '
     "group, which this waypoint also targets; give shoulder or pin its joints, not both"),
])
def test_bad_pins_are_refused_naming_the_field(tmp_path, pin, message):
    with pytest.raises(PlanningError) as info:
        planned(tmp_path, HOME + f"  - joints: {pin}\n")
    assert str(info.value).replace(str(tmp_path) + "/", "") == message


def test_check_accepts_and_plan_v_names_the_joint_space_segment(tmp_path, capsys):
    from armctl.cli import main

    path = tmp_path / "w.yaml"
    path.write_text(f"arm: armctl-4\nunits: deg\nwaypoints:\n{HOME}{OTHER_BRANCH}")
    assert main(["check", str(path)]) == 0
    assert capsys.readouterr().out == f"{path}: ok\n"
    assert main(["plan", "-v", str(path)]) == 0
    said = capsys.readouterr()
    over = next(line for line in said.out.splitlines() if line.startswith("over "))
    assert over.split()[-4:] == ["120.0°", "-100.0°", "120.0°", "0.0°"]
    assert (f'armctl: info: {path}:6: segment waypoints[0] "home" → waypoints[1] "over": interpolated in joint '
            "space") in said.err
