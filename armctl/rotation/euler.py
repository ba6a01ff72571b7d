"""Euler angles (..., 3) [rad] to and from quaternions, in scipy's naming of the 24 sequences.

Upper case = intrinsic (about the moving body axes), lower case = extrinsic (fixed axes),
plus the source paper's "azimuth-elevation-roll", q_z(azimuth) q_x(elevation) q_y(roll)
(docs/references.md). At gimbal lock `to_euler` warns with a GimbalLockWarning and sets the third angle to 0.
"""

from __future__ import annotations

import warnings

import numpy as np

from armctl.errors import GimbalLockWarning, InputError
from armctl.rotation.algebra import product
from armctl.rotation.checks import as_array, unit
from armctl.rotation.formulas import wrap

_AXES = {"x": 0, "y": 1, "z": 2}
_NAMED_SEQUENCES = {"azimuth-elevation-roll": "ZXY"}  # the source paper's q_z(azimuth) q_x(elevation) q_y(roll)
EULER_SEQUENCES = tuple(
    s for case in (str.upper, str.lower)
    for s in (case(a + b + c) for a in "xyz" for b in "xyz" for c in "xyz")
    if s[0] != s[1] and s[1] != s[2]
) + tuple(_NAMED_SEQUENCES)
_GIMBAL_TOLERANCE = 1e-7  # [rad] distance of the middle angle from a singularity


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
    return product(product(parts[0], parts[1]), parts[2])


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
    out = np.stack([wrap(first), middle, wrap(third)], axis=-1)
    return out[..., ::-1].copy() if extrinsic else out

