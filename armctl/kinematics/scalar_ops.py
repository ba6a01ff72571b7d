"""Scalar 3-vectors and quaternions for the compiled kernels, as tuples of floats.

Vectors are (x, y, z); quaternions (w, x, y, z), Hamilton product, rotation q v q*; angles
[rad]. These are the kernels' building blocks (`armctl.kinematics.group_ik`, `armctl.kinematics.chain`,
`armctl.kinematics.spherical_ik`, `armctl.kinematics.planar_ik`); the array API for users is `armctl.rotation`.
The formulas numpy code uses too (the Hamilton product, `wrap`, the chord angle) are written once in
`armctl.rotation.formulas` and compiled here.
"""

from __future__ import annotations

import math

from armctl.kinematics.compiled import kernel
from armctl.rotation import formulas

qmul = kernel(formulas.hamilton)  # Hamilton product a·b of 4-tuples (b applied first)
wrap = kernel(formulas.wrap)  # an angle [rad] wrapped to (-π, π]
chord_angle = kernel(formulas.chord_angle)  # angle [rad] between unit vectors from |u - v|², |u + v|²


@kernel
def row3(a, i):
    """Row i of an (m, 3) array as a vector."""
    return (a[i, 0], a[i, 1], a[i, 2])


@kernel
def vec3(a):
    """A (3,) array as a vector."""
    return (a[0], a[1], a[2])


@kernel
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@kernel
def combine(c, a, s, b):
    """c a + s b."""
    return (c * a[0] + s * b[0], c * a[1] + s * b[1], c * a[2] + s * b[2])


@kernel
def length(a):
    return math.sqrt(dot(a, a))


@kernel
def unit(a):
    return scale(1.0 / length(a), a)


@kernel
def across(v, direction):
    """The part of v perpendicular to the unit `direction`."""
    return combine(1.0, v, -dot(v, direction), direction)


@kernel
def finite(values):
    """True where every value of the (k,) array is finite."""
    for value in values:
        if not math.isfinite(value):
            return False
    return True


@kernel
def rotate_about(axis, angle, v):
    """v turned by `angle` about the unit `axis` (Rodrigues' formula)."""
    c, s = math.cos(angle), math.sin(angle)
    turned = cross(axis, v)
    along = dot(axis, v) * (1.0 - c)
    return (v[0] * c + turned[0] * s + axis[0] * along, v[1] * c + turned[1] * s + axis[1] * along,
            v[2] * c + turned[2] * s + axis[2] * along)


@kernel
def angle_about(axis, v, w):
    """The angle of the rotation about the unit `axis` that turns v towards w (Paden–Kahan
    subproblem 1 on directions): between their parts perpendicular to the axis; 0 where one vanishes."""
    v_perp, w_perp = across(v, axis), across(w, axis)
    return math.atan2(dot(axis, cross(v_perp, w_perp)), dot(v_perp, w_perp))


@kernel
def conj(q):
    return (q[0], -q[1], -q[2], -q[3])


@kernel
def axis_angle(axis, angle):
    """The rotation by `angle` about the unit `axis`."""
    s = math.sin(0.5 * angle)
    return (math.cos(0.5 * angle), s * axis[0], s * axis[1], s * axis[2])


@kernel
def rotate(q, v):
    """q v q* for a unit quaternion q: v + 2w (u × v) + 2 u × (u × v), u the vector part."""
    u = (q[1], q[2], q[3])
    t = scale(2.0, cross(u, v))
    return add(add(v, scale(q[0], t)), cross(u, t))


