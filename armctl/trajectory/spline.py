"""A C2 orientation spline: rotation-vector cubics per segment with continuous ω and α.

Segment k (duration h_k) from canonicalized keyframe q_k to q_{k+1} is

    q(t) = exp(θ(t)) q_k,   θ(t) = ω_k t + c2 t² + c3 t³,   t ∈ [0, h_k],

θ a rotation vector in the keyframes' frame, θ(0) = 0 and θ(h_k) = φ_k (the rotation
vector of q_{k+1} q_k⁻¹). The same construction as scipy's RotationSpline (which writes
q_k exp(θ) in the body frame) and as Kang & Park (1999, "Cubic spline algorithms for
orientation interpolation", Int. J. Numer. Meth. Eng. 46).

Angular velocity and acceleration (q̇ = ½ ω q) follow from the left Jacobian of SO(3),

    J(θ) v = v + a θ × v + b θ × (θ × v),  a = (1 − cos x)/x²,  b = (x − sin x)/x³,  x = |θ|,
    ω = J(θ) θ̇,
    α = J(θ) θ̈ + ȧ θ × θ̇ + ḃ θ × (θ × θ̇) + b θ̇ × (θ × θ̇),
    ȧ = c (θ·θ̇),  ḃ = d (θ·θ̇),  c = a'(x)/x,  d = b'(x)/x,

with Taylor series for x < 0.5 (the closed forms of c and d cancel badly there).
Hermite conditions θ̇(0) = ω_k, θ̇(h) = J(φ_k)⁻¹ ω_{k+1} give c2 = 3φ/h² − (2ω_k + r)/h and c3 = (ω_k + r)/h² − 2φ/h³ with r = J(φ_k)⁻¹ ω_{k+1}.
Equal α on both sides of an interior keyframe k gives, for the unknown ω_k,

    2/h_{k−1} J(φ_{k−1}) ω_{k−1} + 4 (1/h_{k−1} + 1/h_k) ω_k + 2/h_k J(φ_k)⁻¹ ω_{k+1}
        = 6 φ_{k−1}/h_{k−1}² + 6 φ_k/h_k² − N_{k−1}(ω_k),

N the last three terms of α at the end of segment k−1 (quadratic in ω_k). The block
tridiagonal system is solved by block Thomas elimination inside Newton's method on the
whole nonlinear system (∂N/∂ω_k is one 3×3 block on the diagonal). scipy iterates N to a
fixed point instead, at most 10 times, which can stop short or diverge on fast segments.
"""

from __future__ import annotations

import math

import numpy as np

from armctl import rotation
from armctl.trajectory.curves import boundary_rates, segment_rotvecs
from armctl.errors import PlanningError

__all__ = ["RotvecSpline", "jacobian_terms", "apply_jacobian"]

_SERIES_BELOW = 0.5  # [rad] |θ| under which the Jacobian coefficients use their Taylor series
_SERIES_TERMS = 7     # powers x⁰ … x¹²: truncation below 1e-17 at x = 0.5
_MAX_ITERATIONS = 50
_TOLERANCE = 1e-12
_SERIES = np.array([[(-1) ** k / math.factorial(2 * k + 2) for k in range(_SERIES_TERMS)],
                    [(-1) ** k / math.factorial(2 * k + 3) for k in range(_SERIES_TERMS)],
                    [(-1) ** (k + 1) * (2 * k + 2) / math.factorial(2 * k + 4) for k in range(_SERIES_TERMS)],
                    [(-1) ** (k + 1) * (2 * k + 2) / math.factorial(2 * k + 5) for k in range(_SERIES_TERMS)]])


def jacobian_terms(x: np.ndarray):
    """a, b, c, d (each shaped like x) of the left Jacobian at rotation angles x = |θ| [rad].

    Series (k ≥ 0): a = Σ (−1)^k x^2k/(2k+2)!, b = Σ (−1)^k x^2k/(2k+3)!, and their
    derivatives over x: c = Σ (−1)^(k+1) (2k+2) x^2k/(2k+4)!, d = Σ (−1)^(k+1) (2k+2) x^2k/(2k+5)!.
    """
    x = np.asarray(x, dtype=float)
    flat = x.ravel()
    out = np.empty((4, flat.size))
    small = flat < _SERIES_BELOW
    near, far = np.flatnonzero(small), np.flatnonzero(~small)
    if near.size:  # the four series at once, Horner's rule in x²
        x2 = flat[near] ** 2
        total = np.repeat(_SERIES[:, -1:], near.size, axis=1)
        for k in range(_SERIES_TERMS - 2, -1, -1):
            total *= x2
            total += _SERIES[:, k:k + 1]
        out[:, near] = total
    if far.size:
        y = flat[far]
        y2 = y * y
        sin, one_minus_cos = np.sin(y), 2.0 * np.sin(0.5 * y) ** 2
        out[0, far] = one_minus_cos / y2
        out[1, far] = (y - sin) / (y2 * y)
        out[2, far] = (y * sin - 2.0 * one_minus_cos) / (y2 * y2)
        out[3, far] = (y * one_minus_cos - 3.0 * (y - sin)) / (y2 * y2 * y)
    return tuple(row.reshape(x.shape) for row in out)


