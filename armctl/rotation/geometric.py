"""The geometric slerp of `armctl.rotation.slerp`, for large batches.

sin((1-t)Ω)/sin Ω · q0 + sin(tΩ)/sin Ω · q1 over blocks of rows small enough to stay in
cache, with every temporary preallocated: one pass over the inputs and the output, no
large allocations. Ω is taken from chord lengths where q0 and q1 are close, so it keeps
full precision near 0 and π. When there are fewer pairs than t (a segment sampled at many
t), each pair's arc is worked out once and only the t-dependent part runs per output row.
"""

from __future__ import annotations

import math

import numpy as np

from armctl.errors import QuaternionError
from armctl.rotation.checks import SAFE_SQUARES, broadcast_shapes, unit
from armctl.rotation.formulas import chord_angle


def arc(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """4-D angle Ω between unit quaternions, 2·atan2(|q0-q1|, |q0+q1|): accurate near 0 and π."""
    diff, summ = q0 - q1, q0 + q1
    return chord_angle(np.einsum("...i,...i->...", diff, diff), np.einsum("...i,...i->...", summ, summ))


BLOCK = 16384
_CLOSE = 0.9  # |cos Ω| above which Ω is taken from chord lengths instead of the dot product
_ONES = np.ones(4)
_ONES.flags.writeable = False


def geometric_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray, shape: tuple[int, ...],
                    shortest: bool) -> np.ndarray:
    """Slerp of q0, q1 (..., 4) (any non-zero finite scale; others raise) at t, out shape + (4,).

    `shape` is the broadcast of q0[..., :], q1 and t[..., None]; with `shortest` each q1 row
    takes the sign nearer its q0 row.
    """
    pairs = broadcast_shapes(("q0", q0.shape[:-1]), ("q1", q1.shape[:-1]))
    size = math.prod(shape)
    out = np.empty((size, 4))
    flat_t = t if t.ndim == 0 else np.broadcast_to(t, shape).reshape(-1)  # 0-d t broadcasts itself
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):  # such rows are redone
        arcs = basis = None
        if math.prod(pairs) == 1 < size:  # one segment: its arc once, the ufuncs broadcast it
            arcs = np.empty((5, 1))
            basis = np.concatenate(_arcs(q0.reshape(1, 4), q1.reshape(1, 4), shortest, arcs, np.empty((1, 4))))
        elif math.prod(pairs) < size:  # fewer pairs than t: the arcs once, broadcast to the rows
            arcs = np.empty((5, math.prod(pairs)))
            a, b = _arcs(_rows(q0, pairs), _rows(q1, pairs), shortest, arcs, np.empty((arcs.shape[1], 4)))
            q0, q1 = a.reshape(pairs + (4,)), b.reshape(pairs + (4,))
            aligned = (5,) + (1,) * (len(shape) - len(pairs)) + pairs  # pairs' axes are shape's last
            arcs = np.broadcast_to(arcs.reshape(aligned), (5,) + shape).reshape(5, -1)
        if basis is None:
            a, b = _rows(q0, shape), _rows(q1, shape)
        block = max(1, min(size, BLOCK))
        work, work4 = np.empty((8, block)), np.empty((block, 4))
        for start in range(0, size, block):
            rows = slice(start, min(start + block, size))
            m = rows.stop - start
            t_rows = flat_t if t.ndim == 0 else flat_t[rows]
            if basis is not None:
                _combine(None, None, t_rows, arcs, out[rows], work[5:, :m], work4[:m], basis=basis)
            elif arcs is not None:
                _combine(a[rows], b[rows], t_rows, arcs[:, rows], out[rows], work[5:, :m], work4[:m])
            else:
                ra, rb = _arcs(a[rows], b[rows], shortest, work[:5, :m], work4[:m])
                _combine(ra, rb, t_rows, work[:5, :m], out[rows], work[5:, :m], work4[:m])
    return out.reshape(shape + (4,))


