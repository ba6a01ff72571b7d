"""Curves through keyframes on the unit sphere Sⁿ (great arcs) and on S³ (a C1 spline).

Every curve here is evaluated per segment: `segment` (int array) and `tau` (float array
in [0, 1], same shape) say where, and the curve knows its segment durations h [s] so it
returns time derivatives. Quaternions are (w, x, y, z); angular velocity ω and
acceleration α are 3-vectors in the frame the keyframes are given in (q̇ = ½ ω q), and
all quaternion algebra goes through `armctl.rotation`.

Formulas
--------
Great arc (Shoemake 1985, "Animating rotation with quaternion curves", SIGGRAPH '85;
valid in any dimension): p(s) = sin((1−s)Ω)/sin Ω · p0 + sin(sΩ)/sin Ω · p1, with Ω the
angle between p0 and p1; dp/ds = Ω(−cos((1−s)Ω) p0 + cos(sΩ) p1)/sin Ω; d²p/ds² = −Ω² p.
On S³ the arc between canonicalized keyframes q_k, q_{k+1} is q(s) = exp(s φ_k) q_k, φ_k
the rotation vector of q_{k+1} q_k⁻¹, so ω = ṡ φ_k and α = s̈ φ_k.

C1 curve: the cumulative cubic Bézier form of Kim, Kim & Shin (1995), "A general
construction scheme for unit quaternion curves with simple high order derivatives",
SIGGRAPH '95, written with left (spatial-frame) factors:

    q(τ) = E3 E2 E1 q_k,   E_j = exp(β_j(τ) ψ_j),
    β1 = 1 − (1−τ)³,  β2 = 3τ² − 2τ³,  β3 = τ³  (cumulative Bernstein basis),

with control points p0 = q_k, p1 = exp(ψ1) p0, p2 = exp(ψ2) p1, p3 = exp(ψ3) p2 = q_{k+1}.
At τ = 0 only β1' = 3 is non-zero, at τ = 1 only β3' = 3, so ω(t_k) = 3ψ1/h and
ω(t_{k+1}) = 3ψ3/h: choosing ψ1 = ω_k h/3 and ψ3 = ω_{k+1} h/3 from one tangent ω_k per
keyframe makes the curve C1. The tangents are Catmull-Rom's (Catmull & Rom 1974),
ω_k = (φ_{k−1} + φ_k)/(h_{k−1} + h_k). Differentiating the product (ω = 2 q̇ q*):

    a3 = ψ3,  a2 = R(E3) ψ2,  a1 = R(E3 E2) ψ1,   ω = Σ β̇_j a_j,
    α = Σ β̈_j a_j + β̇2 β̇3 (a3 × a2) + β̇1 (β̇3 a3 + β̇2 a2) × a1,

since ȧ2 = (β̇3 a3) × a2 and ȧ1 = (β̇3 a3 + β̇2 a2) × a1 (each axis is carried by the
rotation of the factors to its left).
"""

from __future__ import annotations

import numpy as np

from armctl import rotation
from armctl.errors import InputError, PlanningError
from armctl.rotation.checks import broadcast_shapes
from armctl.rotation.sphere import Arcs, arc_angle, geometric_slerp

__all__ = ["BOUNDARIES", "sphere_slerp", "arc_angle", "GreatArcs", "swing_chain", "segment_rotvecs",
           "keyframe_rates", "CumulativeBezier"]

BOUNDARIES = ("rest", "mean")  # angular velocity at the first and last keyframe of a smooth curve


def sphere_slerp(p0, p1, t) -> np.ndarray:
    """Geometric slerp sin((1−t)Ω)/sin Ω · p0 + sin(tΩ)/sin Ω · p1 of unit vectors of any dimension.

    p0, p1: (..., d) unit vectors; t: scalar or array; result: broadcast of p0, p1 and
    t[..., None]. No sign flip (on S³ canonicalize first for the shorter arc). Antipodal
    p0 = −p1 has no unique arc: PlanningError. The blocked slerp of `armctl.rotation.sphere`.
    """
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    t = np.asarray(t, dtype=float)
    shape = broadcast_shapes(("p0", p0.shape), ("p1", p1.shape), ("t", t.shape + (1,)))[:-1]
    return geometric_slerp(p0, p1, t, shape, False, normalize=False, refuse=_refuse_antipodes)