# Vectors below are component-first, (3, ...): arithmetic then runs on long contiguous rows.

def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u × v of component-first vectors (3, ...)."""
    return np.stack([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])


def apply_jacobian(theta, v, a, b) -> np.ndarray:
    """J(θ) v (3, ...) of component-first θ, v (3, ...) given the coefficients a, b (...) of |θ|."""
    cross = _cross(theta, v)
    return v + a * cross + b * _cross(theta, cross)


def _jacobian_rate(theta, theta_dot, b, c, d, cross=None) -> np.ndarray:
    """N = (d/dt J(θ)) θ̇ (3, ...), the part of α that does not come from θ̈ (component-first)."""
    cross = _cross(theta, theta_dot) if cross is None else cross
    speed = np.einsum("i...,i...->...", theta, theta_dot)
    return (c * speed) * cross + (d * speed) * _cross(theta, cross) + b * _cross(theta_dot, cross)


def _skew(theta: np.ndarray) -> np.ndarray:
    """[θ]× (..., 3, 3) of θ (..., 3): [θ]× x = θ × x."""
    return np.cross(theta[..., None, :], -np.eye(3))


def _jacobian_matrices(theta: np.ndarray) -> np.ndarray:
    """J(θ) = I + a [θ]× + b [θ]×² as matrices (..., 3, 3) of θ (..., 3)."""
    a, b, _, _ = jacobian_terms(np.linalg.norm(theta, axis=-1))
    skew = _skew(theta)
    return np.eye(3) + a[..., None, None] * skew + b[..., None, None] * (skew @ skew)


def _jacobian_rate_derivative(theta, theta_dot, b, c, d) -> np.ndarray:
    """∂N/∂θ̇ (..., 3, 3) of `_jacobian_rate` at fixed θ, with θ, θ̇ (..., 3) (for Newton's method)."""
    v, cross = theta_dot, np.cross(theta, theta_dot)
    speed = np.einsum("...i,...i->...", theta, v)[..., None, None]
    skew = _skew(theta)
    outer = lambda x, y: x[..., :, None] * y[..., None, :]  # noqa: E731
    return (c[..., None, None] * (outer(cross, theta) + speed * skew)
            + d[..., None, None] * (outer(np.cross(theta, cross), theta) + speed * skew @ skew)
            + b[..., None, None] * (2.0 * outer(theta, v) - speed * np.eye(3) - outer(v, theta)))


class _BlockTridiagonal:
    """Factorization of a block tridiagonal system (m blocks of 3×3): lower, diagonal, upper (m, 3, 3)."""

    def __init__(self, lower: np.ndarray, diagonal: np.ndarray, upper: np.ndarray):
        m = len(diagonal)
        self.lower, self.upper = lower, upper
        self.pivot_inv = np.empty((m, 3, 3))
        self.multiplier = np.zeros((m, 3, 3))
        pivot = diagonal[0]
        self.pivot_inv[0] = np.linalg.inv(pivot)
        for i in range(1, m):
            self.multiplier[i] = lower[i] @ self.pivot_inv[i - 1]
            pivot = diagonal[i] - self.multiplier[i] @ upper[i - 1]
            self.pivot_inv[i] = np.linalg.inv(pivot)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        m = len(rhs)
        y = rhs.copy()
        for i in range(1, m):
            y[i] -= self.multiplier[i] @ y[i - 1]
        x = np.empty_like(y)
        x[-1] = self.pivot_inv[-1] @ y[-1]
        for i in range(m - 2, -1, -1):
            x[i] = self.pivot_inv[i] @ (y[i] - self.upper[i] @ x[i + 1])
        return x


def _knot_rates(phi: np.ndarray, h: np.ndarray, boundary: str) -> np.ndarray:
    """Angular velocities (n, 3) [rad/s] at the keyframes that make α continuous (Newton's method)."""
    n = len(phi) + 1
    rates = np.empty((n, 3))
    rates[0], rates[-1] = boundary_rates(phi, h, boundary)
    if n == 2:
        return rates
    jac = _jacobian_matrices(phi)
    jac_inv = np.linalg.inv(jac)
    lower = 2.0 * jac[:-1] / h[:-1, None, None]        # coefficient of ω_{k−1}, k = 1..n−2
    upper = 2.0 * jac_inv[1:] / h[1:, None, None]       # coefficient of ω_{k+1}
    diagonal = 4.0 * (1.0 / h[:-1] + 1.0 / h[1:])[:, None, None] * np.eye(3)
    rhs = 6.0 * (phi[:-1] / (h[:-1] ** 2)[:, None] + phi[1:] / (h[1:] ** 2)[:, None])
    rhs[0] -= lower[0] @ rates[0]
    rhs[-1] -= upper[-1] @ rates[-1]
    _, b, c, d = jacobian_terms(np.linalg.norm(phi[:-1], axis=-1))
    omega = (phi[:-1] + phi[1:]) / (h[:-1] + h[1:])[:, None]  # Catmull-Rom start
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(_MAX_ITERATIONS):
            end_rate = np.einsum("kij,kj->ki", jac_inv[:-1], omega)  # θ̇ at the end of segment k−1
            residual = np.einsum("kij,kj->ki", diagonal, omega) - rhs
            residual[1:] += np.einsum("kij,kj->ki", lower[1:], omega[:-1])
            residual[:-1] += np.einsum("kij,kj->ki", upper[:-1], omega[1:])
            residual += _jacobian_rate(phi[:-1].T, end_rate.T, b, c, d).T
            slope = _jacobian_rate_derivative(phi[:-1], end_rate, b, c, d) @ jac_inv[:-1]
            step = _BlockTridiagonal(lower, diagonal + slope, upper).solve(residual)
            omega = omega - step
            if not np.all(np.isfinite(omega)):
                break
            if np.all(np.abs(step) <= _TOLERANCE * (1.0 + np.abs(omega))):
                rates[1:-1] = omega
                return rates
    raise PlanningError(
        f"the C2 spline's angular velocities did not converge in {_MAX_ITERATIONS} Newton iterations "
        "(segments turn too far for their durations); use interpolation='c1' or add keyframes")


class RotvecSpline:
    """C2 curve through canonicalized keyframes (n, 4) at segment durations h (n-1,) [s]."""

    def __init__(self, keyframes: np.ndarray, h: np.ndarray, boundary: str):
        self.keyframes, self.h = keyframes, h
        phi = segment_rotvecs(keyframes)
        rates = _knot_rates(phi, h, boundary)
        end = np.einsum("kij,kj->ki", np.linalg.inv(_jacobian_matrices(phi)), rates[1:])
        hh = h[:, None]
        # θ(t) = ((c3 t + c2) t + c1) t, t [s] from the segment start; kept component-first (3, n-1)
        self.c1 = np.ascontiguousarray(rates[:-1].T)
        self.c2 = np.ascontiguousarray((3.0 * phi / hh ** 2 - (2.0 * rates[:-1] + end) / hh).T)
        self.c3 = np.ascontiguousarray(((rates[:-1] + end) / hh ** 2 - 2.0 * phi / hh ** 3).T)

    def _rotvec(self, segment, tau):
        t = tau * np.take(self.h, segment)
        c1, c2, c3 = (np.take(c, segment, axis=1) for c in (self.c1, self.c2, self.c3))
        theta = c3 * t  # Horner's rule in place: no (3, N) temporaries
        theta += c2
        theta *= t
        theta += c1
        theta *= t
        return t, c1, c2, c3, theta

    def _orientation(self, segment, theta):
        return rotation.qmul(rotation.from_rotvec(np.moveaxis(theta, 0, -1)),
                             np.take(self.keyframes, segment, axis=0))

    def orientation(self, segment: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q (..., 4) on `segment` at τ."""
        return self._orientation(segment, self._rotvec(segment, tau)[-1])

    def sample(self, segment: np.ndarray, tau: np.ndarray):
        """q (..., 4), ω (..., 3) [rad/s], α (..., 3) [rad/s²] on `segment` at τ."""
        t, c1, c2, c3, theta = self._rotvec(segment, tau)
        theta_dot = (3.0 * c3 * t + 2.0 * c2) * t + c1
        theta_ddot = 6.0 * c3 * t + 2.0 * c2
        a, b, c, d = jacobian_terms(np.sqrt(np.einsum("i...,i...->...", theta, theta)))
        cross = _cross(theta, theta_dot)
        omega = theta_dot + a * cross + b * _cross(theta, cross)  # J(θ) θ̇
        alpha = apply_jacobian(theta, theta_ddot, a, b) + _jacobian_rate(theta, theta_dot, b, c, d, cross)
        return self._orientation(segment, theta), np.moveaxis(omega, 0, -1), np.moveaxis(alpha, 0, -1)
