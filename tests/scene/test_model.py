"""armctl.kinematics.arm FK agrees with MuJoCo's own kinematics of the generated model (every preset)."""

from __future__ import annotations

import numpy as np
import pytest

from armctl.config.arm import ArmSpec, JointSpec, ServoSpec
from armctl.scene.model import mujoco_fk
from armctl.kinematics.arm import Arm

PRESETS = ("armctl-4", "armctl-6", "openmanipulator-x")
SAMPLES = 1000


def rotation_gap(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Angle [rad] between unit quaternions, sign-blind, accurate near 0: 4·asin(|q0 ∓ q1| / 2)."""
    q1 = np.where(np.einsum("...i,...i->...", q0, q1)[..., None] < 0, -q1, q1)
    return 4.0 * np.arcsin(np.clip(np.linalg.norm(q0 - q1, axis=-1) / 2.0, 0.0, 1.0))


def skewed_spec() -> ArmSpec:
    """Oblique axes and offsets in every direction, to catch frame mix-ups the presets hide."""
    rows = [("a", "shoulder", [0.1, 0.2, 1], [0.01, -0.02, 0.07]), ("b", "shoulder", [0, 1, 0.3], [0.02, 0.01, 0]),
            ("c", "elbow", [1, -0.4, 0.2], [0.1, 0.03, -0.02]), ("d", "wrist", [0.3, 1, -0.5], [0.05, -0.01, 0.04])]
    return ArmSpec(name="skewed", tool=np.array([0.04, 0.02, -0.03]), joints=tuple(
        JointSpec(name=n, group=g, axis=np.array(a, float), origin=np.array(o, float), limits=(-3.0, 3.0),
                  max_velocity=3.0, servo=ServoSpec(id=i + 1, model="XM430-W350"))
        for i, (n, g, a, o) in enumerate(rows)))


@pytest.mark.parametrize("name", (*PRESETS, "skewed"))
def test_fk_equals_mujoco_bodies_and_tool_site(name):
    arm = Arm.from_config(skewed_spec() if name == "skewed" else name)
    # beyond the limits too: FK is geometry, and MuJoCo's kinematics ignores joint ranges
    angles = np.random.default_rng(7).uniform(-np.pi, np.pi, size=(SAMPLES, arm.n))
    reference = mujoco_fk(arm.spec, angles)
    pose = arm.fk(angles)
    positions = np.concatenate([pose.link_positions, pose.tool_position[:, None]], axis=1)
    quats = np.concatenate([pose.link_orientations, pose.tool_orientation[:, None]], axis=1)
    assert np.max(np.abs(positions - reference.positions)) <= 1e-9
    assert np.max(rotation_gap(quats, reference.quats)) <= 1e-9


def test_the_comparison_sees_a_wrong_joint():
    arm = Arm.from_config("armctl-4")
    angles = np.random.default_rng(8).uniform(-1, 1, size=(20, arm.n))
    reference = mujoco_fk(arm.spec, angles)
    shifted = arm.fk(angles + np.array([0, 0, 1e-6, 0]))
    assert np.max(rotation_gap(shifted.tool_orientation, reference.quats[:, -1])) > 1e-7
