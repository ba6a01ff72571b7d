"""Quaternion algebra: products, conjugates, norms, exp / log / powers, relative rotations.

Quaternions are float arrays (..., 4) in (w, x, y, z) order, Q = w + ix + jy + kz; every
function broadcasts over leading axes. ``qmul(a, b)`` is the Hamilton product a·b (b
applied first); rotation of a vector v by a unit q is q v q*; angles are radians.
"""

from __future__ import annotations

import numpy as np

from armctl.errors import InputError, QuaternionError, ShapeError
from armctl.rotation.checks import as_array, as_quaternion, as_real, broadcast_shapes, finite_length, length, scaled, unit
from armctl.rotation.formulas import hamilton

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
IDENTITY.flags.writeable = False  # shared: a caller writing into it would change it for all
LARGEST_EXPONENT = float(np.log(np.finfo(float).max))  # e^w overflows above this (709.78)


def qmul(a, b) -> np.ndarray:
    """Hamilton product a·b of (..., 4) quaternions (b applied first)."""
    a, b = as_quaternion(a, "a"), as_quaternion(b, "b")
    broadcast_shapes(("a", a.shape[:-1]), ("b", b.shape[:-1]))
    return product(a, b)


def product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`qmul` of float arrays (..., 4) whose shapes broadcast, unchecked: for this package's own use."""
    w, x, y, z = hamilton((a[..., 0], a[..., 1], a[..., 2], a[..., 3]), (b[..., 0], b[..., 1], b[..., 2], b[..., 3]))
    out = np.empty(np.shape(w) + (4,))
    out[..., 0], out[..., 1], out[..., 2], out[..., 3] = w, x, y, z
    return out


def conj(q) -> np.ndarray:
    """Conjugate q* = w - ix - jy - kz."""
    return as_quaternion(q) * np.array([1.0, -1.0, -1.0, -1.0])


def norm(q) -> np.ndarray:
    """N(q) = sqrt(q* q), shape (...); a norm beyond the largest float raises InputError."""
    return finite_length(as_quaternion(q, "q"), "q")


def normalize(q) -> np.ndarray:
    """q / N(q); a zero quaternion raises QuaternionError."""
    return unit(q)


def inv(q) -> np.ndarray:
    """Inverse q* / N(q)^2; equals q* for unit q. An inverse beyond the largest float (N(q) below
    ~1e-308) raises QuaternionError."""
    scale, rows = scaled(as_quaternion(q))  # q = scale · rows, 1 <= |rows| <= 2: q⁻¹ = rows* / |rows|² / scale
    if (scale == 0).any():
        raise QuaternionError("quaternion: a zero quaternion has no inverse")
    with np.errstate(over="ignore"):
        out = conj(rows) / np.einsum("...i,...i->...", rows, rows)[..., None] / scale[..., None]
    if not np.isfinite(out).all():
        raise QuaternionError("quaternion: its inverse overflows (its norm is below ~1e-308)")
    return out


def rotate(q, v) -> np.ndarray:
    """Rotate vectors v (..., 3) by q (..., 4) (normalised first): q v q*."""
    q = unit(q)
    v = as_array(v, 3, "v")
    broadcast_shapes(("q", q.shape[:-1]), ("v", v.shape[:-1]))
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def qexp(q) -> np.ndarray:
    """Exponential e^q = e^w (cos|v|, v/|v| sin|v|) of any quaternion (..., 4) with w at most
    LARGEST_EXPONENT (beyond it e^w overflows: InputError)."""
    q = as_quaternion(q, "q")
    if q.size and q[..., 0].max() > LARGEST_EXPONENT:
        raise InputError(f"q: e^w overflows for w = {q[..., 0].max():.6g} (w must be at most {LARGEST_EXPONENT:.5g})")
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
    scale, rows = scaled(q)  # log|q| = log(scale) + log|rows|: finite for every finite non-zero q
    if (scale == 0).any():
        raise QuaternionError("quaternion: the logarithm of zero is undefined")
    v = rows[..., 1:]
    s = length(v)
    half = np.arctan2(s, rows[..., 0])  # angle of q from the real axis, [0, pi]
    axis = np.divide(v, s[..., None], out=np.zeros_like(v), where=s[..., None] > 0)
    vec = axis * half[..., None]
    undefined = (s == 0) & (q[..., 0] < 0)
    if undefined.any():
        vec = np.where(undefined[..., None], np.array([np.pi, 0.0, 0.0]), vec)
    log_norm = np.log(scale) + 0.5 * np.log(np.einsum("...i,...i->...", rows, rows))
    return np.concatenate([log_norm[..., None], vec], axis=-1)


def qpow(q, t) -> np.ndarray:
    """Fractional power q^t = exp(t log q) of a unit q: the rotation scaled to t times its angle."""
    q = unit(q)
    t = as_real(t, "t")
    broadcast_shapes(("q", q.shape[:-1]), ("t", t.shape))
    return qexp(t[..., None] * qlog(q))


def relative(q0, q1, frame: str = "global") -> np.ndarray:
    """Rotation from q0 to q1: global frame q1·q0⁻¹ (left-applied), local q0⁻¹·q1 (right-applied)."""
    q0, q1 = unit(q0, "q0"), unit(q1, "q1")
    broadcast_shapes(("q0", q0.shape[:-1]), ("q1", q1.shape[:-1]))
    if frame == "global":
        return product(q1, conj(q0))
    if frame == "local":
        return product(conj(q0), q1)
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
