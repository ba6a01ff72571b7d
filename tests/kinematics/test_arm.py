"""armctl.kinematics.arm: the arm model, FK and group orientations, against scipy and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armctl.config.arm import ArmSpec
from armctl.config import find_arm, load_arm
from armctl.errors import InputError, ShapeError
from armctl.kinematics.arm import Arm, Group

PRESETS = ("armctl-4", "armctl-6", "openmanipulator-x")


def wxyz(rotations: Rotation) -> np.ndarray:
    """scipy (x, y, z, w) -> armctl (w, x, y, z): the one place the order changes."""
    return np.roll(rotations.as_quat(), 1, axis=-1)


def same_rotation(q0, q1) -> np.ndarray:
    """Largest |q0·q1| defect, sign-blind (q and -q are one rotation)."""
    return np.max(1.0 - np.abs(np.einsum("...i,...i->...", q0, q1)))


def random_angles(arm: Arm, rng: np.random.Generator, size) -> np.ndarray:
    return rng.uniform(arm.lower, arm.upper, size=(size, arm.n) if np.ndim(size) == 0 else (*size, arm.n))


def reference_fk(spec: ArmSpec, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool position and orientation by scipy rotations, chained joint by joint."""
    orientation, position = Rotation.identity(len(angles)), np.zeros((len(angles), 3))
    for i, joint in enumerate(spec.joints):
        position = position + orientation.apply(np.array(joint.origin))
        orientation = orientation * Rotation.from_rotvec(np.outer(angles[:, i], np.array(joint.axis)))
    return position + orientation.apply(np.array(spec.tool)), wxyz(orientation)


@pytest.fixture(scope="module", params=PRESETS)
def arm(request) -> Arm:
    return Arm.from_config(request.param)


def test_from_config_takes_a_spec_a_path_or_a_preset_name():
    path = find_arm("armctl-4")
    spec = load_arm(path)
    for source in (spec, path, str(path), "armctl-4"):
        arm = Arm.from_config(source)
        assert arm.joint_names == ("shoulder_yaw", "shoulder_pitch", "shoulder_roll", "elbow_pitch")
        assert arm.spec == spec or arm.spec.joints == spec.joints


def test_presets_have_their_documented_groups():
    kinds = {name: {g.name: g.kind for g in Arm.from_config(name).groups.values()} for name in PRESETS}
    assert kinds == {"armctl-4": {"shoulder": "S3", "elbow": "S1"},
                     "armctl-6": {"shoulder": "S3", "elbow": "S1", "wrist": "S2"},
                     "openmanipulator-x": {"shoulder": "S2", "elbow": "S1", "wrist": "S1"}}
    six = Arm.from_config("armctl-6")
    assert six.groups["wrist"].joint_indices == (4, 5)
    np.testing.assert_allclose(six.groups["shoulder"].axes, [[0, 0, 1], [0, 1, 0], [1, 0, 0]])
    # the tool lies on the roll axis, so the wrist points the direction both joints turn: y × x
    np.testing.assert_allclose(six.groups["wrist"].pointing, [0, 0, -1], atol=1e-15)
    omx = Arm.from_config("openmanipulator-x")
    np.testing.assert_allclose(omx.groups["shoulder"].pointing, np.array([0.024, 0, 0.128]) / math.hypot(0.024, 0.128))


def test_limits_and_servo_mapping_come_from_the_spec():
    arm = Arm.from_config("armctl-4")
    np.testing.assert_allclose(np.degrees(arm.lower), [-150, -110, -150, -145])
    np.testing.assert_allclose(np.degrees(arm.upper), [150, 110, 150, 145])
    np.testing.assert_allclose(np.degrees(arm.max_velocity), [180] * 4)
    np.testing.assert_allclose(np.degrees(arm.max_acceleration), [720] * 4)
    assert arm.servo_ids.tolist() == [1, 2, 3, 4]
    assert arm.servo_directions.tolist() == [1, 1, 1, 1]