@kernel
def from_frames(a, b):
    """The unit quaternion (w >= 0) of the rotation A Bᵀ, for right-handed orthonormal frames given
    as their column triples a = (a1, a2, a3), b = (b1, b2, b3): the rotation taking b_i to a_i.
    Shepperd's method: of the four pivots the largest, so it stays exact near every angle."""
    m00, m01, m02 = (a[0][0] * b[0][0] + a[1][0] * b[1][0] + a[2][0] * b[2][0],
                     a[0][0] * b[0][1] + a[1][0] * b[1][1] + a[2][0] * b[2][1],
                     a[0][0] * b[0][2] + a[1][0] * b[1][2] + a[2][0] * b[2][2])
    m10, m11, m12 = (a[0][1] * b[0][0] + a[1][1] * b[1][0] + a[2][1] * b[2][0],
                     a[0][1] * b[0][1] + a[1][1] * b[1][1] + a[2][1] * b[2][1],
                     a[0][1] * b[0][2] + a[1][1] * b[1][2] + a[2][1] * b[2][2])
    m20, m21, m22 = (a[0][2] * b[0][0] + a[1][2] * b[1][0] + a[2][2] * b[2][0],
                     a[0][2] * b[0][1] + a[1][2] * b[1][1] + a[2][2] * b[2][1],
                     a[0][2] * b[0][2] + a[1][2] * b[1][2] + a[2][2] * b[2][2])
    trace = m00 + m11 + m22
    zx, xz, yx = m21 - m12, m02 - m20, m10 - m01
    sxy, sxz, syz = m01 + m10, m02 + m20, m12 + m21
    if trace >= m00 and trace >= m11 and trace >= m22:
        q = (1.0 + trace, zx, xz, yx)
    elif m00 >= m11 and m00 >= m22:
        q = (zx, 1.0 + m00 - m11 - m22, sxy, sxz)
    elif m11 >= m22:
        q = (xz, sxy, 1.0 - m00 + m11 - m22, syz)
    else:
        q = (yx, sxz, syz, 1.0 - m00 - m11 + m22)
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[0] < 0.0:
        n = -n
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


@kernel
def unit3(v):
    """v scaled to unit length and True, or v and False where it is zero or not finite."""
    for i in range(3):
        if not math.isfinite(v[i]):
            return v, False
    s = max(abs(v[0]), abs(v[1]), abs(v[2]))
    if s == 0.0:
        return v, False
    return unit((v[0] / s, v[1] / s, v[2] / s)), True


@kernel
def unit4(q):
    """q scaled to unit length and True, or q and False where it is zero or not finite
    (scaled by its largest component first, so no finite quaternion over- or underflows)."""
    for i in range(4):
        if not math.isfinite(q[i]):
            return q, False
    s = max(abs(q[0]), abs(q[1]), abs(q[2]), abs(q[3]))
    if s == 0.0:
        return q, False
    a = (q[0] / s, q[1] / s, q[2] / s, q[3] / s)
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3])
    return (a[0] / n, a[1] / n, a[2] / n, a[3] / n), True


@kernel
def quat_angle(q, r):
    """The angle [rad] in [0, π] of the rotation taking unit q to unit r: twice the 4-D angle
    between q and the nearer of ±r, 4·atan2(|q - r|, |q + r|), accurate near 0 and π."""
    if q[0] * r[0] + q[1] * r[1] + q[2] * r[2] + q[3] * r[3] < 0.0:
        r = (-r[0], -r[1], -r[2], -r[3])
    d = (q[0] - r[0], q[1] - r[1], q[2] - r[2], q[3] - r[3])
    s = (q[0] + r[0], q[1] + r[1], q[2] + r[2], q[3] + r[3])
    return 2.0 * chord_angle(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + d[3] * d[3],
                             s[0] * s[0] + s[1] * s[1] + s[2] * s[2] + s[3] * s[3])


@kernel
def chain(axes, angles, first, count):
    """The rotation q(a_i, θ_i)·… for joints i = first .. first + count - 1 of axes (n, 3), angles (n,)."""
    q = (1.0, 0.0, 0.0, 0.0)
    for i in range(first, first + count):
        q = qmul(q, axis_angle(row3(axes, i), angles[i]))
    return q
