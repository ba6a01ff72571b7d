"""Quaternion algebra, conversions and slerp — the seed paper's math.

Quaternions are arrays of shape (..., 4) in (w, x, y, z) order, Q = w + ix + jy + kz.
Every function broadcasts over leading axes. Angles are radians. Rotation of a vector
v by a unit quaternion q is q v q*; ``qmul(a, b)`` is the Hamilton product a·b, so b
is applied first. q and -q are the same rotation.
"""

from __future__ import annotations

import warnings

import numpy as np

from armctl.errors import GimbalLockWarning, InputError, QuaternionError, ShapeError
from armctl.rotation.checks import as_array, as_quaternion, broadcast_shapes, length, unit
from armctl.rotation.geometric import arc, geometric_slerp

__all__ = [
    "qmul", "conj", "inv", "norm", "normalize", "rotate", "qexp", "qlog", "qpow",
    "relative", "canonicalize", "from_axis_angle", "to_axis_angle", "from_rotvec",
    "to_rotvec", "from_two_vectors", "from_euler", "to_euler", "from_matrix", "to_matrix", "angle_between",
    "slerp", "SLERP_FORMS", "EULER_SEQUENCES", "IDENTITY",
]

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
IDENTITY.flags.writeable = False  # shared: a caller writing into it would change it for all
_AXES = {"x": 0, "y": 1, "z": 2}
_NAMED_SEQUENCES = {"azimuth-elevation-roll": "ZXY"}  # the seed's q_z(azimuth) q_x(elevation) q_y(roll)
EULER_SEQUENCES = tuple(
    s for case in (str.upper, str.lower)
    for s in (case(a + b + c) for a in "xyz" for b in "xyz" for c in "xyz")
    if s[0] != s[1] and s[1] != s[2]
) + tuple(_NAMED_SEQUENCES)
_GIMBAL_TOLERANCE = 1e-7  # [rad] distance of the middle angle from a singularity


# --- algebra ---------------------------------------------------------------------------

def qmul(a, b) -> np.ndarray:
    """Hamilton product a·b of (..., 4) quaternions (b applied first)."""
    a, b = as_quaternion(a, "a"), as_quaternion(b, "b")
    broadcast_shapes(("a", a.shape[:-1]), ("b", b.shape[:-1]))
    return _hamilton(a, b)


def _hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    w = aw * bw - ax * bx - ay * by - az * bz
    out = np.empty(np.shape(w) + (4,))  # written component by component
    out[..., 0] = w
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by + ay * bw + az * bx - ax * bz
    out[..., 3] = aw * bz + az * bw + ax * by - ay * bx
    return out


def conj(q) -> np.ndarray:
    """Conjugate q* = w - ix - jy - kz."""
    return as_quaternion(q) * np.array([1.0, -1.0, -1.0, -1.0])


def norm(q) -> np.ndarray:
    """N(q) = sqrt(q* q), shape (...)."""
    return length(as_quaternion(q))


def normalize(q) -> np.ndarray:
    """q / N(q); a zero quaternion raises QuaternionError."""
    return unit(q)


def inv(q) -> np.ndarray:
    """Inverse q* / N(q)^2; equals q* for unit q."""
    q = as_quaternion(q)
    n = length(q)[..., None]
    if (n == 0).any():
        raise QuaternionError("quaternion: a zero quaternion has no inverse")
    return conj(q) / n / n  # not / n², which over- or underflows first


def rotate(q, v) -> np.ndarray:
    """Rotate vectors v (..., 3) by q (..., 4) (normalised first): q v q*."""
    q = unit(q)
    v = as_array(v, 3, "v")
    broadcast_shapes(("q", q.shape[:-1]), ("v", v.shape[:-1]))
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def qexp(q) -> np.ndarray:
    """Exponential e^q = e^w (cos|v|, v/|v| sin|v|) of any quaternion (..., 4)."""
    q = as_quaternion(q)
    v = q[..., 1:]
    theta = length(v)
    scale = np.exp(q[..., 0])
    return scale[..., None] * np.concatenate(
        [np.cos(theta)[..., None], v * np.sinc(theta / np.pi)[..., None]], axis=-1)


