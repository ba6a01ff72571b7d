"""Formulas written once for numpy arrays and for the compiled kinematics kernels.

Each is plain Python on numbers: `armctl.rotation` calls it on arrays (a quaternion as its
four component arrays (...)), and `armctl.kinematics.scalar_ops` compiles it with numba
for the kernels (floats, quaternions as 4-tuples). So they use only arithmetic, `math`
constants and numpy ufuncs, which numba compiles for scalars. Nothing here imports numba
or armctl; the kernel cache is named by this file's source too
(`armctl.kinematics.compiled.KERNEL_MODULES`).
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def hamilton(a, b):
    """Hamilton product a·b (b applied first) of quaternions given as components (w, x, y, z).

    a, b: four floats each, or four arrays whose shapes broadcast; returns the product's
    four components (w, x, y, z) in the same form.
    """
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by + ay * bw + az * bx - ax * bz,
            aw * bz + az * bw + ax * by - ay * bx)


def chord_angle(diff_squared, sum_squared):
    """The angle [rad] in [0, π] between unit vectors u, v from |u − v|² and |u + v|².

    2·atan2(|u − v|, |u + v|): accurate near 0 and π, where acos(u·v) loses half the digits.
    """
    return 2.0 * np.arctan2(np.sqrt(diff_squared), np.sqrt(sum_squared))


def wrap(angle):
    """The angle [rad] wrapped to (−π, π]."""
    return math.pi - (math.pi - angle) % TWO_PI
