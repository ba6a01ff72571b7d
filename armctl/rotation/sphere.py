"""Great arcs on the unit sphere of any dimension: the angle between unit vectors and the geometric slerp.

Points are rows (..., d), d ≥ 2: quaternions on S³ for `armctl.rotation.slerp`, directions
on S² and points of Sⁿ for `armctl.trajectory.curves`. The slerp
sin((1-t)Ω)/sin Ω · p0 + sin(tΩ)/sin Ω · p1 takes Ω from chord lengths where p0 and p1 are
close (or nearly opposite), so it keeps full precision near 0 and π. As many pairs as t run
in blocks of rows small enough to stay in cache, every temporary preallocated. With fewer
pairs than t (a segment at many t; keyframe arcs sampled by index, `Arcs`) each arc's Ω,
sin Ω, cos Ω and end lengths are worked out once, and a sample pays only its t-dependent part.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from armctl.rotation.checks import SAFE_SQUARES, broadcast_shapes, unit
from armctl.rotation.formulas import chord_angle


def arc_angle(p0, p1) -> np.ndarray:
    """Angle [rad] in [0, π] between unit vectors (..., d), 2·atan2(|p0 − p1|, |p0 + p1|): exact near 0 and π."""
    diff, total = np.subtract(p0, p1), np.add(p0, p1)
    return chord_angle(np.einsum("...i,...i->...", diff, diff), np.einsum("...i,...i->...", total, total))


BLOCK = 16384
_CLOSE = 0.9  # |cos Ω| above which Ω is taken from chord lengths instead of the dot product
_QUIET = {"over": "ignore", "under": "ignore", "invalid": "ignore"}  # rows that over- or underflow are redone


class Arcs:
    """Great arcs from rows `start` to rows `end` (m, d), worked out once, sampled at any t.

    normalize: scale quaternion rows (d = 4) to unit length (any finite non-zero scale;
    others raise QuaternionError), or else take the rows as the unit vectors they are.
    shortest: each end takes the sign nearer its start (q and −q being one rotation).
    refuse(omega, sin): called with Ω [rad] and sin Ω (m,); raises for arcs the caller cannot use.
    """

    def __init__(self, start: np.ndarray, end: np.ndarray, *, shortest: bool = False, normalize: bool = True,
                 refuse=None):
        self.table = np.empty((5, len(start)))  # |start|, ±|end|, cos Ω, sin Ω, Ω: see _arcs
        with np.errstate(**_QUIET):
            start, end = _arcs(start, end, shortest, normalize, self.table, np.empty(start.shape))
        if refuse is not None:
            refuse(self.omega, self.sin)
        # the ends as (d, m): a gathered sample is then d long contiguous rows
        self._start, self._end = np.ascontiguousarray(start.T), np.ascontiguousarray(end.T)

    omega = property(lambda self: self.table[4], doc="(m,) the arcs' angles Ω [rad]")
    sin = property(lambda self: self.table[3], doc="(m,) sin Ω (at least 1e-300, so it divides)")
    dimension = property(lambda self: len(self._start), doc="d, the ends' length")

    def at(self, t: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Points (n, d) at t (n,) along the arcs `index` (n,), as the transpose of a (d, n) array."""
        with np.errstate(**_QUIET):
            c0, c1 = _coefficients(t, np.take(self.table, index, axis=1), np.empty((3, len(index))))
        return self.combination(index, c0, c1)

    def combination(self, index: np.ndarray, c0: np.ndarray, c1: np.ndarray) -> np.ndarray:
        """c0 · start + c1 · end (n, d) of the arcs `index` (n,), coefficients c0, c1 (n,) (a transpose, as `at`)."""
        out = np.take(self._start, index, axis=1)
        out *= c0
        for row, end in zip(out, self._end):  # row by row: no second (d, n) temporary (fewer page faults)
            row += np.take(end, index) * c1
        return out.T


