"""A 1-joint group's path: its angle on S¹ through timed keyframes.

An angle is interpolated as a number, not as a rotation, so a move of more than 180°
inside the joint's limits goes the way the limits allow. The same three
interpolations as the orientation paths:

- "slerp": piecewise linear in the angle with each segment's time scaling (constant
  angular speed, or minimum-jerk to stop at every keyframe) — slerp restricted to S¹;
- "c1": cubic Hermite with Catmull-Rom slopes (θ_{k+1} − θ_{k−1}) / (t_{k+1} − t_{k−1});
- "c2": cubic spline, continuous acceleration.
Both smooth curves start and end at rest (zero slope at the first and last keyframe).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from armctl.errors import InputError, PlanningError
from armctl.trajectory.paths import INTERPOLATIONS
from armctl.trajectory.timing import eased_segments, scale_segments


class AngleSample(NamedTuple):
    angle: np.ndarray  # (...) [rad]
    velocity: np.ndarray  # (...) [rad/s]
    acceleration: np.ndarray  # (...) [rad/s²]


class AnglePath:
    """Angle [rad] over time [s] through keyframes (times (n,), angles (n,))."""

    def __init__(self, times, angles, *, interpolation: str = "slerp", easing="linear"):
        self.times = np.asarray(times, dtype=float)
        self.angles = np.asarray(angles, dtype=float)
        if self.times.ndim != 1 or self.times.shape != self.angles.shape or len(self.times) < 2:
            raise InputError(f"times and angles: expected two equal shapes (n,) with n ≥ 2, got "
                             f"{self.times.shape} and {self.angles.shape}")
        if not np.all(np.diff(self.times) > 0):
            raise InputError("times: keyframe times must increase strictly")
        if interpolation not in INTERPOLATIONS:
            *first, last = map(repr, INTERPOLATIONS)
            raise InputError(f"interpolation must be {', '.join(first)} or {last}; got {interpolation!r}")
        segments = len(self.times) - 1
        self.easings = (easing,) * segments if isinstance(easing, str) else tuple(easing)
        if len(self.easings) != segments:
            raise InputError(f"easing: expected 1 or {segments} names, got {len(self.easings)}")
        self._eased = eased_segments(self.easings)  # checks the names
        self.interpolation = interpolation
        h = np.diff(self.times)
        if interpolation == "c1":
            self.slopes = _catmull_rom_slopes(self.times, self.angles)
        elif interpolation == "c2":
            self.slopes = _spline_slopes(h, self.angles)

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    @property
    def duration(self) -> float:
        return self.end - self.start

    def evaluate(self, t, *, clamp: bool = False) -> AngleSample:
        """Angle, angular velocity and acceleration at times t (any shape) [s]."""
        t = np.asarray(t, dtype=float)
        if not clamp and (np.any(t < self.start) or np.any(t > self.end)):
            bad = t[(t < self.start) | (t > self.end)].flat[0]
            raise PlanningError(f"time {bad:g} s is outside the path's range [{self.start:g}, {self.end:g}] s")
        t = np.clip(t, self.start, self.end)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        h = self.times[k + 1] - self.times[k]
        tau = (t - self.times[k]) / h
        a0, a1 = self.angles[k], self.angles[k + 1]
        if self.interpolation == "slerp":
            s = scale_segments(self._eased, k, tau)
            delta = a1 - a0
            return AngleSample(a0 + s.s * delta, s.ds * delta / h, s.dds * delta / h**2)
        m0, m1 = self.slopes[k] * h, self.slopes[k + 1] * h  # slopes per unit τ
        # cubic Hermite basis and its τ-derivatives
        t2, t3 = tau * tau, tau * tau * tau
        value = (2 * t3 - 3 * t2 + 1) * a0 + (t3 - 2 * t2 + tau) * m0 + (-2 * t3 + 3 * t2) * a1 + (t3 - t2) * m1
        d1 = (6 * t2 - 6 * tau) * a0 + (3 * t2 - 4 * tau + 1) * m0 + (-6 * t2 + 6 * tau) * a1 + (3 * t2 - 2 * tau) * m1
        d2 = (12 * tau - 6) * a0 + (6 * tau - 4) * m0 + (-12 * tau + 6) * a1 + (6 * tau - 2) * m1
        return AngleSample(value, d1 / h, d2 / h**2)


def _catmull_rom_slopes(times: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Slopes [rad/s] at the keyframes: central chords inside, 0 at both ends."""
    slopes = np.zeros_like(angles)
    slopes[1:-1] = (angles[2:] - angles[:-2]) / (times[2:] - times[:-2])
    return slopes


def _spline_slopes(h: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Slopes [rad/s] of the cubic spline with continuous second derivative, clamped to 0 at the ends.

    Continuity of the second derivative at interior knot k gives
    h_k m_{k-1} + 2 (h_{k-1} + h_k) m_k + h_{k-1} m_{k+1} = 3 (h_k δ_{k-1} + h_{k-1} δ_k),
    δ the chord slopes; a tridiagonal system solved here by the Thomas algorithm.
    """
    n = len(y)
    slopes = np.zeros(n)
    if n < 3:
        return slopes
    delta = np.diff(y) / h
    lower = h[1:].copy()  # coefficient of m_{k-1}, k = 1..n-2
    diag = 2.0 * (h[:-1] + h[1:])
    upper = h[:-1].copy()  # coefficient of m_{k+1}
    rhs = 3.0 * (h[1:] * delta[:-1] + h[:-1] * delta[1:])
    for i in range(1, n - 2):  # forward sweep
        w = lower[i] / diag[i - 1]
        diag[i] -= w * upper[i - 1]
        rhs[i] -= w * rhs[i - 1]
    inner = np.zeros(n - 2)
    inner[-1] = rhs[-1] / diag[-1]
    for i in range(n - 4, -1, -1):  # back substitution
        inner[i] = (rhs[i] - upper[i] * inner[i + 1]) / diag[i]
    slopes[1:-1] = inner
    return slopes