def _refuse_antipodes(omega: np.ndarray, sin: np.ndarray) -> None:
    """PlanningError where sphere_slerp's ends are (within rounding of) antipodal; Ω, sin Ω (m,)."""
    if ((sin < 1e-12) & (omega > 1.0)).any():
        raise PlanningError("sphere_slerp: the end points are antipodal, so no unique great arc joins them")


class GreatArcs:
    """Piecewise great arcs on Sⁿ through unit points (n, d), segment k from points[k] to points[k+1].

    Each arc is worked out once (`armctl.rotation.sphere.Arcs`); samples gather theirs.
    """

    def __init__(self, points: np.ndarray):
        self._arcs = Arcs(points[:-1], points[1:], normalize=False, refuse=_refuse_antipodal_keyframes)

    omega = property(lambda self: self._arcs.omega, doc="(n-1,) the arcs' angles [rad]")

    def point(self, segment: np.ndarray, s: np.ndarray) -> np.ndarray:
        """p(s) (..., d) on arc `segment` at arc parameter s in [0, 1]."""
        shape = np.shape(s)
        return self._arcs.at(np.ravel(s), np.ravel(segment)).reshape(shape + (self._arcs.dimension,))

    def tangent(self, segment: np.ndarray, s: np.ndarray) -> np.ndarray:
        """dp/ds (..., d) on arc `segment` (the limit p1 − p0 on a zero-length arc)."""
        shape, segment, s = np.shape(s), np.ravel(segment), np.ravel(s)
        omega, sin = np.take(self._arcs.omega, segment), np.take(self._arcs.sin, segment)
        c0 = -omega * np.cos((1.0 - s) * omega) / sin
        c1 = omega * np.cos(s * omega) / sin
        if (self._arcs.omega == 0).any():  # where Ω = 0 (sin Ω taken as 1e-300) those are 0: the limit instead
            still = omega == 0
            c0, c1 = np.where(still, -1.0, c0), np.where(still, 1.0, c1)
        return self._arcs.combination(segment, c0, c1).reshape(shape + (self._arcs.dimension,))


def _refuse_antipodal_keyframes(omega: np.ndarray, sin: np.ndarray) -> None:
    """PlanningError naming the first two neighbouring keyframes that are antipodal; Ω, sin Ω (n-1,)."""
    antipodal = (sin < 1e-9) & (omega > 1.0)
    if antipodal.any():
        k = int(antipodal.nonzero()[0][0])
        raise PlanningError(f"keyframes {k} and {k + 1} are antipodal: no unique great arc joins them; "
                            "add a keyframe in between")


def swing_chain(directions: np.ndarray) -> np.ndarray:
    """Orientations (n, 4) q_k with R(q_k) d_0 = d_k for unit directions (n, 3), q_0 = identity.

    q_{k+1} = s_k q_k with s_k the smallest rotation taking d_k to d_{k+1} (about d_k × d_{k+1}),
    so a slerp between q_k and q_{k+1} turns d_0 along the great arc from d_k to d_{k+1}.
    Opposite neighbours have no smallest rotation: PlanningError (from GreatArcs).
    """
    GreatArcs(directions)  # refuses opposite neighbours
    swings = rotation.from_two_vectors(directions[:-1], directions[1:])
    chain = np.empty((len(directions), 4))
    chain[0] = rotation.IDENTITY
    for k, swing in enumerate(swings):  # construction only: one step per keyframe
        chain[k + 1] = rotation.qmul(swing, chain[k])
    return chain


def segment_rotvecs(keyframes: np.ndarray) -> np.ndarray:
    """φ_k (n-1, 3): rotation vectors [rad] of q_{k+1} q_k⁻¹ (keyframe frame) of canonicalized keyframes."""
    return rotation.to_rotvec(rotation.relative(keyframes[:-1], keyframes[1:], "global"))


