"""Checking and measuring quaternion and vector inputs for `armctl.rotation`.

Every function there takes array-likes; these turn them into float arrays of the right
shape, refuse complex numbers, NaN, infinity, zero quaternions and shapes that do not
broadcast with messages that say which argument and which shapes, and measure and normalise
lengths without over- or underflow (any finite non-zero scale, 5e-324 to 1e308, alike).
"""

from __future__ import annotations

import numpy as np

from armctl.errors import InputError, QuaternionError, ShapeError

SAFE_SQUARES = 1e-290  # sums of squares below this have lost digits to subnormal numbers


def as_real(value, what: str, *, finite: bool = True) -> np.ndarray:
    """value as a float array; complex numbers and non-numbers refused, NaN and infinity too if `finite`."""
    array = np.asarray(value)
    if np.iscomplexobj(array):
        raise InputError(f"{what}: complex numbers are not accepted (rotations are real)")
    try:
        array = array.astype(float, copy=False)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected numbers, got {array.dtype} values") from None
    if finite and not np.isfinite(array).all():
        raise InputError(f"{what}: contains NaN or infinity")
    return array


def as_array(value, size: int, what: str, *, finite: bool = True) -> np.ndarray:
    """value as a float array of shape (..., size); NaN and infinity refused if `finite`."""
    array = as_real(value, what, finite=False)
    if array.ndim == 0 or array.shape[-1] != size:
        raise ShapeError(f"{what}: expected shape (..., {size}), got shape {array.shape}")
    if finite and not np.isfinite(array).all():
        raise (QuaternionError if size == 4 else InputError)(f"{what}: contains NaN or infinity")
    return array


def as_quaternion(q, what: str = "quaternion") -> np.ndarray:
    return as_array(q, 4, what)


def _squares_safe(n2: np.ndarray) -> bool:
    """Every sum of squares lies where floats keep all their digits (no over- or underflow)."""
    return not n2.size or (n2.min() >= SAFE_SQUARES and n2.max() < np.inf)


def scaled(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x's largest magnitude along the last axis (...) and x divided by it (rows of zeros kept)."""
    scale = np.max(np.abs(x), axis=-1)
    return scale, x / np.where(scale > 0, scale, 1.0)[..., None]


def length(x: np.ndarray) -> np.ndarray:
    """Euclidean length along the last axis, shape x.shape[:-1], free of underflow (inf where
    the length itself is beyond the largest float: `finite_length` refuses that).

    The fast sum of squares is used when every one lies where floats keep all their digits;
    otherwise rows are scaled by their largest magnitude first.
    """
    n2 = np.einsum("...i,...i->...", x, x)  # einsum raises no floating-point warnings: no errstate needed
    if _squares_safe(n2):
        return np.sqrt(n2)
    scale, rows = scaled(x)
    with np.errstate(over="ignore"):
        return scale * np.sqrt(np.einsum("...i,...i->...", rows, rows))


def finite_length(x: np.ndarray, what: str) -> np.ndarray:
    """`length`, refusing a length too large for a float (InputError naming `what`)."""
    n = length(x)
    if not np.isfinite(n).all():
        raise InputError(f"{what}: too large: its norm overflows (is above {np.finfo(float).max:.4g})")
    return n


def unit_rows(x: np.ndarray, what: str, zero: str) -> np.ndarray:
    """Finite rows x (..., d) scaled to unit length, whatever their scale; `zero`: the message
    (after `what`) for a row of zeros."""
    n2 = np.einsum("...i,...i->...", x, x)
    if _squares_safe(n2):
        return x / np.sqrt(n2)[..., None]
    scale, rows = scaled(x)
    if (scale == 0).any():
        raise (QuaternionError if x.shape[-1] == 4 else InputError)(f"{what}: {zero}")
    return rows / np.sqrt(np.einsum("...i,...i->...", rows, rows))[..., None]


def unit(q, what: str = "quaternion") -> np.ndarray:
    """q scaled to unit norm; zero or non-finite quaternions are refused (any finite scale is fine)."""
    return unit_rows(as_quaternion(q, what), what, "a zero quaternion is not a rotation")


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
