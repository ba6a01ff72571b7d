"""armctl.trajectory.paths: orientation and direction paths over time, and the Trajectory.

Analytic ω and α are checked against central differences of the orientation computed
with scipy's Rotation, and the C2 curve against scipy's RotationSpline (quaternion order
converted in conftest.to_scipy).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import same_rotation_error, to_scipy
from scipy.spatial.transform import RotationSpline
from strategies import unit_quaternion_sequences

from armctl import rotation
from armctl.errors import InputError, PlanningError, ShapeError
from armctl.trajectory.paths import DirectionPath, OrientationPath, Trajectory, sphere_slerp

CURVES = [("slerp", {}), ("slerp", {"easing": "minimum-jerk"}), ("c1", {}), ("c2", {}),
          ("c1", {"boundary": "mean"}), ("c2", {"boundary": "mean"})]


def keyframe_set(seed: int, n: int, step=(0.5, 2.0), spread: float = 1.0):
    """Times (n,) from 0 and random orientations (n, 4), each a rotation of up to `spread`·π from the last."""
    rng = np.random.default_rng(seed)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(*step, n - 1))])
    turns = rng.normal(size=(n, 3))
    turns *= (spread * np.pi * rng.random(n) / np.linalg.norm(turns, axis=1))[:, None]
    return times, rotation.from_rotvec(np.cumsum(turns, axis=0))


def probe_times(times, count: int, margin: float) -> np.ndarray:
    """Times inside the segments, at least `margin` from every keyframe."""
    t = np.linspace(times[0], times[-1], count)
    return t[np.min(np.abs(t[:, None] - times[None, :]), axis=1) > margin]


def numeric_rates(path: OrientationPath, t: np.ndarray, step: float):
    """ω and α (keyframe frame) by central differences of the orientation only, via scipy."""
    def omega(t):
        forward, backward = to_scipy(path.orientation(t + step)), to_scipy(path.orientation(t - step))
        return (forward * backward.inv()).as_rotvec() / (2 * step)  # q(t+δ) q(t−δ)⁻¹ = exp(2δ ω)
    return omega(t), (omega(t + step) - omega(t - step)) / (2 * step)


def one_sided(path, knots):
    """Samples just before and just after each knot (one float step away)."""
    return path.evaluate(np.nextafter(knots, -np.inf)), path.evaluate(np.nextafter(knots, np.inf))


# --- keyframes, shapes, errors -------------------------------------------------------------

@pytest.mark.parametrize("interpolation, options", CURVES)
def test_keyframes_are_hit_exactly(interpolation, options):
    times, q = keyframe_set(1, 6)
    path = OrientationPath(times, q, interpolation=interpolation, **options)
    at_keyframes = path.evaluate(times)
    np.testing.assert_array_equal(at_keyframes.orientation, path.orientations)
    np.testing.assert_array_equal(path.orientation(times), path.orientations)
    assert same_rotation_error(path.orientations, q).max() <= 2e-16  # canonicalization may flip signs


@pytest.mark.parametrize("interpolation, options", CURVES)
def test_flipped_signs_give_the_same_path(interpolation, options):
    times, q = keyframe_set(2, 5)
    signs = np.array([1, -1, -1, 1, -1])[:, None]
    plain = OrientationPath(times, q, interpolation=interpolation, **options)
    flipped = OrientationPath(times, q * signs, interpolation=interpolation, **options)
    t = np.linspace(0, times[-1], 200)
    a, b = plain.evaluate(t), flipped.evaluate(t)
    assert same_rotation_error(a.orientation, b.orientation).max() <= 1e-15
    np.testing.assert_allclose(a.angular_velocity, b.angular_velocity, atol=1e-12)
    np.testing.assert_allclose(a.angular_acceleration, b.angular_acceleration, atol=1e-10)


def test_output_shapes_follow_t():
    times, q = keyframe_set(3, 4)
    path = OrientationPath(times, q, interpolation="c2")
    assert path.evaluate(1.0).orientation.shape == (4,)
    sample = path.evaluate(np.full((2, 3), 1.0))
    assert sample.orientation.shape == (2, 3, 4)
    assert sample.angular_velocity.shape == sample.angular_acceleration.shape == (2, 3, 3)
    assert (path.start, path.end, path.duration) == (0.0, times[-1], times[-1])


@pytest.mark.parametrize("interpolation", ["slerp", "c1", "c2"])
def test_empty_and_non_finite_times(interpolation):
    path = OrientationPath([0.0, 1.0, 2.0], keyframe_set(20, 3)[1], interpolation=interpolation)
    empty = path.evaluate(np.zeros((2, 0)))
    assert empty.orientation.shape == (2, 0, 4) and empty.angular_acceleration.shape == (2, 0, 3)
    with pytest.raises(InputError, match="t: contains NaN or infinity"):
        path.evaluate([0.5, np.nan])
    with pytest.raises(InputError, match="t: contains NaN or infinity"):
        path.orientation(np.inf, clamp=True)


def test_times_outside_the_range_raise_or_clamp():
    path = OrientationPath([0.0, 1.0, 2.5], keyframe_set(4, 3)[1])
    message = r"time 2\.6 s is outside the path's range \[0, 2\.5\] s \(2 time\(s\) outside\); pass clamp=True"
    with pytest.raises(PlanningError, match=message):
        path.evaluate([0.5, 2.6, -1.0])
    with pytest.raises(PlanningError, match=r"time -0\.001 s is outside the path's range \[0, 2\.5\] s"):
        path.orientation(-0.001)
    held = path.evaluate([-1.0, 3.0], clamp=True)
    np.testing.assert_array_equal(held.orientation, path.orientations[[0, -1]])
    assert not held.angular_velocity.any() and not held.angular_acceleration.any()


@pytest.mark.parametrize("kwargs, error, message", [
    ({"times": [0, 1, 1], "orientations": np.eye(4)[:3]}, PlanningError,
     r"times must increase strictly: times\[1\] = 1 s, times\[2\] = 1 s"),
    ({"times": [0, 1], "orientations": np.eye(4)[:3]}, ShapeError, r"times: expected shape \(3,\)"),
    ({"times": [0], "orientations": np.eye(4)[:1]}, PlanningError, "at least 2 keyframes, got 1"),
    ({"times": [0, 1], "orientations": np.eye(3)[:2]}, ShapeError, r"orientations: expected shape \(n, 4\)"),
    ({"times": [0, 1], "orientations": [[1, 0, 0, 0], [0, 0, 0, 0]]}, InputError, r"orientations\[1\] is zero"),
    ({"times": [0, np.nan], "orientations": np.eye(4)[:2]}, InputError, "times: contains NaN"),
    ({"times": [0, 1], "orientations": np.eye(4)[:2], "interpolation": "squad"}, InputError,
     "interpolation must be one of 'slerp', 'c1', 'c2'; got 'squad'"),
    ({"times": [0, 1], "orientations": np.eye(4)[:2], "interpolation": "c2", "easing": "minimum-jerk"},
     InputError, "easing applies to interpolation='slerp' only"),
    ({"times": [0, 1, 2], "orientations": np.eye(4)[:3], "easing": ["linear"]}, ShapeError,
     r"easing: expected one name or 2 names \(one per segment\), got 1"),
    ({"times": [0, 1], "orientations": np.eye(4)[:2], "boundary": "free"}, InputError,
     "boundary must be one of 'rest', 'mean'; got 'free'"),
])
def test_bad_input_is_refused_with_a_clear_message(kwargs, error, message):
    with pytest.raises(error, match=message):
        OrientationPath(**kwargs)


def test_paths_keep_their_own_read_only_keyframes():
    times, q = keyframe_set(21, 3)
    path = OrientationPath(times, q)
    before = path.orientation(0.7)
    times[1] += 0.5
    q[1] = [1.0, 0.0, 0.0, 0.0]
    np.testing.assert_array_equal(path.orientation(0.7), before)
    with pytest.raises(ValueError, match="read-only"):
        path.orientations[0, 0] = 2.0
    with pytest.raises(ValueError, match="read-only"):
        path.times[0] = 1.0


def test_from_waypoints_equals_the_constructor():
    times, q = keyframe_set(5, 4)
    path = OrientationPath.from_waypoints(list(zip(times, q)), interpolation="c1")
    np.testing.assert_array_equal(path.orientation(times[-1] / 3),
                                  OrientationPath(times, q, interpolation="c1").orientation(times[-1] / 3))


# --- C0: piecewise slerp ----------------------------------------------------------------

def test_slerp_has_constant_angular_velocity_within_each_segment():
    times, q = keyframe_set(6, 6)
    path = OrientationPath(times, q)
    for k in range(5):
        t = np.linspace(times[k], times[k + 1], 50, endpoint=False)[1:]
        omega = path.evaluate(t).angular_velocity
        speed = np.linalg.norm(omega, axis=1)
        assert np.ptp(speed) <= 1e-9 * speed.mean()
        assert speed.mean() == pytest.approx(rotation.angle_between(q[k], q[k + 1]) / (times[k + 1] - times[k]),
                                             rel=1e-12)
        np.testing.assert_allclose(omega, np.broadcast_to(omega[0], omega.shape), rtol=0, atol=1e-12)
        assert not path.evaluate(t).angular_acceleration.any()


def test_slerp_is_the_seed_slerp_of_its_segment():
    times, q = keyframe_set(7, 4)
    path = OrientationPath(times, q)
    t = np.linspace(0, times[-1], 101)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, 2)
    want = rotation.slerp(q[k], q[k + 1], (t - times[k]) / (times[k + 1] - times[k]))
    np.testing.assert_allclose(rotation.angle_between(path.orientation(t), want), 0.0, atol=2e-8)


def test_minimum_jerk_stops_at_every_keyframe():
    times, q = keyframe_set(8, 5)
    path = OrientationPath(times, q, easing="minimum-jerk")
    at = path.evaluate(times)
    assert np.abs(at.angular_velocity).max() <= 1e-12
    assert np.abs(at.angular_acceleration).max() <= 1e-12
    before, after = one_sided(path, times[1:-1])
    assert np.abs(before.angular_velocity).max() <= 1e-12 and np.abs(after.angular_acceleration).max() <= 1e-12


def test_easing_per_segment():
    times, q = keyframe_set(9, 3)
    path = OrientationPath(times, q, easing=["linear", "minimum-jerk"])
    before, after = one_sided(path, times[1:2])
    arrival = rotation.angle_between(q[0], q[1]) / times[1]
    assert arrival > 1e-3
    assert np.linalg.norm(before.angular_velocity) == pytest.approx(arrival, rel=1e-12)  # at full speed ...
    assert np.abs(after.angular_velocity).max() <= 1e-12  # ... leaves from rest


# --- continuity of the smooth curves ------------------------------------------------------

@pytest.mark.parametrize("boundary", ["rest", "mean"])
def test_c1_angular_velocity_is_continuous_at_keyframes(boundary):
    times, q = keyframe_set(10, 7)
    before, after = one_sided(OrientationPath(times, q, interpolation="c1", boundary=boundary), times[1:-1])
    assert np.abs(before.angular_velocity - after.angular_velocity).max() <= 1e-6
    # the measurement sees jumps: C1 is not C2, and slerp is not C1
    assert np.abs(before.angular_acceleration - after.angular_acceleration).max() > 1e-2
    c0_before, c0_after = one_sided(OrientationPath(times, q), times[1:-1])
    assert np.abs(c0_before.angular_velocity - c0_after.angular_velocity).max() > 1e-2


@pytest.mark.parametrize("boundary", ["rest", "mean"])
def test_c2_angular_acceleration_is_continuous_at_keyframes(boundary):
    times, q = keyframe_set(11, 7)
    before, after = one_sided(OrientationPath(times, q, interpolation="c2", boundary=boundary), times[1:-1])
    assert np.abs(before.angular_velocity - after.angular_velocity).max() <= 1e-6
    assert np.abs(before.angular_acceleration - after.angular_acceleration).max() <= 1e-6


def test_rest_boundary_starts_and_stops_still():
    times, q = keyframe_set(12, 4)
    for interpolation in ("c1", "c2"):
        ends = OrientationPath(times, q, interpolation=interpolation).evaluate(times[[0, -1]])
        assert np.abs(ends.angular_velocity).max() <= 1e-15


def test_c2_matches_scipy_rotation_spline():
    """scipy's RotationSpline holds the end angular rates at the end segments' mean ("mean")."""
    times, q = keyframe_set(13, 8, spread=0.3)
    spline = RotationSpline(times, to_scipy(q))
    path = OrientationPath(times, q, interpolation="c2", boundary="mean")
    t = np.linspace(0, times[-1], 400)
    sample = path.evaluate(t)
    ours = to_scipy(sample.orientation)
    assert (ours * spline(t).inv()).magnitude().max() <= 1e-9
    # scipy's rates are in the body frame: ω_body = R(q)ᵀ ω
    np.testing.assert_allclose(ours.inv().apply(sample.angular_velocity), spline(t, 1), atol=1e-8)
    np.testing.assert_allclose(ours.inv().apply(sample.angular_acceleration), spline(t, 2), atol=1e-7)


# --- analytic derivatives against finite differences (hypothesis) --------------------------

def _check_against_differences(path: OrientationPath, times: np.ndarray):
    h = np.diff(times).min()
    step = 1e-4 * h
    t = probe_times(times, 60, 3 * step)
    sample = path.evaluate(t)
    omega, alpha = numeric_rates(path, t, step)
    speed = np.abs(sample.angular_velocity).max() + 1.0 / h
    np.testing.assert_allclose(sample.angular_velocity, omega, rtol=0, atol=1e-6 * speed)
    np.testing.assert_allclose(sample.angular_acceleration, alpha, rtol=0, atol=1e-6 * speed / h)


@pytest.mark.parametrize("interpolation, options", CURVES)
def test_derivatives_equal_finite_differences(interpolation, options):
    times, q = keyframe_set(14, 6)
    _check_against_differences(OrientationPath(times, q, interpolation=interpolation, **options), times)


@st.composite
def keyframe_sets(draw):
    """Times (n,) from 0 and unit quaternions (n, 4), n in 2..6, the turns scaled by 0..1."""
    q = draw(unit_quaternion_sequences(2, 6))
    steps = draw(st.lists(st.floats(0.2, 3.0), min_size=len(q) - 1, max_size=len(q) - 1))
    spread = draw(st.sampled_from([0.0, 0.01, 0.3, 1.0]))
    return np.concatenate([[0.0], np.cumsum(steps)]), rotation.from_rotvec(spread * rotation.to_rotvec(q))


@settings(max_examples=80)
@given(keyframes=keyframe_sets(), curve=st.sampled_from(CURVES))
def test_random_keyframe_sets(keyframes, curve):
    (interpolation, options), (times, q) = curve, keyframes
    path = OrientationPath(times, q, interpolation=interpolation, **options)
    np.testing.assert_array_equal(path.evaluate(times).orientation, path.orientations)
    assert same_rotation_error(path.orientations, q).max() <= 1e-15
    _check_against_differences(path, times)
    if len(times) > 2 and interpolation != "slerp":
        before, after = one_sided(path, times[1:-1])
        assert np.abs(before.angular_velocity - after.angular_velocity).max() <= 1e-6
        if interpolation == "c2":
            assert np.abs(before.angular_acceleration - after.angular_acceleration).max() <= 1e-6


# --- directions on S² ----------------------------------------------------------------------

def _directions(seed, n):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.mark.parametrize("easing", ["linear", "minimum-jerk"])
def test_direction_path_follows_the_geometric_formula(easing):
    times, d = np.array([0.0, 1.0, 3.0]), _directions(15, 3)
    path = DirectionPath(times, d, easing=easing)
    tau = np.linspace(0, 1, 21)
    s = tau if easing == "linear" else 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    alpha = np.arccos(d[1] @ d[2])
    want = (np.sin((1 - s) * alpha)[:, None] * d[1] + np.sin(s * alpha)[:, None] * d[2]) / np.sin(alpha)
    np.testing.assert_allclose(path.evaluate(1.0 + 2.0 * tau).direction, want, atol=1e-14)
    np.testing.assert_array_equal(path.evaluate(times).direction, path.directions)
    np.testing.assert_allclose(path.directions, d, rtol=0, atol=2e-16)


@pytest.mark.parametrize("easing", ["linear", "minimum-jerk"])
def test_direction_rates_are_d_cross_d_dot(easing):
    times, d = np.array([0.0, 1.2, 2.0, 4.0]), _directions(16, 4)
    path = DirectionPath(times, d, easing=easing)
    step = 1e-5
    t = probe_times(times, 50, 3 * step)
    sample = path.evaluate(t)
    d_dot = (path.evaluate(t + step).direction - path.evaluate(t - step).direction) / (2 * step)
    np.testing.assert_allclose(sample.angular_velocity, np.cross(sample.direction, d_dot), atol=1e-8)
    w_dot = (path.evaluate(t + step).angular_velocity - path.evaluate(t - step).angular_velocity) / (2 * step)
    np.testing.assert_allclose(sample.angular_acceleration, w_dot, atol=1e-6)
    assert np.abs(np.einsum("ni,ni->n", sample.angular_velocity, sample.direction)).max() <= 1e-14
    if easing == "minimum-jerk":
        at = path.evaluate(times)
        assert np.abs(at.angular_velocity).max() <= 1e-12 and np.abs(at.angular_acceleration).max() <= 1e-12


def test_direction_path_refuses_opposite_directions_and_unknown_curves():
    for interpolation in ("slerp", "c2"):
        with pytest.raises(PlanningError, match="keyframes 0 and 1 are antipodal"):
            DirectionPath([0, 1], [[0, 0, 1], [0, 0, -1]], interpolation=interpolation)
    with pytest.raises(InputError, match="interpolation must be one of 'slerp', 'c1', 'c2'; got 'bezier'"):
        DirectionPath([0, 1], [[0, 0, 1], [0, 1, 0]], interpolation="bezier")
    assert sphere_slerp([1.0, 0, 0], [0, 1.0, 0], 0.5) == pytest.approx([np.sqrt(0.5), np.sqrt(0.5), 0])


def _direction_differences(path: DirectionPath, t: np.ndarray, step: float):
    """d × ḋ and d × d̈ by central differences of the direction only."""
    before, here, after = (path.orientation(t + k * step) for k in (-1, 0, 1))
    d_dot, d_ddot = (after - before) / (2 * step), (after - 2 * here + before) / step**2
    return np.cross(here, d_dot), np.cross(here, d_ddot)


@pytest.mark.parametrize("interpolation", ["c1", "c2"])
def test_smooth_direction_paths(interpolation):
    times, d = np.array([0.0, 1.0, 1.8, 3.0, 4.5]), _directions(22, 5)
    d[2] = d[1]  # a keyframe that does not move
    path = DirectionPath(times, d, interpolation=interpolation)
    np.testing.assert_array_equal(path.evaluate(times).direction, path.directions)
    ends = path.evaluate(times[[0, -1]])
    assert np.abs(ends.angular_velocity).max() <= 1e-15  # boundary "rest"
    step = 1e-4
    t = probe_times(times, 80, 3 * step)
    sample = path.evaluate(t)
    np.testing.assert_allclose(np.linalg.norm(sample.direction, axis=1), 1.0, atol=1e-15)
    assert np.abs(np.einsum("ni,ni->n", sample.angular_velocity, sample.direction)).max() <= 1e-14
    omega, alpha = _direction_differences(path, t, step)
    np.testing.assert_allclose(sample.angular_velocity, omega, atol=1e-7)
    np.testing.assert_allclose(sample.angular_acceleration, alpha, atol=1e-5)
    before, after = one_sided(path, times[1:-1])
    assert np.abs(before.angular_velocity - after.angular_velocity).max() <= 1e-6
    jump = np.abs(before.angular_acceleration - after.angular_acceleration).max()
    assert jump <= 1e-6 if interpolation == "c2" else jump > 1e-2


# --- Trajectory --------------------------------------------------------------------------

def test_trajectory_samples_every_group():
    times, q = keyframe_set(17, 4)
    trajectory = Trajectory.from_keyframes(times, {"shoulder": q, "elbow": _directions(18, 4)},
                                           interpolation="c2")
    assert trajectory.duration == times[-1]
    assert isinstance(trajectory.paths["elbow"], DirectionPath)
    t = np.linspace(0, times[-1], 7)
    sampled = trajectory.sample(t)
    assert sampled["shoulder"].shape == (7, 4) and sampled["elbow"].shape == (7, 3)
    np.testing.assert_array_equal(sampled["shoulder"], trajectory.paths["shoulder"].evaluate(t).orientation)
    full = trajectory.sample_full(t)
    np.testing.assert_array_equal(full["elbow"].direction, sampled["elbow"])
    with pytest.raises(PlanningError, match="outside the path's range"):
        trajectory.sample(times[-1] + 1)
    assert trajectory.sample(times[-1] + 1, clamp=True)["shoulder"] == pytest.approx(
        trajectory.paths["shoulder"].orientations[-1])


def test_trajectory_paths_must_share_their_time_span():
    q = keyframe_set(19, 2)[1]
    with pytest.raises(PlanningError, match=r"group 'wrist': its path starts at 1 s"):
        Trajectory({"shoulder": OrientationPath([0, 2], q), "wrist": OrientationPath([1, 2], q)})
    with pytest.raises(PlanningError, match=r"end at different times \(shoulder 2 s, wrist 3 s\)"):
        Trajectory({"shoulder": OrientationPath([0, 2], q), "wrist": OrientationPath([0, 3], q)})
    with pytest.raises(PlanningError, match="at least one group path"):
        Trajectory({})