def keyframe_rates(phi: np.ndarray, h: np.ndarray, boundary: str) -> np.ndarray:
    """Catmull-Rom angular velocities (n, 3) [rad/s] at the keyframes: (φ_{k−1} + φ_k)/(h_{k−1} + h_k).

    boundary "rest": ω = 0 at the first and last keyframe; "mean": the mean angular
    velocity φ/h of the first and last segment.
    """
    rates = np.empty((len(phi) + 1, 3))
    rates[1:-1] = (phi[:-1] + phi[1:]) / (h[:-1] + h[1:])[:, None]
    rates[0], rates[-1] = boundary_rates(phi, h, boundary)
    return rates


def boundary_rates(phi: np.ndarray, h: np.ndarray, boundary: str) -> tuple[np.ndarray, np.ndarray]:
    """Angular velocities (3,), (3,) [rad/s] at the first and last keyframe for `boundary`."""
    if boundary == "rest":
        return np.zeros(3), np.zeros(3)
    if boundary == "mean":
        return phi[0] / h[0], phi[-1] / h[-1]
    raise InputError(f"boundary must be one of {BOUNDARIES}; got {boundary!r}")


class CumulativeBezier:
    """C1 curve through canonicalized keyframes (n, 4) at segment durations h (n-1,) [s]."""

    def __init__(self, keyframes: np.ndarray, h: np.ndarray, boundary: str):
        self.h = h
        self.keyframes = keyframes
        rates = keyframe_rates(segment_rotvecs(keyframes), h, boundary)
        self.psi1 = rates[:-1] * (h / 3.0)[:, None]
        self.psi3 = rates[1:] * (h / 3.0)[:, None]
        p1 = rotation.qmul(rotation.from_rotvec(self.psi1), keyframes[:-1])
        p2 = rotation.qmul(rotation.from_rotvec(-self.psi3), keyframes[1:])
        # the principal log keeps the sign of p2 p1⁻¹, so E3 E2 E1 q_k ends on +q_{k+1}
        self.psi2 = 2.0 * rotation.qlog(rotation.relative(p1, p2, "global"))[..., 1:]

    @staticmethod
    def _basis(tau):
        u = 1.0 - tau
        beta = (1.0 - u * u * u, tau * tau * (3.0 - 2.0 * tau), tau * tau * tau)
        dbeta = (3.0 * u * u, 6.0 * tau * u, 3.0 * tau * tau)
        ddbeta = (-6.0 * u, 6.0 - 12.0 * tau, 6.0 * tau)
        return beta, dbeta, ddbeta

    def _factors(self, segment, beta):
        e1 = rotation.from_rotvec(beta[0][..., None] * np.take(self.psi1, segment, axis=0))
        e2 = rotation.from_rotvec(beta[1][..., None] * np.take(self.psi2, segment, axis=0))
        e3 = rotation.from_rotvec(beta[2][..., None] * np.take(self.psi3, segment, axis=0))
        return e1, e2, e3

    def orientation(self, segment: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q (..., 4) on `segment` at τ."""
        beta, _, _ = self._basis(tau)
        e1, e2, e3 = self._factors(segment, beta)
        return rotation.qmul(rotation.qmul(e3, e2), rotation.qmul(e1, np.take(self.keyframes, segment, axis=0)))

    def sample(self, segment: np.ndarray, tau: np.ndarray):
        """q (..., 4), ω (..., 3) [rad/s], α (..., 3) [rad/s²] on `segment` at τ."""
        beta, dbeta, ddbeta = self._basis(tau)
        e1, e2, e3 = self._factors(segment, beta)
        e32 = rotation.qmul(e3, e2)
        q = rotation.qmul(e32, rotation.qmul(e1, np.take(self.keyframes, segment, axis=0)))
        h = np.take(self.h, segment)[..., None]
        d1, d2, d3 = (d[..., None] / h for d in dbeta)
        dd1, dd2, dd3 = (d[..., None] / (h * h) for d in ddbeta)
        a3 = np.take(self.psi3, segment, axis=0)
        a2 = rotation.rotate(e3, np.take(self.psi2, segment, axis=0))
        a1 = rotation.rotate(e32, np.take(self.psi1, segment, axis=0))
        omega = d1 * a1 + d2 * a2 + d3 * a3
        alpha = (dd1 * a1 + dd2 * a2 + dd3 * a3 + d2 * d3 * np.cross(a3, a2)
                 + d1 * np.cross(d3 * a3 + d2 * a2, a1))
        return q, omega, alpha