def qlog(q) -> np.ndarray:
    """Logarithm (log|q|, u·atan2(|v|, w)); pure (0, u·α/2) for a unit q of angle α.

    For q = -|q| (a rotation by 2π) the axis is undefined and x is taken.
    """
    q = as_quaternion(q)
    n = norm(q)
    if (n == 0).any():
        raise QuaternionError("quaternion: the logarithm of zero is undefined")
    v = q[..., 1:]
    s = length(v)
    half = np.arctan2(s, q[..., 0])  # angle of q from the real axis, [0, pi]
    # half / s without dividing by a tiny s: half = atan2(s, w), s/|q| = sin(half)
    factor = np.divide(half, s, out=np.array(1.0 / n), where=s > 0)  # 0-d array for one q
    vec = v * factor[..., None]
    undefined = (s == 0) & (q[..., 0] < 0)
    if undefined.any():
        vec = np.where(undefined[..., None], np.array([np.pi, 0.0, 0.0]), vec)
    return np.concatenate([np.log(n)[..., None], vec], axis=-1)


def qpow(q, t) -> np.ndarray:
    """Fractional power q^t = exp(t log q) of a unit q: the rotation scaled to t times its angle."""
    q = unit(q)
    t = np.asarray(t, dtype=float)
    broadcast_shapes(("q", q.shape[:-1]), ("t", t.shape))
    return qexp(t[..., None] * qlog(q))


def relative(q0, q1, frame: str = "global") -> np.ndarray:
    """Rotation from q0 to q1: global frame q1·q0⁻¹ (left-applied), local q0⁻¹·q1 (right-applied)."""
    q0, q1 = unit(q0, "q0"), unit(q1, "q1")
    broadcast_shapes(("q0", q0.shape[:-1]), ("q1", q1.shape[:-1]))
    if frame == "global":
        return _hamilton(q1, conj(q0))
    if frame == "local":
        return _hamilton(conj(q0), q1)
    raise InputError(f"frame must be 'global' or 'local', got {frame!r}")


def canonicalize(qs) -> np.ndarray:
    """Flip signs along the sequence axis (-2) so neighbours are within 90° in 4-D.

    qs: (..., n, 4). The first quaternion keeps its sign. Each rotation is unchanged
    (q and -q are the same); consecutive 3-D rotations then differ by at most 180°.
    """
    qs = as_quaternion(qs, "qs")
    if qs.ndim < 2:
        raise ShapeError(f"qs: expected a sequence of shape (..., n, 4), got shape {qs.shape}")
    dots = np.einsum("...i,...i->...", qs[..., 1:, :], qs[..., :-1, :])
    flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=-1)
    out = qs.copy()
    out[..., 1:, :] *= flips[..., None]
    return out


# --- conversions -----------------------------------------------------------------------

