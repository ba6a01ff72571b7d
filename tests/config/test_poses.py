"""Named poses in arm files (`poses:`): read in the file's units, checked with file:line: field, and
the presets' `rest` poses: within the limits, clear of collisions, and where the arm stays when let go."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armctl.config import load_arm, preset_names
from tests.config.test_arm_file import BASE, problems_of

REST_DRIFT = math.radians(5.0)  # [rad] most a joint may move in 2 s after torque off at `rest`


def test_poses_are_read_in_the_file_units_and_home_defaults_to_zeros(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(BASE + "poses:\n  rest: {elbow: 90}\n  reach: {yaw: -30, elbow: 45.5}\n")
    arm = load_arm(path)
    assert arm.units.name == "deg"
    assert arm.pose_names == ("home", "rest", "reach")
    assert arm.pose("home") == {"yaw": 0.0, "elbow": 0.0}
    assert arm.pose("rest") == {"elbow": math.radians(90)}
    assert arm.pose("reach") == pytest.approx({"yaw": math.radians(-30), "elbow": math.radians(45.5)})
    with pytest.raises(KeyError, match="has no pose 'sleep'; it has: home, rest, reach"):
        arm.pose("sleep")


def test_a_file_home_replaces_the_default_and_rest_has_none(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text(BASE + "poses:\n  home: {yaw: 10}\n")
    arm = load_arm(path)
    assert arm.pose("home") == {"yaw": pytest.approx(math.radians(10))}
    with pytest.raises(KeyError, match=r"no pose 'rest'.*add `rest:` under `poses:`"):
        arm.pose("rest")


@pytest.mark.parametrize("poses, expected", [
    ("poses:\n  rest: {elbw: 90}\n",
     ["21: poses.rest.elbw: expected a joint of the arm (yaw, elbow), got 'elbw'"]),
    ("poses:\n  rest: {elbow: 170}\n",
     ["21: poses.rest.elbow: expected an angle within the limits [-145 deg, 145 deg], got 170 deg"]),
    ("poses:\n  rest: {elbow: up}\n", ["21: poses.rest.elbow: expected a finite number, got 'up'"]),
    ("poses:\n  rest: [0, 90]\n", ["21: poses.rest: expected a mapping, got a list of 2"]),
    ("poses: [rest]\n", ["20: poses: expected a mapping, got a list of 1"]),
])
def test_bad_poses_name_file_line_and_field(tmp_path, poses, expected):
    assert problems_of(tmp_path, BASE + poses) == expected


@pytest.mark.parametrize("preset", preset_names())
def test_every_preset_rests_clear_of_collisions_and_stays_there_when_let_go(preset):
    from armctl.hardware.mujoco.backend import MujocoBackend
    from armctl.kinematics.arm import Arm
    from armctl.planning.planner import collision_checker

    spec = load_arm(preset)
    rest = spec.pose("rest")
    assert set(rest) == set(spec.joint_names)
    angles = np.array([rest[name] for name in spec.joint_names])
    assert np.all(angles >= spec.limits[:, 0]) and np.all(angles <= spec.limits[:, 1])
    checker = collision_checker(Arm.from_config(spec), spec.obstacles, spec.clearance)
    assert checker.contacts(angles) == []
    with MujocoBackend(spec) as sim:  # torque off from the start: the arm is let go at `rest`
        sim.set_positions(angles)
        sim.wait_until(2.0)
        drift = np.abs(sim.read().position - angles)
    assert np.all(drift < REST_DRIFT), np.degrees(drift)
