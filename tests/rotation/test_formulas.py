"""armctl.rotation.formulas: one copy of each formula, on numpy arrays and compiled in the kernels.

The numpy side (`armctl.rotation`) and the kernels' side (`armctl.kinematics.scalar_ops`)
must give the same numbers: bit for bit where only arithmetic is involved.
"""

import math

import numpy as np

from armctl import rotation
from armctl.kinematics import scalar_ops
from armctl.kinematics.compiled import kernel
from armctl.rotation import formulas
from armctl.rotation.sphere import arc_angle


@kernel
def _kernel_forms(a, b, angles, diff_squared, sum_squared):
    """scalar_ops.qmul, wrap, chord_angle and quat_angle over rows, for the tests below."""
    products, wrapped = np.empty_like(a), np.empty_like(angles)
    chords, rotation_angles = np.empty_like(diff_squared), np.empty(a.shape[0])
    for i in range(a.shape[0]):
        ai, bi = (a[i, 0], a[i, 1], a[i, 2], a[i, 3]), (b[i, 0], b[i, 1], b[i, 2], b[i, 3])
        products[i, 0], products[i, 1], products[i, 2], products[i, 3] = scalar_ops.qmul(ai, bi)
        rotation_angles[i] = scalar_ops.quat_angle(ai, bi)
    for i in range(angles.shape[0]):
        wrapped[i] = scalar_ops.wrap(angles[i])
    for i in range(diff_squared.shape[0]):
        chords[i] = scalar_ops.chord_angle(diff_squared[i], sum_squared[i])
    return products, wrapped, chords, rotation_angles


def _inputs():
    rng = np.random.default_rng(11)
    a, b = rotation.normalize(rng.normal(size=(2, 3000, 4)))
    b[:10] = a[:10] * np.array([[1.0], [-1.0]] * 5)  # equal rotations, both signs
    b[10:20] = rotation.qmul(a[10:20], rotation.from_axis_angle([0, 0, 1.0], np.pi - 1e-9))  # near π apart
    angles = np.concatenate([rng.uniform(-40.0, 40.0, 3000), np.arange(-7, 8) * math.pi,
                             [0.0, -0.0, 1e-300, -1e-300, 1e15, -1e15, np.nextafter(math.pi, 0)]])
    diff, total = a - b, a + b
    return a, b, angles, np.einsum("ij,ij->i", diff, diff), np.einsum("ij,ij->i", total, total)


def test_numpy_and_kernels_share_each_formula_to_the_bit():
    a, b, angles, diff_squared, sum_squared = _inputs()
    products, wrapped, chords, _ = _kernel_forms(a, b, angles, diff_squared, sum_squared)
    np.testing.assert_array_equal(products, rotation.qmul(a, b))
    np.testing.assert_array_equal(wrapped, formulas.wrap(angles))
    assert np.all((-math.pi < wrapped) & (wrapped <= math.pi))
    # numpy's arctan2 may be a vectorised one rather than libm's: equal to the last bit or next to it
    np.testing.assert_array_max_ulp(chords, formulas.chord_angle(diff_squared, sum_squared), maxulp=1)
    np.testing.assert_array_max_ulp(chords, arc_angle(a, b), maxulp=1)


def test_the_kernels_rotation_angle_is_twice_the_4d_angle_of_the_nearer_sign():
    a, b, angles, diff_squared, sum_squared = _inputs()
    *_, rotation_angles = _kernel_forms(a, b, angles, diff_squared, sum_squared)
    np.testing.assert_allclose(rotation_angles, rotation.angle_between(a, b), rtol=1e-15, atol=0)
    np.testing.assert_array_equal(rotation_angles[:10], 0.0)
    np.testing.assert_allclose(rotation_angles[10:20], np.pi - 1e-9, rtol=1e-12)
