"""Conversions between quaternions (..., 4) (w, x, y, z) and other rotation forms.

Axis and angle, rotation vectors (axis · angle [rad]), the smallest rotation between two
directions, and rotation matrices (..., 3, 3) with R v = q v q*. Euler angles are in
`armctl.rotation.euler`.
"""

from __future__ import annotations

import numpy as np

from armctl.errors import InputError, ShapeError
from armctl.rotation.algebra import qexp, qlog
from armctl.rotation.checks import as_array, as_real, broadcast_shapes, length, unit, unit_rows

ROTATION_TOLERANCE = 1e-3  # how far RᵀR may be from I in `from_matrix` (a matrix typed to 4 decimals is ~2e-4 off)


def from_axis_angle(axis, angle) -> np.ndarray:
    """(cos(α/2), u sin(α/2)) from axes (..., 3) (normalised) and angles (...) [rad]."""
    axis = as_array(axis, 3, "axis")
    angle = as_real(angle, "angle")
    broadcast_shapes(("axis", axis.shape[:-1]), ("angle", angle.shape))
    direction = unit_rows(axis, "axis", "a zero vector has no direction")
    half = 0.5 * angle
    return np.concatenate(
        [np.broadcast_to(np.cos(half)[..., None], np.broadcast_shapes(half.shape, direction.shape[:-1]) + (1,)),
         direction * np.sin(half)[..., None]], axis=-1)


def to_axis_angle(q) -> tuple[np.ndarray, np.ndarray]:
    """Unit axes (..., 3) and angles (...) in [0, π] [rad]; the identity gives axis x."""
    rotvec = to_rotvec(q)
    angle = length(rotvec)
    axis = np.divide(rotvec, angle[..., None], out=np.zeros_like(rotvec), where=angle[..., None] > 0)
    axis[..., 0] = np.where(angle > 0, axis[..., 0], 1.0)
    return axis, angle


def from_rotvec(rotvec) -> np.ndarray:
    """Quaternions from rotation vectors (..., 3) = axis · angle [rad]."""
    rotvec = as_array(rotvec, 3, "rotvec")
    return qexp(np.concatenate([np.zeros(rotvec.shape[:-1] + (1,)), 0.5 * rotvec], axis=-1))


def to_rotvec(q) -> np.ndarray:
    """Rotation vectors (..., 3) = axis · angle with angle in [0, π] [rad]."""
    q = unit(q)
    q = np.where(q[..., :1] < 0, -q, q)  # the shorter of the two angles
    return 2.0 * qlog(q)[..., 1:]


def from_two_vectors(a, b) -> np.ndarray:
    """The smallest rotation (..., 4) turning directions a into b (..., 3, normalised first).

    q = (1 + a·b, a × b) normalised: the rotation by the angle between them about a × b.
    Opposite directions have no unique smallest rotation: a half turn about an axis
    perpendicular to a is taken.
    """
    a, b = as_array(a, 3, "a"), as_array(b, 3, "b")
    broadcast_shapes(("a", a.shape[:-1]), ("b", b.shape[:-1]))
    a, b = np.broadcast_arrays(unit_rows(a, "a", "a zero vector has no direction"),
                               unit_rows(b, "b", "a zero vector has no direction"))
    q = np.concatenate([1.0 + np.einsum("...i,...i->...", a, b)[..., None], np.cross(a, b)], axis=-1)
    opposite = q[..., 0] < 1e-12
    if opposite.any():  # a × (the basis axis least along a) is perpendicular to a
        least = np.eye(3)[np.argmin(np.abs(a), axis=-1)]
        half_turn = np.concatenate([np.zeros(opposite.shape + (1,)), np.cross(a, least)], axis=-1)
        q = np.where(opposite[..., None], half_turn, q)
    return q / length(q)[..., None]


def to_matrix(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of q (normalised first): R v = q v q*."""
    q = unit(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    m[..., 2, 0], m[..., 2, 1], m[..., 2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return m


def from_matrix(matrix) -> np.ndarray:
    """Unit quaternions (w ≥ 0) from rotation matrices (..., 3, 3) (Shepperd's method).

    A matrix within ROTATION_TOLERANCE of orthonormal (RᵀR − I, largest entry) gives the
    quaternion of its nearest rotation to first order; the result is always unit. Others, and
    reflections (det < 0), raise InputError.
    """
    m = as_real(matrix, "matrix")
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise ShapeError(f"matrix: expected shape (..., 3, 3), got shape {m.shape}")
    _check_rotation(m)
    d0, d1, d2 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = d0 + d1 + d2
    # four candidates, each exact where its pivot (4w², 4x², 4y², 4z²) is largest
    zx, xz = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0]  # the antisymmetric part
    yx = m[..., 1, 0] - m[..., 0, 1]
    sxy, sxz, syz = m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1]
    cand = np.empty(m.shape[:-2] + (4, 4))
    cand[..., 0, 0], cand[..., 0, 1], cand[..., 0, 2], cand[..., 0, 3] = 1 + trace, zx, xz, yx
    cand[..., 1, 0], cand[..., 1, 1], cand[..., 1, 2], cand[..., 1, 3] = zx, 1 + d0 - d1 - d2, sxy, sxz
    cand[..., 2, 0], cand[..., 2, 1], cand[..., 2, 2], cand[..., 2, 3] = xz, sxy, 1 - d0 + d1 - d2, syz
    cand[..., 3, 0], cand[..., 3, 1], cand[..., 3, 2], cand[..., 3, 3] = yx, sxz, syz, 1 - d0 - d1 + d2
    pivots = np.empty(m.shape[:-2] + (4,))
    pivots[..., 0], pivots[..., 1], pivots[..., 2], pivots[..., 3] = trace, d0, d1, d2
    pivot = np.argmax(pivots, axis=-1)
    q = np.take_along_axis(cand, pivot[..., None, None], axis=-2)[..., 0, :]
    q = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    return np.where(q[..., :1] < 0, -q, q)


def _check_rotation(m: np.ndarray) -> None:
    """InputError unless every matrix (..., 3, 3) is a rotation within ROTATION_TOLERANCE."""
    with np.errstate(over="ignore", invalid="ignore"):
        off = np.abs(np.swapaxes(m, -1, -2) @ m - np.eye(3)).max(axis=(-2, -1))
    worst = float(np.max(np.where(np.isfinite(off), off, np.inf))) if off.size else 0.0
    if worst > ROTATION_TOLERANCE:
        raise InputError(f"matrix: not a rotation matrix: RᵀR differs from the identity by up to {worst:.3g} "
                         f"(at most {ROTATION_TOLERANCE:g})")
    det = np.linalg.det(m)
    if det.size and det.min() < 0:
        raise InputError(f"matrix: a reflection (determinant {det.min():.3g}), not a rotation")