def _rows(q: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Quaternions q broadcast to shape + (4,) as rows (n, 4); a view unless merging needs a copy."""
    if q.shape[:-1] == shape:
        return q.reshape(-1, 4)
    return np.broadcast_to(q, shape + (4,)).reshape(-1, 4)


def _rowdot(a: np.ndarray, b: np.ndarray, work4: np.ndarray, out: np.ndarray) -> np.ndarray:
    np.multiply(a, b, out=work4)
    return np.matmul(work4, _ONES, out=out)


def _arcs(a: np.ndarray, b: np.ndarray, shortest: bool, arcs: np.ndarray, work4: np.ndarray):
    """The arc from rows a to rows b (m, 4) into arcs (5, m): |a|, ±|b|, cos Ω, sin Ω, Ω.

    ±|b| carries the sign b takes on the shorter arc. Returns (a, b), normalised instead
    when a row's norm over- or underflows; zero or non-finite rows raise QuaternionError.
    """
    n0, n1, cos, sin, omega = arcs
    _rowdot(a, a, work4, n0)
    _rowdot(b, b, work4, n1)
    if not (n0.min() >= SAFE_SQUARES and n0.max() < np.inf and n1.min() >= SAFE_SQUARES and n1.max() < np.inf):
        return _arcs(unit(a, "q0"), unit(b, "q1"), shortest, arcs, work4)
    _rowdot(a, b, work4, cos)
    np.sqrt(n0, out=n0)
    np.sqrt(n1, out=n1)
    np.multiply(n0, n1, out=omega)
    cos /= omega
    if shortest:  # b is taken as -b where the dot product is negative: fold the sign into |b|
        np.copysign(n1, cos, out=n1)
        np.abs(cos, out=cos)
        np.minimum(cos, 1.0, out=cos)
        close = np.flatnonzero(cos > _CLOSE)
    else:
        np.clip(cos, -1.0, 1.0, out=cos)
        np.abs(cos, out=omega)
        close = np.flatnonzero(omega > _CLOSE)
    np.multiply(cos, cos, out=sin)
    np.subtract(1.0, sin, out=sin)
    np.sqrt(sin, out=sin)
    np.arctan2(sin, cos, out=omega)
    if close.size:  # Ω = 2 atan2(|u0 - u1|, |u0 + u1|) of the unit rows: exact near 0 and π
        chord = arc(a[close] / n0[close, None], b[close] / n1[close, None])
        if not shortest and (chord == np.pi).any():
            raise QuaternionError("q0 and q1 are opposite (q1 = -q0): with shortest=False the "
                                  "great arc between them is not defined; use shortest=True")
        omega[close], sin[close], cos[close] = chord, np.sin(chord), np.cos(chord)
    np.maximum(sin, 1e-300, out=sin)  # Ω = 0: sin(tΩ) = 0 in _combine, so the result is a
    return a, b


def _combine(a, b, t, arcs, out, work, work4, basis=None) -> None:
    """Slerp rows out (m, 4) = c0 a + c1 b at t (m,), arcs (5, m) from `_arcs`; work (3, m).

    `basis`: one pair (a, b) as a (2, 4) matrix (arcs (5, 1)); out is then one matrix product.
    """
    n0, n1, cos, sin, omega = arcs
    tan, tan2, scratch = work
    # sin(tΩ) and cos(tΩ) from one tangent of the half angle: h = tan(tΩ/2)
    np.multiply(omega, t, out=tan)
    tan *= 0.5
    np.tan(tan, out=tan)
    np.multiply(tan, tan, out=tan2)
    np.add(tan2, 1.0, out=scratch)
    np.divide(2.0, scratch, out=scratch)          # 2 / (1 + h²)
    tan *= scratch
    tan /= sin                                    # c1 = sin(tΩ) / sin Ω
    np.subtract(1.0, tan2, out=tan2)
    tan2 *= scratch
    tan2 *= 0.5                                   # cos(tΩ)
    np.multiply(cos, tan, out=scratch)
    tan2 -= scratch                               # c0 = sin((1-t)Ω) / sin Ω = cos(tΩ) - cos Ω c1
    tan2 /= n0                                    # the rows' norms (and b's sign) folded in
    tan /= n1
    if basis is not None:
        coefficients = work4[:, :2]
        coefficients[:, 0], coefficients[:, 1] = tan2, tan
        np.matmul(coefficients, basis, out=out)
        return
    out[:] = tan2[:, None]
    out *= a
    work4[:] = tan[:, None]
    work4 *= b
    out += work4
