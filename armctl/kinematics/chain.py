"""Forward kinematics of a serial chain, compiled: link orientations and joint positions.

Joint i sits at origins[i] in its parent link's frame and turns its child link i about
axes[i] (parent frame); at zero angles every link frame is parallel to the base (world)
frame, so link i's world orientation is q(a1, θ1)·…·q(ai, θi). Joint i + 1 (or, after the
last joint, the tool point) sits at a fixed offset in link i's frame. Lengths [m], angles
[rad], quaternions (w, x, y, z). The wrappers take any leading axes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from armctl.kinematics.compiled import kernel
from armctl.kinematics.scalar_ops import add, axis_angle, qmul, rotate, row3, vec3


class ArmGeometry(NamedTuple):
    """An arm's fixed geometry and joint limits, as the IK kernels take it (built once per Arm)."""

    axes: np.ndarray  # (n, 3) unit joint axes, each in its parent link's frame
    origins: np.ndarray  # (n, 3) [m] joint i in link i - 1's frame (joint 0: in the base frame)
    tool: np.ndarray  # (3,) [m] the tool point in the last link's frame
    lower: np.ndarray  # (n,) [rad] joint limits
    upper: np.ndarray  # (n,) [rad]


@kernel
def pose_into(axes, origins, tool, angles, count, orientations, positions):
    """The first `count` links of one configuration angles (n,): orientations (count, 4) of links
    0 .. count-1 and positions (count + 1, 3) of joints 0 .. count (joint n: the tool), in place."""
    n = axes.shape[0]
    q, p = (1.0, 0.0, 0.0, 0.0), vec3(origins[0])
    positions[0, 0], positions[0, 1], positions[0, 2] = p
    for i in range(count):
        q = qmul(q, axis_angle(row3(axes, i), angles[i]))
        p = add(p, rotate(q, row3(origins, i + 1) if i + 1 < n else vec3(tool)))
        orientations[i, 0], orientations[i, 1], orientations[i, 2], orientations[i, 3] = q
        positions[i + 1, 0], positions[i + 1, 1], positions[i + 1, 2] = p


@kernel
def joint_position(arm, angles, index):
    """World position [m] of joint `index` (`n`: the tool) of an `ArmGeometry` for one
    configuration angles (n,)."""
    positions = np.empty((index + 1, 3))
    pose_into(arm.axes, arm.origins, arm.tool, angles, index, np.empty((max(index, 1), 4)), positions)
    return vec3(positions[index])


@kernel
def _poses(axes, origins, tool, angles):
    samples, n = angles.shape
    orientations, positions = np.empty((samples, n, 4)), np.empty((samples, n + 1, 3))
    for s in range(samples):
        pose_into(axes, origins, tool, angles[s], n, orientations[s], positions[s])
    return orientations, positions


def poses(axes: np.ndarray, origins: np.ndarray, tool: np.ndarray, angles: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """Link orientations (..., n, 4) and positions (..., n + 1, 3) [m] of joints 1..n and the tool,
    for angles (..., n) [rad]."""
    angles = np.asarray(angles, dtype=float)
    orientations, positions = _poses(axes, origins, tool, np.ascontiguousarray(angles.reshape(-1, angles.shape[-1])))
    return (orientations.reshape(angles.shape + (4,)), positions.reshape(angles.shape[:-1] + positions.shape[-2:]))


@kernel
def _chain_rotations(axes, angles):
    samples, k = angles.shape
    out = np.empty((samples, k, 4))
    for s in range(samples):
        q = (1.0, 0.0, 0.0, 0.0)
        for i in range(k):
            q = qmul(q, axis_angle(row3(axes, i), angles[s, i]))
            out[s, i, 0], out[s, i, 1], out[s, i, 2], out[s, i, 3] = q
    return out


def chain_rotations(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(..., k, 4) every partial product q(a1, θ1)·…·q(ai, θi), i = 1..k, of joints with unit axes
    (k, 3) at angles (..., k) [rad]."""
    angles = np.asarray(angles, dtype=float)
    out = _chain_rotations(np.asarray(axes, dtype=float), np.ascontiguousarray(angles.reshape(-1, angles.shape[-1])))
    return out.reshape(angles.shape + (4,))


def chain_rotation(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(..., 4) rotation q(a1, θ1)·…·q(ak, θk) of joints with unit axes (k, 3) at angles (..., k) [rad]."""
    return chain_rotations(axes, angles)[..., -1, :]