def geometric_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray, shape: tuple[int, ...], shortest: bool, *,
                    normalize: bool = True, refuse=None) -> np.ndarray:
    """Slerp of rows q0, q1 (..., d) at t, shape + (d,); `shape` is the broadcast of q0[..., :], q1
    and t[..., None]. shortest, normalize, refuse: as for `Arcs`.
    """
    pairs = broadcast_shapes(("q0", q0.shape[:-1]), ("q1", q1.shape[:-1]))
    size, count, d = math.prod(shape), math.prod(pairs), q0.shape[-1]
    flat_t = t if t.ndim == 0 else np.broadcast_to(t, shape).reshape(-1)  # 0-d t broadcasts itself
    if 1 < count < size:  # fewer pairs than t: each arc once, gathered for its rows
        arcs = Arcs(_rows(q0, pairs, d), _rows(q1, pairs, d), shortest=shortest, normalize=normalize, refuse=refuse)
        index = np.broadcast_to(np.arange(count).reshape(pairs), shape).reshape(-1)
        return arcs.at(flat_t, index).reshape(shape + (d,))
    out = np.empty((size, d))
    block = max(1, min(size, BLOCK))
    work, work_d = np.empty((8, block)), np.empty((block, d))
    ends = None
    with np.errstate(**_QUIET):
        if count < size:  # one arc at many t: worked out once, then a block is one product (m, 2) (2, d)
            arcs = np.empty((5, 1))
            ends = np.concatenate(_arcs(q0.reshape(1, d), q1.reshape(1, d), shortest, normalize, arcs, work_d[:1]))
            if refuse is not None:
                refuse(arcs[4], arcs[3])
        else:
            a, b = _rows(q0, shape, d), _rows(q1, shape, d)
        for first in range(0, size, block):
            rows = slice(first, min(first + block, size))
            m = rows.stop - first
            t_rows = flat_t if t.ndim == 0 else flat_t[rows]
            if ends is not None:
                _coefficients(t_rows, arcs, work[5:, :m])
                np.matmul(work[5:7, :m].T, ends, out=out[rows])
                continue
            ra, rb = _arcs(a[rows], b[rows], shortest, normalize, work[:5, :m], work_d[:m])
            if refuse is not None:
                refuse(work[4, :m], work[3, :m])
            c0, c1 = _coefficients(t_rows, work[:5, :m], work[5:, :m])
            np.multiply(ra, c0[:, None], out=out[rows])
            out[rows] += np.multiply(rb, c1[:, None], out=work_d[:m])
    return out.reshape(shape + (d,))


def _rows(q: np.ndarray, shape: tuple[int, ...], d: int) -> np.ndarray:
    """Rows q broadcast to shape + (d,) as (n, d); a view unless merging needs a copy."""
    if q.shape[:-1] == shape:
        return q.reshape(-1, d)
    return np.broadcast_to(q, shape + (d,)).reshape(-1, d)


def _rowdot(a: np.ndarray, b: np.ndarray, work: np.ndarray, out: np.ndarray) -> np.ndarray:
    np.multiply(a, b, out=work)
    return np.matmul(work, _ones(work.shape[1]), out=out)


@functools.cache
def _ones(d: int) -> np.ndarray:
    ones = np.ones(d)
    ones.flags.writeable = False
    return ones


def _arcs(a: np.ndarray, b: np.ndarray, shortest: bool, normalize: bool, arcs: np.ndarray, work: np.ndarray):
    """The arc from rows a to rows b (m, d) into arcs (5, m): |a|, ±|b|, cos Ω, sin Ω, Ω.

    ±|b| carries the sign b takes on the shorter arc. Returns (a, b), normalised instead
    when a row's norm over- or underflows; zero or non-finite rows raise QuaternionError.
    Without `normalize` the rows are unit vectors: |a| = |b| = 1 and nothing is checked.
    """
    n0, n1, cos, sin, omega = arcs
    if normalize:
        _rowdot(a, a, work, n0)
        _rowdot(b, b, work, n1)
        if not (n0.min() >= SAFE_SQUARES and n0.max() < np.inf and n1.min() >= SAFE_SQUARES and n1.max() < np.inf):
            return _arcs(unit(a, "q0"), unit(b, "q1"), shortest, normalize, arcs, work)
        _rowdot(a, b, work, cos)
        np.sqrt(n0, out=n0)
        np.sqrt(n1, out=n1)
        np.multiply(n0, n1, out=omega)
        cos /= omega
    else:
        n0.fill(1.0)
        n1.fill(1.0)
        _rowdot(a, b, work, cos)
    if shortest:  # b is taken as -b where the dot product is negative: fold the sign into |b|
        np.copysign(n1, cos, out=n1)
        np.abs(cos, out=cos)
        np.minimum(cos, 1.0, out=cos)
        close = (cos > _CLOSE).nonzero()[0]
    else:
        np.minimum(np.maximum(cos, -1.0, out=cos), 1.0, out=cos)  # np.clip's wrapper costs more than both
        np.abs(cos, out=omega)
        close = (omega > _CLOSE).nonzero()[0]
    np.multiply(cos, cos, out=sin)
    np.subtract(1.0, sin, out=sin)
    np.sqrt(sin, out=sin)
    np.arctan2(sin, cos, out=omega)
    if close.size:  # Ω = 2 atan2(|u0 - u1|, |u0 + u1|) of the unit rows: exact near 0 and π
        chord = arc_angle(a[close] / n0[close, None], b[close] / n1[close, None])
        omega[close], sin[close], cos[close] = chord, np.sin(chord), np.cos(chord)
    np.maximum(sin, 1e-300, out=sin)  # Ω = 0: sin(tΩ) = 0 in _coefficients, so the result is a
    return a, b


def _coefficients(t, arcs: np.ndarray, work: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """c0, c1 (m,), work[0] and work[1] (work (3, m)), of the slerp c0 a + c1 b at t (m,) along arcs (5, m)
    from `_arcs`."""
    n0, n1, cos, sin, omega = arcs
    tan2, tan, scratch = work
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
    return tan2, tan
