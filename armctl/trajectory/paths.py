"""Orientation paths over time for joint groups, and the Trajectory that bundles them.

`OrientationPath` carries a 3-joint group through timed orientation keyframes on S³,
`DirectionPath` a 2-joint group's pointing direction through timed directions on S²;
`Trajectory` samples one path per group at the same times. Evaluation is vectorized over
any array of times (segments found by searchsorted). Angular velocity and acceleration
are analytic and given in the frame the keyframes are given in (q̇ = ½ ω q).

Interpolations: "slerp" (C0: great arcs, constant angular velocity per segment with
"linear" easing; "minimum-jerk" easing stops at every keyframe), "c1" (cumulative Bézier
with Catmull-Rom tangents, `armctl.trajectory.curves`), "c2" (rotation-vector cubic spline with
continuous angular acceleration, `armctl.trajectory.spline`). The smooth ones take `boundary`:
"rest" (default: ω = 0 at the first and last keyframe) or "mean" (the end segments'
mean angular velocity, as scipy's RotationSpline). A DirectionPath takes the same three:
great arcs for "slerp", and for "c1" / "c2" the direction carried by the smooth S³ curve
through its swing chain.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from armctl import rotation
from armctl.trajectory.curves import BOUNDARIES, CumulativeBezier, GreatArcs, segment_rotvecs, sphere_slerp, swing_chain
from armctl.errors import InputError, PlanningError, ShapeError
from armctl.trajectory.spline import RotvecSpline
from armctl.trajectory.timing import check_easing, eased_segments, scale_segments

__all__ = ["INTERPOLATIONS", "PathSample", "DirectionSample", "OrientationPath", "DirectionPath",
           "Trajectory", "sphere_slerp"]

INTERPOLATIONS = ("slerp", "c1", "c2")


class PathSample(NamedTuple):
    """An orientation path at some times t (...)."""

    orientation: np.ndarray           # (..., 4) unit quaternions, w x y z
    angular_velocity: np.ndarray      # (..., 3) [rad/s], keyframe frame (q̇ = ½ ω q)
    angular_acceleration: np.ndarray  # (..., 3) [rad/s²], keyframe frame


class DirectionSample(NamedTuple):
    """A direction path at some times t (...)."""

    direction: np.ndarray             # (..., 3) unit vectors
    angular_velocity: np.ndarray      # (..., 3) [rad/s] = d × ḋ
    angular_acceleration: np.ndarray  # (..., 3) [rad/s²] = d × d̈


class _Timeline:
    """Keyframe times (n,) [s], strictly increasing, and the lookup of (segment, τ) for any times."""

    def __init__(self, times, count: int):
        times = np.array(times, dtype=float)  # a copy: the caller's array may change later
        if times.ndim != 1 or len(times) != count:
            raise ShapeError(f"times: expected shape ({count},), one per keyframe, got shape {times.shape}")
        if count < 2:
            raise PlanningError(f"a path needs at least 2 keyframes, got {count}")
        if not np.all(np.isfinite(times)):
            raise InputError("times: contains NaN or infinity")
        steps = np.diff(times)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0])
            raise PlanningError(f"times must increase strictly: times[{k}] = {times[k]:.6g} s, "
                                f"times[{k + 1}] = {times[k + 1]:.6g} s")
        times.flags.writeable = steps.flags.writeable = False
        self.times, self.h = times, steps

    def locate(self, t, clamp: bool):
        """Segment indices and τ in [0, 1], shaped like t, and the mask of clamped times (None if none).

        Outside [start, end] PlanningError unless clamp. τ needs no clipping: for t_k ≤ t ≤ t_{k+1}
        rounding is monotone, so 0 ≤ fl(t − t_k) ≤ fl(t_{k+1} − t_k) = h_k.
        """
        t = np.asarray(t, dtype=float)
        start, end = self.times[0], self.times[-1]
        held = None
        if t.size and not (t.min() >= start and t.max() <= end):  # also catches NaN
            if not np.all(np.isfinite(t)):
                raise InputError("t: contains NaN or infinity")
            held = (t < start) | (t > end)
            if not clamp:
                raise PlanningError(f"time {float(t[held].flat[0]):.6g} s is outside the path's range "
                                    f"[{start:.6g}, {end:.6g}] s ({int(np.count_nonzero(held))} time(s) outside); "
                                    "pass clamp=True to hold the end keyframes")
            t = np.clip(t, start, end)
        segment = np.searchsorted(self.times[1:-1], t, side="right")  # in 0 … n−2 for t in [start, end]
        tau = (t - np.take(self.times, segment)) / np.take(self.h, segment)
        return segment, tau, held


def _keyframes(values, count_name: str, size: int) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 2 or array.shape[1] != size:
        raise ShapeError(f"{count_name}: expected shape (n, {size}), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{count_name}: contains NaN or infinity")
    length = np.linalg.norm(array, axis=1)
    if np.any(length == 0):
        k = int(np.flatnonzero(length == 0)[0])
        raise InputError(f"{count_name}[{k}] is zero: not a {'rotation' if size == 4 else 'direction'}")
    return array / length[:, None]


def _still(held: np.ndarray | None, omega: np.ndarray, alpha: np.ndarray):
    """ω and α set to 0 where the time was clamped (the path holds its end keyframe)."""
    if held is not None and held.any():
        omega, alpha = np.where(held[..., None], 0.0, omega), np.where(held[..., None], 0.0, alpha)
    return omega, alpha


def _easings(easing, segments: int) -> tuple[str, ...]:
    names = (easing,) * segments if isinstance(easing, str) else tuple(easing)
    if len(names) != segments:
        raise ShapeError(f"easing: expected one name or {segments} names (one per segment), got {len(names)}")
    return tuple(check_easing(name) for name in names)


class _EasedArcs:
    """Great arcs on Sⁿ traversed with per-segment easing: (segment, τ) -> point, tangent, ṡ, s̈."""

    def __init__(self, points: np.ndarray, timeline: _Timeline, easing):
        self.arcs = GreatArcs(points)
        self.easing = _easings(easing, len(timeline.h))
        self._eased = eased_segments(self.easing)
        self._linear = not self._eased.any()
        self.timeline = timeline

    def parameter(self, segment, tau):
        """s at (segment, τ) (τ itself when every segment is linear)."""
        if self._linear:
            return tau
        return scale_segments(self._eased, segment, tau).s

    def scaling(self, segment, tau):
        """s, ds/dt [1/s], d²s/dt² [1/s²] at (segment, τ)."""
        s, ds, dds = scale_segments(self._eased, segment, tau)
        h = np.take(self.timeline.h, segment)
        return s, ds / h, dds / (h * h)


class _KeyframePath:
    """What both paths share: keyframe points (n, d) at times (n,) [s], lookup, exact keyframes."""

    _size = 4

    def __init__(self, times, points: np.ndarray):
        self._points = points
        points.flags.writeable = False
        self._timeline = _Timeline(times, len(points))

    times = property(lambda self: self._timeline.times, doc="(n,) keyframe times [s]")
    start = property(lambda self: float(self._timeline.times[0]), doc="first keyframe time [s]")
    end = property(lambda self: float(self._timeline.times[-1]), doc="last keyframe time [s]")
    duration = property(lambda self: self.end - self.start, doc="end − start [s]")

    @classmethod
    def from_waypoints(cls, waypoints: Sequence[tuple[float, object]], **options):
        """From (time [s], keyframe) pairs (quaternion (4,) or direction (3,)); options as the constructor."""
        times, points = zip(*waypoints) if waypoints else ((), ())
        return cls(np.array(times, dtype=float), np.array(points, dtype=float).reshape(-1, cls._size),
                   **options)

    def _snap(self, p, segment, tau):
        """Keyframes exactly at τ = 0 and τ = 1 (the curves reach them only to rounding)."""
        shape, flat, segment, tau = p.shape, p.reshape(-1, p.shape[-1]), np.ravel(segment), np.ravel(tau)
        for end in (0, 1):
            at = np.flatnonzero(tau == end)
            flat[at] = self._points[segment[at] + end]
        return flat.reshape(shape)


class OrientationPath(_KeyframePath):
    """One joint group's orientation through timed keyframes on S³.

    times: (n,) strictly increasing [s]; orientations: (n, 4) quaternions (normalised and
    canonicalized here, so q and −q give the same path); interpolation: "slerp" | "c1" |
    "c2"; easing ("slerp" only): one of EASINGS or a sequence of n−1 of them; boundary
    ("c1", "c2"): "rest" | "mean".
    """

    def __init__(self, times, orientations, *, interpolation: str = "slerp", easing="linear",
                 boundary: str = "rest"):
        super().__init__(times, rotation.canonicalize(_keyframes(orientations, "orientations", 4)))
        if interpolation not in INTERPOLATIONS:
            raise InputError(f"interpolation must be one of {', '.join(map(repr, INTERPOLATIONS))}; "
                             f"got {interpolation!r}")
        if boundary not in BOUNDARIES:
            raise InputError(f"boundary must be one of {', '.join(map(repr, BOUNDARIES))}; got {boundary!r}")
        self.orientations = self._points
        self.interpolation = interpolation
        h = self._timeline.h
        if interpolation == "slerp":
            self._arcs = _EasedArcs(self.orientations, self._timeline, easing)
            self._phi = segment_rotvecs(self.orientations)
            self._curve = None
        else:
            if not all(name == "linear" for name in _easings(easing, len(h))):
                raise InputError(f"easing applies to interpolation='slerp' only; {interpolation!r} sets its "
                                 "own timing (use boundary='rest' to start and stop at rest)")
            spline = CumulativeBezier if interpolation == "c1" else RotvecSpline
            self._curve = spline(self.orientations, h, boundary)

    def orientation(self, t, *, clamp: bool = False) -> np.ndarray:
        """Orientations (..., 4) at times t (...) [s] (cheaper than `evaluate`)."""
        segment, tau, _ = self._timeline.locate(t, clamp)
        if self._curve is None:
            q = self._arcs.arcs.point(segment, self._arcs.parameter(segment, tau))
        else:
            q = self._curve.orientation(segment, tau)
        return self._snap(q, segment, tau)

    def evaluate(self, t, *, clamp: bool = False) -> PathSample:
        """Orientation, angular velocity and acceleration at times t (...) [s].

        Times outside [start, end] raise PlanningError unless clamp=True, which holds the
        end keyframe there with ω = α = 0. At an interior keyframe time the segment that
        starts there is evaluated (what matters only where ω or α jumps: C0, or α of C1).
        """
        segment, tau, held = self._timeline.locate(t, clamp)
        if self._curve is None:
            s, ds, dds = self._arcs.scaling(segment, tau)
            phi = np.take(self._phi, segment, axis=0)
            q, omega, alpha = self._arcs.arcs.point(segment, s), ds[..., None] * phi, dds[..., None] * phi
        else:
            q, omega, alpha = self._curve.sample(segment, tau)
        return PathSample(self._snap(q, segment, tau), *_still(held, omega, alpha))


class DirectionPath(_KeyframePath):
    """A 2-joint group's pointing direction through timed unit vectors on S².

    times: (n,) strictly increasing [s]; directions: (n, 3) (normalised here); consecutive
    directions must not be opposite. interpolation "slerp": great arcs (the geometric
    formula), with easing one of EASINGS or n−1 of them. "c1" | "c2" (with `boundary`): the
    direction d_0 carried by the smooth S³ curve through the swing chain q_k (R(q_k) d_0 =
    d_k, `armctl.trajectory.curves.swing_chain`), so d is C1 | C2 like that curve.
    """

    _size = 3

    def __init__(self, times, directions, *, interpolation: str = "slerp", easing="linear",
                 boundary: str = "rest"):
        super().__init__(times, _keyframes(directions, "directions", 3))
        self.directions = self._points
        self.interpolation = interpolation
        if interpolation == "slerp":
            self._arcs, self._lift = _EasedArcs(self.directions, self._timeline, easing), None
        elif interpolation in INTERPOLATIONS:
            self._lift = OrientationPath(self.times, swing_chain(self.directions), interpolation=interpolation,
                                         easing=easing, boundary=boundary)
        else:
            raise InputError(f"interpolation must be one of {', '.join(map(repr, INTERPOLATIONS))}; "
                             f"got {interpolation!r}")

    def orientation(self, t, *, clamp: bool = False) -> np.ndarray:
        """Directions (..., 3) at times t (...) [s] (named like OrientationPath's for Trajectory)."""
        segment, tau, _ = self._timeline.locate(t, clamp)
        if self._lift is None:
            d = self._arcs.arcs.point(segment, self._arcs.parameter(segment, tau))
        else:
            d = rotation.rotate(self._lift.orientation(t, clamp=clamp), self.directions[0])
        return self._snap(d, segment, tau)

    def evaluate(self, t, *, clamp: bool = False) -> DirectionSample:
        """Direction d, ω = d × ḋ [rad/s] and α = d × d̈ [rad/s²] at times t (...) [s]."""
        segment, tau, held = self._timeline.locate(t, clamp)
        if self._lift is None:
            s, ds, dds = self._arcs.scaling(segment, tau)
            d = self._snap(self._arcs.arcs.point(segment, s), segment, tau)
            turn = np.cross(d, self._arcs.arcs.tangent(segment, s))  # d × dp/ds: the arc's axis · Ω
            # ḋ = ṡ p', d̈ = s̈ p' − ṡ² Ω² d, so d × ḋ = ṡ (d × p') and d × d̈ = s̈ (d × p')
            return DirectionSample(d, *_still(held, ds[..., None] * turn, dds[..., None] * turn))
        q, omega, alpha = self._lift.evaluate(t, clamp=clamp)
        d = self._snap(rotation.rotate(q, self.directions[0]), segment, tau)
        # ḋ = ω × d, d̈ = α × d + ω × ḋ; d × ḋ = ω − (ω·d) d (the twist about d is dropped)
        d_dot = np.cross(omega, d)
        d_ddot = np.cross(alpha, d) + np.cross(omega, d_dot)
        return DirectionSample(d, np.cross(d, d_dot), np.cross(d, d_ddot))


class Trajectory:
    """One path per joint group over a common time span [0, duration] [s].

    paths: {group: OrientationPath | DirectionPath}, each starting at 0 and ending at the
    same time.
    """

    def __init__(self, paths: Mapping[str, OrientationPath | DirectionPath]):
        if not paths:
            raise PlanningError("a trajectory needs at least one group path")
        self.paths = dict(paths)
        ends = {name: path.end for name, path in self.paths.items()}
        for name, path in self.paths.items():
            if path.start != 0.0:
                raise PlanningError(f"group {name!r}: its path starts at {path.start:.6g} s; every path "
                                    "of a trajectory starts at 0 s")
        if len(set(ends.values())) > 1:
            listed = ", ".join(f"{name} {end:.6g} s" for name, end in ends.items())
            raise PlanningError(f"the group paths end at different times ({listed}); give every group "
                                "the same final time")
        self.duration = next(iter(ends.values()))

    @classmethod
    def from_keyframes(cls, times, keyframes: Mapping[str, object], *, interpolation: str = "slerp",
                       easing="linear", boundary: str = "rest") -> Trajectory:
        """All groups through keyframes at the same times (n,) [s], starting at 0.

        keyframes: {group: (n, 4) quaternions -> OrientationPath, or (n, 3) directions ->
        DirectionPath}, all with the same interpolation, easing and boundary.
        """
        paths = {}
        for name, values in keyframes.items():
            values = np.asarray(values, dtype=float)
            kind = DirectionPath if values.ndim == 2 and values.shape[1] == 3 else OrientationPath
            paths[name] = kind(times, values, interpolation=interpolation, easing=easing, boundary=boundary)
        return cls(paths)

    def sample(self, t, *, clamp: bool = False) -> dict[str, np.ndarray]:
        """{group: (..., 4) quaternions, or (..., 3) directions for a DirectionPath} at times t (...) [s]."""
        return {name: path.orientation(t, clamp=clamp) for name, path in self.paths.items()}

    def sample_full(self, t, *, clamp: bool = False) -> dict[str, PathSample | DirectionSample]:
        """{group: PathSample or DirectionSample} at times t (...) [s]."""
        return {name: path.evaluate(t, clamp=clamp) for name, path in self.paths.items()}