def from_axis_angle(axis, angle) -> np.ndarray:
    """(cos(α/2), u sin(α/2)) from axes (..., 3) (normalised) and angles (...) [rad]."""
    axis = as_array(axis, 3, "axis")
    angle = np.asarray(angle, dtype=float)
    broadcast_shapes(("axis", axis.shape[:-1]), ("angle", angle.shape))
    size = length(axis)
    if (size == 0).any():
        raise ShapeError("axis: a zero vector has no direction")
    half = 0.5 * angle
    return np.concatenate(
        [np.broadcast_to(np.cos(half)[..., None], np.broadcast_shapes(half.shape, size.shape) + (1,)),
         axis * (np.sin(half) / size)[..., None]], axis=-1)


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
    la, lb = length(a), length(b)
    if (la == 0).any() or (lb == 0).any():
        raise InputError("a, b: a zero vector has no direction")
    a, b = np.broadcast_arrays(a / la[..., None], b / lb[..., None])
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

    A matrix that is not exactly orthonormal gives the quaternion of its nearest
    rotation to first order; the result is always unit.
    """
    m = np.asarray(matrix, dtype=float)
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise ShapeError(f"matrix: expected shape (..., 3, 3), got shape {m.shape}")
    if not np.isfinite(m).all():
        raise InputError("matrix: contains NaN or infinity")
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


def _sequence(seq: str) -> tuple[tuple[int, int, int], bool]:
    """Axis indices in application order for intrinsic use, and whether seq is extrinsic."""
    seq = _NAMED_SEQUENCES.get(seq, seq)
    if (len(seq) != 3 or not (seq.isupper() or seq.islower()) or any(c not in "xyz" for c in seq.lower())
            or seq[0].lower() == seq[1].lower() or seq[1].lower() == seq[2].lower()):
        raise InputError(
            f"Euler sequence {seq!r} not understood: expected 3 axes from xyz, no axis twice in a row, "
            "upper case for intrinsic (e.g. 'ZYX'), lower case for extrinsic (e.g. 'xyz'), "
            "or 'azimuth-elevation-roll'")
    return tuple(_AXES[c] for c in seq.lower()), seq.islower()


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(0.5 * angle)
    q[..., 1 + axis] = np.sin(0.5 * angle)
    return q


def from_euler(angles, seq: str) -> np.ndarray:
    """Quaternions from Euler angles (..., 3) [rad] in scipy's naming of `seq`.

    Upper case = intrinsic (rotations about the moving body axes, first angle first):
    q = q_a(θ1) q_b(θ2) q_c(θ3). Lower case = extrinsic (fixed axes): q = q_c(θ3) q_b(θ2) q_a(θ1).
    """
    axes, extrinsic = _sequence(seq)
    angles = as_array(angles, 3, "angles")
    parts = [_elementary(a, angles[..., i]) for i, a in enumerate(axes)]
    if extrinsic:
        parts.reverse()
    return _hamilton(_hamilton(parts[0], parts[1]), parts[2])


def to_euler(q, seq: str) -> np.ndarray:
    """Euler angles (..., 3) [rad] of q in `seq` (see `from_euler`).

    First and third angles in (-π, π]; the middle one in [0, π] for proper Euler
    sequences (e.g. 'ZXZ'), in [-π/2, π/2] for Tait-Bryan ones. At a singularity
    (gimbal lock) only the sum or difference of the outer angles is defined: the
    third angle is set to 0 and a GimbalLockWarning is issued.
    """
    axes, extrinsic = _sequence(seq)
    q = unit(q)
    if extrinsic:  # extrinsic a-b-c with angles (θ1, θ2, θ3) is intrinsic c-b-a with (θ3, θ2, θ1)
        axes = axes[::-1]
    i, j, k = axes
    symmetric = i == k
    if symmetric:
        k = 3 - i - j
    eps = (i - j) * (j - k) * (k - i) / 2  # Levi-Civita sign of (i, j, k)
    w, vi, vj, vk = q[..., 0], q[..., 1 + i], q[..., 1 + j], q[..., 1 + k]
    if not symmetric:  # q·e_j(90°) turns the Tait-Bryan i-j-k into the proper sequence i-j-i
        w, vi, vj, vk = w - vj, vi - eps * vk, vj + w, vk + eps * vi
    a, b, c, d = w, vi, vj, eps * vk
    middle = 2.0 * np.arctan2(np.hypot(c, d), np.hypot(a, b))  # [0, π]
    half_sum, half_diff = np.arctan2(b, a), np.arctan2(d, c)
    first, third = half_sum + half_diff, half_sum - half_diff

    near_zero = np.abs(middle) <= _GIMBAL_TOLERANCE
    near_pi = np.abs(middle - np.pi) <= _GIMBAL_TOLERANCE
    locked = near_zero | near_pi
    if locked.any():
        warnings.warn(
            f"gimbal lock in Euler sequence {seq!r}: the middle angle is at a singularity, so only the "
            "sum or difference of the outer angles is defined; the third angle was set to 0",
            GimbalLockWarning, stacklevel=2)
        defined = np.where(near_zero, 2.0 * half_sum, 2.0 * half_diff)
        if extrinsic:  # the output's third angle is the intrinsic first one
            first = np.where(locked, 0.0, first)
            third = np.where(near_zero, defined, np.where(near_pi, -defined, third))
        else:
            first = np.where(locked, defined, first)
            third = np.where(locked, 0.0, third)
    if not symmetric:
        third = -eps * third
        middle = middle - 0.5 * np.pi
    out = np.stack([_wrap(first), middle, _wrap(third)], axis=-1)
    return out[..., ::-1].copy() if extrinsic else out


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-π, π]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


# --- distance and interpolation --------------------------------------------------------

def _near_side(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """q1, negated where its 4-D dot product with q0 is negative (the same rotation, closer to q0)."""
    return np.where(np.einsum("...i,...i->...", q0, q1)[..., None] < 0, -q1, q1)


def angle_between(q0, q1) -> np.ndarray:
    """Angle [rad] in [0, π] of the rotation that takes orientation q0 to q1."""
    q0, q1 = unit(q0, "q0"), unit(q1, "q1")
    broadcast_shapes(("q0", q0.shape[:-1]), ("q1", q1.shape[:-1]))
    return 2.0 * arc(q0, _near_side(q0, q1))


SLERP_FORMS = ("geometric", "local", "local-reverse", "global", "global-reverse")


def slerp(q0, q1, t, *, shortest: bool = True, form: str = "geometric") -> np.ndarray:
    """Spherical linear interpolation from q0 (t = 0) to q1 (t = 1) at constant angular speed.

    q0, q1: (..., 4), normalised first; t: scalar or array. The result has the broadcast
    shape of q0[..., :], q1 and t[..., None]. With `shortest` (default) q1 is negated when
    the 4-D dot product is negative, so the path is the shorter great arc (≤ 180° in 3-D).
    `form` picks one of the seed's equal expressions (they agree to rounding):

    - "geometric": sin((1-t)Ω)/sin Ω · q0 + sin(tΩ)/sin Ω · q1, Ω the 4-D angle
      (Ω from chord lengths where q0 and q1 are close, so it keeps full precision near
      0; at Ω = 0 the result is q0). The fast form, for large batches.
    - "local": q0 (q0⁻¹ q1)^t            - "local-reverse": q1 (q1⁻¹ q0)^(1-t)
    - "global": (q1 q0⁻¹)^t q0           - "global-reverse": (q0 q1⁻¹)^(1-t) q1
    """
    if form not in SLERP_FORMS:
        raise InputError(f"slerp form must be one of {', '.join(SLERP_FORMS)}; got {form!r}")
    # finiteness and zero norms are checked row by row on the way (cheaply, from the norms)
    q0, q1 = as_array(q0, 4, "q0", finite=False), as_array(q1, 4, "q1", finite=False)
    t = np.asarray(t, dtype=float)
    shape = broadcast_shapes(("q0", q0.shape[:-1]), ("q1", q1.shape[:-1]), ("t", t.shape))
    low, high = (t.min(), t.max()) if t.size else (0.0, 1.0)
    if not (np.isfinite(low) and np.isfinite(high)):
        raise InputError("t: contains NaN or infinity")
    if form == "geometric":
        out = geometric_slerp(q0, q1, t, shape, shortest)
        # within the shorter arc the result is unit to 3 ulp; beyond it (larger coefficients) not
        return out if shortest and 0.0 <= low and high <= 1.0 else out / length(out)[..., None]
    q0, q1 = unit(q0, "q0"), unit(q1, "q1")
    if shortest:
        q1 = _near_side(q0, q1)
    if form == "local":
        out = _hamilton(q0, qpow(_hamilton(conj(q0), q1), t))
    elif form == "local-reverse":
        out = _hamilton(q1, qpow(_hamilton(conj(q1), q0), 1.0 - t))
    elif form == "global":
        out = _hamilton(qpow(_hamilton(q1, conj(q0)), t), q0)
    else:
        out = _hamilton(qpow(_hamilton(q0, conj(q1)), 1.0 - t), q1)
    return out / np.sqrt(np.einsum("...i,...i->...", out, out))[..., None]