def test_fk_matches_a_scipy_chain(arm):
    angles = random_angles(arm, np.random.default_rng(1), 500)
    pose = arm.fk(angles)
    position, orientation = reference_fk(arm.spec, angles)
    np.testing.assert_allclose(pose.tool_position, position, atol=1e-14)
    assert same_rotation(pose.tool_orientation, orientation) < 1e-14
    np.testing.assert_allclose(pose.link_positions[:, 0], np.broadcast_to(arm.origins[0], (500, 3)))


def test_fk_at_zero_adds_up_the_offsets():
    pose = Arm.from_config("armctl-4").fk(np.zeros(4))
    np.testing.assert_allclose(pose.link_positions, [[0, 0, 0.08], [0, 0, 0.12], [0.03, 0, 0.12], [0.18, 0, 0.12]])
    np.testing.assert_allclose(pose.tool_position, [0.34, 0, 0.12])
    np.testing.assert_allclose(pose.tool_orientation, [1, 0, 0, 0])


def test_fk_elbow_bends_the_forearm_down_for_positive_angles():
    pose = Arm.from_config("armctl-4").fk([0, 0, 0, math.pi / 2])
    np.testing.assert_allclose(pose.tool_position, [0.18, 0, 0.12 - 0.16], atol=1e-15)


def test_fk_broadcasts_over_leading_axes(arm):
    angles = random_angles(arm, np.random.default_rng(2), (3, 5))
    pose = arm.fk(angles)
    assert pose.link_positions.shape == (3, 5, arm.n, 3)
    assert pose.link_orientations.shape == (3, 5, arm.n, 4)
    assert pose.tool_position.shape == (3, 5, 3) and pose.tool_orientation.shape == (3, 5, 4)
    np.testing.assert_allclose(pose.tool_position[2, 4], arm.fk(angles[2, 4]).tool_position, atol=1e-15)


def test_shoulder_orientation_is_intrinsic_yaw_pitch_roll():
    arm = Arm.from_config("armctl-4")
    angles = random_angles(arm, np.random.default_rng(3), 200)
    local = arm.group_orientations(angles)
    assert same_rotation(local["shoulder"], wxyz(Rotation.from_euler("ZYX", angles[:, :3]))) < 1e-14
    assert same_rotation(local["elbow"], wxyz(Rotation.from_euler("y", angles[:, 3:]))) < 1e-14


def test_world_group_orientation_is_the_parent_link_times_local(arm):
    angles = random_angles(arm, np.random.default_rng(4), 200)
    world = arm.group_orientations(angles, frame="world")
    links = arm.fk(angles).link_orientations
    for group in arm.groups.values():
        # the group's last link, in the world, is the group's world orientation
        assert same_rotation(world[group.name], links[:, group.joint_indices[-1]]) < 1e-14


def test_bad_angles_are_refused_with_the_shape_and_the_joint_names():
    arm = Arm.from_config("armctl-4")
    with pytest.raises(ShapeError, match=r"angles: expected shape \(\.\.\., 4\) for arm armctl-4 "
                                         r"\(shoulder_yaw, shoulder_pitch, shoulder_roll, elbow_pitch\), "
                                         r"got shape \(3,\)"):
        arm.fk([0, 0, 0])
    with pytest.raises(InputError, match="angles: contains NaN or infinity"):
        arm.fk([0, 0, np.nan, 0])
    with pytest.raises(InputError, match="frame must be one of local, world, got 'base'"):
        arm.group_orientations(np.zeros(4), frame="base")


def test_group_checks_its_fields():
    with pytest.raises(ValueError, match="group g: 2 joints need kind S2, got 'S3'"):
        Group("g", (0, 1), "S3", np.eye(3)[:2])
    with pytest.raises(ValueError, match="group g: a pointing direction is given exactly for S2 groups"):
        Group("g", (0, 1), "S2", np.eye(3)[:2])
    with pytest.raises(ValueError, match=r"group g: joints \(0, 2\) are not contiguous"):
        Group("g", (0, 2), "S2", np.eye(3)[:2], np.array([0, 0, 1.0]))


def test_arm_needs_an_arm_spec():
    with pytest.raises(TypeError, match="Arm needs an ArmSpec, got dict"):
        Arm({})

