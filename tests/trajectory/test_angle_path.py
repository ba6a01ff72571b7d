"""AnglePath: a 1-joint group's angle through keyframes — continuity, derivatives, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from armctl.trajectory.angle_path import AnglePath
from armctl.errors import InputError, PlanningError

TIMES = np.array([0.0, 0.7, 1.5, 2.0, 3.2])
ANGLES = np.array([0.0, 1.2, -0.4, 2.5, 2.4])
EPS = 1e-9  # [s] either side of a knot: the analytic values there differ by (rate) x 2 EPS


def jumps(path: AnglePath, t: float):
    """|Δ velocity| and |Δ acceleration| across time t."""
    before, after = path.evaluate(t - EPS), path.evaluate(t + EPS)
    return abs(after.velocity - before.velocity), abs(after.acceleration - before.acceleration)


@pytest.mark.parametrize("interpolation", ["slerp", "c1", "c2"])
def test_keyframes_are_hit_exactly_and_derivatives_are_analytic(interpolation):
    path = AnglePath(TIMES, ANGLES, interpolation=interpolation,
                     **({"easing": "minimum-jerk"} if interpolation == "slerp" else {}))
    np.testing.assert_array_equal(path.evaluate(TIMES).angle, ANGLES)
    t = np.linspace(0.05, 3.15, 57)
    t = t[np.min(np.abs(t[:, None] - TIMES[None]), axis=1) > 1e-3]  # away from the knots
    h = 1e-6
    fd_velocity = (path.evaluate(t + h).angle - path.evaluate(t - h).angle) / (2 * h)
    fd_acceleration = (path.evaluate(t + h).velocity - path.evaluate(t - h).velocity) / (2 * h)
    np.testing.assert_allclose(path.evaluate(t).velocity, fd_velocity, atol=1e-6)
    np.testing.assert_allclose(path.evaluate(t).acceleration, fd_acceleration, atol=1e-5)


def test_minimum_jerk_stops_at_every_keyframe():
    path = AnglePath(TIMES, ANGLES, easing="minimum-jerk")
    sample = path.evaluate(TIMES)
    np.testing.assert_allclose(sample.velocity, 0.0, atol=1e-12)
    np.testing.assert_allclose(sample.acceleration, 0.0, atol=1e-12)


def test_c1_velocity_and_c2_acceleration_are_continuous_and_c2_is_the_clamped_cubic_spline():
    c1, c2 = AnglePath(TIMES, ANGLES, interpolation="c1"), AnglePath(TIMES, ANGLES, interpolation="c2")
    for t in TIMES[1:-1]:
        dv1, da1 = jumps(c1, t)
        dv2, da2 = jumps(c2, t)
        assert dv1 <= 1e-6 and dv2 <= 1e-6 and da2 <= 1e-5
        assert da1 > 1e-3  # C1 only: the check can see a jump
    reference = CubicSpline(TIMES, ANGLES, bc_type="clamped")  # zero slope at both ends: at rest
    t = np.linspace(0, 3.2, 301)
    np.testing.assert_allclose(c2.evaluate(t).angle, reference(t), atol=1e-12)
    np.testing.assert_allclose(c2.evaluate(t).velocity, reference(t, 1), atol=1e-10)


@given(st.lists(st.floats(-3, 3), min_size=3, max_size=8), st.floats(0.1, 2.0))
def test_c2_matches_scipy_for_any_keyframes(angles, step):
    times = np.arange(len(angles)) * step
    path = AnglePath(times, angles, interpolation="c2")
    t = np.linspace(0, times[-1], 50)
    np.testing.assert_allclose(path.evaluate(t).angle, CubicSpline(times, angles, bc_type="clamped")(t),
                               atol=1e-9)


def test_times_outside_the_range_and_bad_keyframes_are_refused():
    path = AnglePath(TIMES, ANGLES)
    with pytest.raises(PlanningError, match=r"time 3\.5 s is outside the path's range \[0, 3\.2\] s"):
        path.evaluate([1.0, 3.5])
    assert path.evaluate(3.5, clamp=True).angle == ANGLES[-1]
    with pytest.raises(InputError, match="keyframe times must increase strictly"):
        AnglePath([0, 1, 1], [0, 1, 2])
    with pytest.raises(InputError, match="expected two equal shapes"):
        AnglePath([0, 1], [0, 1, 2])
    with pytest.raises(InputError, match="interpolation must be 'slerp', 'c1' or 'c2'; got 'bezier'"):
        AnglePath([0, 1], [0, 1], interpolation="bezier")
