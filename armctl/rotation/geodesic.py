"""The geodesic between two rotations: its angle (`angle_between`) and `slerp` along it.

Quaternions (..., 4) in (w, x, y, z) order, normalised first; angles [rad]. q and −q are
one rotation: both functions take the nearer sign of q1 (slerp unless shortest=False).
"""

from __future__ import annotations

import numpy as np

from armctl.errors import InputError, QuaternionError
from armctl.rotation.algebra import conj, product, qpow
from armctl.rotation.checks import as_array, as_real, broadcast_shapes, length, unit
from armctl.rotation.sphere import arc_angle, geometric_slerp


def _near_side(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """q1, negated where its 4-D dot product with q0 is negative (the same rotation, closer to q0)."""
    return np.where(np.einsum("...i,...i->...", q0, q1)[..., None] < 0, -q1, q1)


def angle_between(q0, q1) -> np.ndarray:
    """Angle [rad] in [0, π] of the rotation that takes orientation q0 to q1."""
    q0, q1 = unit(q0, "q0"), unit(q1, "q1")
    broadcast_shapes(("q0", q0.shape[:-1]), ("q1", q1.shape[:-1]))
    return 2.0 * arc_angle(q0, _near_side(q0, q1))


SLERP_FORMS = ("geometric", "local", "local-reverse", "global", "global-reverse")


def slerp(q0, q1, t, *, shortest: bool = True, form: str = "geometric") -> np.ndarray:
    """Spherical linear interpolation from q0 (t = 0) to q1 (t = 1) at constant angular speed.

    q0, q1: (..., 4), normalised first; t: scalar or array. The result has the broadcast
    shape of q0[..., :], q1 and t[..., None]. With `shortest` (default) q1 is negated when
    the 4-D dot product is negative, so the path is the shorter great arc (≤ 180° in 3-D).
    `form` picks one of the source paper's equal expressions (docs/references.md) (they agree to rounding):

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
    t = as_real(t, "t", finite=False)
    shape = broadcast_shapes(("q0", q0.shape[:-1]), ("q1", q1.shape[:-1]), ("t", t.shape))
    low, high = (t.min(), t.max()) if t.size else (0.0, 1.0)
    if not (np.isfinite(low) and np.isfinite(high)):
        raise InputError("t: contains NaN or infinity")
    if form == "geometric":
        out = geometric_slerp(q0, q1, t, shape, shortest, refuse=None if shortest else _refuse_opposite)
        # within the shorter arc the result is unit to 3 ulp; beyond it (larger coefficients) not
        return out if shortest and 0.0 <= low and high <= 1.0 else out / length(out)[..., None]
    q0, q1 = unit(q0, "q0"), unit(q1, "q1")
    if shortest:
        q1 = _near_side(q0, q1)
    else:  # as the geometric form: at the antipode the direction of the arc is undefined
        _refuse_opposite(arc_angle(q0, q1), None)
    if form == "local":
        out = product(q0, qpow(product(conj(q0), q1), t))
    elif form == "local-reverse":
        out = product(q1, qpow(product(conj(q1), q0), 1.0 - t))
    elif form == "global":
        out = product(qpow(product(q1, conj(q0)), t), q0)
    else:
        out = product(qpow(product(q0, conj(q1)), 1.0 - t), q1)
    return out / np.sqrt(np.einsum("...i,...i->...", out, out))[..., None]


def _refuse_opposite(omega: np.ndarray, sin: np.ndarray) -> None:
    """QuaternionError where q1 = -q0 (Ω = π): without the sign flip no great arc is defined."""
    if (omega == np.pi).any():
        raise QuaternionError("q0 and q1 are opposite (q1 = -q0): with shortest=False the "
                              "great arc between them is not defined; use shortest=True")
