"""The compiled kernels' building blocks against the plain quaternion algebra, scipy and numpy."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armctl import rotation
from armctl.kinematics.branch_choice import unwrap
from armctl.kinematics.chain import chain_rotations, poses
from armctl.kinematics.compiled import kernel
from armctl.kinematics.scalar_ops import from_frames, quat_angle, rotate

AXES = [np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
        np.array([[0.0, 0.6, 0.8], [1.0, 0.0, 0.0], [0.48, 0.6, -0.64]])]


@pytest.mark.parametrize("axes", AXES)
def test_chain_rotations_are_the_partial_products(axes):
    angles = np.random.default_rng(1).uniform(-7.0, 7.0, size=(5, 4, 3))
    expected = rotation.from_axis_angle(axes[0], angles[..., 0])
    got = chain_rotations(axes, angles)
    np.testing.assert_allclose(got[..., 0, :], expected, atol=1e-15)
    for i in (1, 2):
        expected = rotation.qmul(expected, rotation.from_axis_angle(axes[i], angles[..., i]))
        np.testing.assert_allclose(got[..., i, :], expected, atol=2e-15)
    one = chain_rotations(axes, angles[2, 3])  # a single configuration, shape (3, 4)
    assert one.shape == (3, 4)
    np.testing.assert_array_equal(one, got[2, 3])


def test_poses_chain_the_offsets_through_the_link_rotations():
    rng = np.random.default_rng(2)
    axes, origins, tool = AXES[1], rng.normal(size=(3, 3)), rng.normal(size=3)
    angles = rng.uniform(-4.0, 4.0, size=(6, 3))
    links, positions = poses(axes, origins, tool, angles)
    np.testing.assert_allclose(links, chain_rotations(axes, angles), atol=1e-15)
    offsets = np.concatenate([origins[1:], tool[None]])
    expected = origins[0] + np.cumsum(rotation.rotate(links, offsets), axis=-2)
    np.testing.assert_allclose(positions[:, 0], np.broadcast_to(origins[0], (6, 3)), atol=0)
    np.testing.assert_allclose(positions[:, 1:], expected, atol=1e-14)


@kernel
def _scalar_forms(q, r, v, a, b):
    """rotate, quat_angle and from_frames over rows, for the test below."""
    count = q.shape[0]
    turned, angle, framed = np.empty((count, 3)), np.empty(count), np.empty((count, 4))
    for i in range(count):
        qi = (q[i, 0], q[i, 1], q[i, 2], q[i, 3])
        turned[i, 0], turned[i, 1], turned[i, 2] = rotate(qi, (v[i, 0], v[i, 1], v[i, 2]))
        angle[i] = quat_angle(qi, (r[i, 0], r[i, 1], r[i, 2], r[i, 3]))
        columns = ((a[i, 0, 0], a[i, 1, 0], a[i, 2, 0]), (a[i, 0, 1], a[i, 1, 1], a[i, 2, 1]),
                   (a[i, 0, 2], a[i, 1, 2], a[i, 2, 2]))
        others = ((b[i, 0, 0], b[i, 1, 0], b[i, 2, 0]), (b[i, 0, 1], b[i, 1, 1], b[i, 2, 1]),
                  (b[i, 0, 2], b[i, 1, 2], b[i, 2, 2]))
        framed[i, 0], framed[i, 1], framed[i, 2], framed[i, 3] = from_frames(columns, others)
    return turned, angle, framed


def test_scalar_rotation_forms_match_scipy():
    rng = np.random.default_rng(3)
    q, r = rotation.normalize(rng.normal(size=(2, 2000, 4)))
    q[:10] = r[:10] * np.array([[1.0], [-1.0]] * 5)  # equal rotations, both signs
    r[10:20] = rotation.qmul(q[10:20], rotation.from_axis_angle([0, 0, 1.0], np.pi - 1e-9))  # near π apart
    v = rng.normal(size=(2000, 3))
    a, b = (Rotation.from_quat(rng.normal(size=(2000, 4))).as_matrix() for _ in range(2))
    turned, angle, framed = _scalar_forms(q, r, v, a, b)
    to_scipy = Rotation.from_quat(q, scalar_first=True)
    np.testing.assert_allclose(turned, to_scipy.apply(v), atol=1e-14)
    relative = (Rotation.from_quat(r, scalar_first=True) * to_scipy.inv()).magnitude()
    np.testing.assert_allclose(angle, relative, atol=1e-8)  # scipy's magnitude is only that exact near π
    np.testing.assert_allclose(angle[:10], 0.0, atol=1e-15)
    np.testing.assert_allclose(angle[10:20], np.pi - 1e-9, atol=1e-15)
    expected = Rotation.from_matrix(a @ np.swapaxes(b, -1, -2)).as_quat(scalar_first=True, canonical=True)
    np.testing.assert_allclose(np.where(framed[:, :1] < 0, -framed, framed), expected, atol=1e-14)


def test_unwrap_is_numpy_unwrap_from_previous_then_into_the_limits():
    rng = np.random.default_rng(4)
    steps = rng.normal(scale=0.3, size=(5000, 2, 3))
    steps[rng.integers(0, len(steps), 40)] += 2 * np.pi  # some 2π jumps, in some columns
    wrapped = np.pi - np.mod(np.pi - np.cumsum(steps, axis=0), 2 * np.pi)
    previous = rng.uniform(-3.0, 3.0, size=3)
    wide = np.full(3, 1e9)
    got = wrapped.copy()
    unwrap(got, previous, -wide, wide)
    expected = np.unwrap(np.concatenate([np.broadcast_to(previous, (1, 2, 3)), wrapped]), axis=0)[1:]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert np.max(np.abs(np.diff(got, axis=0))) < np.pi
    # limits that exclude the copy nearest `previous`: the whole path moves by 2π
    lower, upper = previous + 2.0, previous + 2.0 + 2.5 * np.pi
    shifted = wrapped[:1].copy()
    unwrap(shifted, previous, lower, upper)
    first = previous + (np.pi - np.mod(np.pi - (wrapped[0] - previous), 2 * np.pi))
    np.testing.assert_allclose(shifted[0], np.where((first < lower) | (first > upper), first + 2 * np.pi, first))
