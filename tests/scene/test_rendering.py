"""The camera that frames an arm: every point of the arm in every pose inside its field of view,
for the presets and for an arm three times as long (which the scene's fixed camera loses)."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from armctl.config import load_arm
from armctl.scene.model import build_model, mujoco_fk
from armctl.scene.rendering import framing_camera, reach

ASPECT = 640 / 480  # the widest picture the views draw is 4:3


def stretched(name: str, factor: float):
    spec = load_arm(name)
    joints = tuple(dataclasses.replace(j, origin=np.asarray(j.origin) * factor) for j in spec.joints)
    return dataclasses.replace(spec, name=f"{name} x{factor:g}", joints=joints, tool=np.asarray(spec.tool) * factor)


def in_view(model, camera, points: np.ndarray) -> np.ndarray:
    """(N,) bool: points (N, 3) inside the camera's frustum, as MuJoCo's own scene places that camera."""
    data = mujoco.MjData(model)
    scene = mujoco.MjvScene(model, maxgeom=1000)
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, camera, mujoco.mjtCatBit.mjCAT_ALL, scene)
    eye = scene.camera[0]
    position, forward, up = np.array(eye.pos), np.array(eye.forward), np.array(eye.up)
    right = np.cross(forward, up)
    v = points - position
    depth = v @ forward
    half = math.radians(model.vis.global_.fovy) / 2
    return (depth > 0) & (np.abs(v @ up) < depth * math.tan(half)) & (np.abs(v @ right) < depth * math.tan(half) * ASPECT)


@pytest.mark.parametrize("spec", [load_arm("armctl-4"), load_arm("armctl-6"), load_arm("openmanipulator-x"),
                                  stretched("armctl-4", 3.0)], ids=lambda s: s.name)
def test_every_pose_of_the_arm_is_in_view(spec):
    rng = np.random.default_rng(3)
    lower, upper = np.array([j.limits for j in spec.joints]).T
    angles = rng.uniform(lower, upper, size=(300, len(spec.joints)))
    points = mujoco_fk(spec, angles).positions.reshape(-1, 3)
    assert np.linalg.norm(points - spec.joints[0].origin, axis=1).max() <= reach(spec)
    model = build_model(spec)
    assert in_view(model, framing_camera(model, spec), points).all()


def test_the_scene_s_fixed_camera_loses_a_longer_arm():
    spec = stretched("armctl-4", 3.0)
    model = build_model(spec)
    overview = mujoco.MjvCamera()
    overview.type, overview.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, model.camera("overview").id
    rng = np.random.default_rng(3)
    lower, upper = np.array([j.limits for j in spec.joints]).T
    points = mujoco_fk(spec, rng.uniform(lower, upper, size=(300, len(spec.joints)))).positions.reshape(-1, 3)
    assert not in_view(model, overview, points).all()
