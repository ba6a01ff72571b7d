"""Checking and measuring quaternion and vector inputs for `armctl.rotation`.

Every function there takes array-likes; these turn them into float arrays of the right
shape, refuse NaN, infinity, zero quaternions and shapes that do not broadcast with
messages that say which argument and which shapes, and measure lengths without over- or
underflow.
"""

from __future__ import annotations

import numpy as np

from armctl.errors import InputError, QuaternionError, ShapeError

SAFE_SQUARES = 1e-290  # sums of squares below this have lost digits to subnormal numbers


def as_array(value, size: int, what: str, *, finite: bool = True) -> np.ndarray:
    """value as a float array of shape (..., size); NaN and infinity refused if `finite`."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0 or array.shape[-1] != size:
        raise ShapeError(f"{what}: expected shape (..., {size}), got shape {array.shape}")
    if finite and not np.isfinite(array).all():
        raise (QuaternionError if size == 4 else InputError)(f"{what}: contains NaN or infinity")
    return array


def as_quaternion(q, what: str = "quaternion") -> np.ndarray:
    return as_array(q, 4, what)


def length(x: np.ndarray) -> np.ndarray:
    """Euclidean length along the last axis, shape x.shape[:-1], free of over- and underflow.

    The fast sum of squares is used when every one lies where floats keep all their digits;
    otherwise rows are scaled by their largest magnitude first.
    """
    n2 = np.einsum("...i,...i->...", x, x)  # einsum raises no floating-point warnings: no errstate needed
    if n2.size and not (n2.min() >= SAFE_SQUARES and n2.max() < np.inf):
        scale = np.max(np.abs(x), axis=-1)
        scaled = x / np.where(scale > 0, scale, 1.0)[..., None]
        return scale * np.sqrt(np.einsum("...i,...i->...", scaled, scaled))
    return np.sqrt(n2)


def unit(q, what: str = "quaternion") -> np.ndarray:
    """q scaled to unit norm; zero or non-finite quaternions are refused (any finite scale is fine)."""
    q = as_quaternion(q, what)
    n = length(q)
    if (n == 0).any():
        raise QuaternionError(f"{what}: a zero quaternion is not a rotation")
    return q / n[..., None]


def broadcast_shapes(*named: tuple[str, tuple[int, ...]]) -> tuple[int, ...]:
    """The broadcast of named shapes; ShapeError naming every argument and shape if none."""
    distinct = {shape for _, shape in named if shape}
    if len(distinct) <= 1:  # equal shapes and scalars: no need to ask numpy
        return distinct.pop() if distinct else ()
    try:
        return np.broadcast_shapes(*(shape for _, shape in named))
    except ValueError:
        listed = ", ".join(f"{name} {shape}" for name, shape in named)
        raise ShapeError(f"shapes do not broadcast: {listed}") from None
