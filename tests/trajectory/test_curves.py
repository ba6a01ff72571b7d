"""armctl.trajectory.curves and armctl.trajectory.spline: the building blocks, against closed forms and mpmath."""

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armctl import rotation
from armctl.trajectory.curves import (CumulativeBezier, GreatArcs, arc_angle, keyframe_rates, segment_rotvecs,
                           sphere_slerp, swing_chain)
from armctl.errors import InputError, PlanningError
from armctl.trajectory.spline import (_BlockTridiagonal, _jacobian_rate, _jacobian_rate_derivative, apply_jacobian,
                            jacobian_terms)


def unit(rng, shape):
    v = rng.normal(size=shape)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --- great arcs in any dimension -------------------------------------------------------

def test_sphere_slerp_on_the_circle_is_the_angle_interpolated():
    a0, a1 = 0.3, 2.2
    t = np.linspace(0, 1, 11)
    got = sphere_slerp([np.cos(a0), np.sin(a0)], [np.cos(a1), np.sin(a1)], t)
    angle = a0 + t * (a1 - a0)
    np.testing.assert_allclose(got, np.stack([np.cos(angle), np.sin(angle)], -1), atol=1e-15)


@pytest.mark.parametrize("dim", [3, 4, 7])
def test_sphere_slerp_stays_on_the_sphere_at_constant_rate(dim):
    rng = np.random.default_rng(dim)
    p0, p1 = unit(rng, (50, dim)), unit(rng, (50, dim))
    t = rng.random(50)
    p = sphere_slerp(p0, p1, t)
    np.testing.assert_allclose(np.linalg.norm(p, axis=-1), 1.0, atol=1e-15)
    omega = arc_angle(p0, p1)
    np.testing.assert_allclose(arc_angle(p0, p), t * omega, atol=1e-13)
    np.testing.assert_allclose(arc_angle(p, p1), (1 - t) * omega, atol=1e-13)
    # p lies in the plane of p0 and p1 (the great circle through them)
    basis, _ = np.linalg.qr(np.stack([p0, p1], -1))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", basis, np.einsum("nji,nj->ni", basis, p)), p, atol=1e-14)


def test_sphere_slerp_on_s3_is_the_seed_slerp_without_sign_flip():
    rng = np.random.default_rng(1)
    q0, q1, t = unit(rng, (40, 4)), unit(rng, (40, 4)), rng.random(40)
    np.testing.assert_allclose(sphere_slerp(q0, q1, t), rotation.slerp(q0, q1, t, shortest=False), atol=1e-14)


@pytest.mark.parametrize("shapes", [((4,), (4,), (300,)), ((6, 4), (6, 4), (50, 6)), ((5, 1, 4), (3, 4), (2, 1, 1))],
                         ids=["one pair, many t", "fewer pairs than t", "pairs broadcast"])
def test_sphere_slerp_on_s3_is_rotation_slerp_without_sign_flip_on_every_path(shapes):
    # one machinery (armctl.rotation.sphere): one arc at many t, arcs gathered per row, pairs row by row
    rng = np.random.default_rng(9)
    q0, q1, t = unit(rng, shapes[0]), unit(rng, shapes[1]), rng.random(shapes[2])
    got = sphere_slerp(q0, q1, t)
    assert got.shape == np.broadcast_shapes(q0.shape, q1.shape, t.shape + (1,))
    np.testing.assert_allclose(got, rotation.slerp(q0, q1, t, shortest=False), atol=1e-15)


@pytest.mark.parametrize("dim", [2, 3, 4, 6])
def test_great_arcs_sample_the_slerp_of_their_keyframes(dim):
    rng = np.random.default_rng(dim)
    points = unit(rng, (7, dim))
    points[4] = points[3]  # a zero-length arc
    segment, s = rng.integers(0, 6, size=300), rng.random(300)
    np.testing.assert_allclose(GreatArcs(points).point(segment, s),
                               sphere_slerp(points[segment], points[segment + 1], s), rtol=0, atol=5e-16)


def test_sphere_slerp_of_equal_points_and_of_antipodes():
    p = np.array([0.0, 0.6, 0.8])
    np.testing.assert_allclose(sphere_slerp(p, p, 0.3), p, rtol=0, atol=2e-16)
    with pytest.raises(PlanningError, match="antipodal"):
        sphere_slerp(p, -p, 0.5)
    with pytest.raises(PlanningError, match=r"keyframes 1 and 2 are antipodal: no unique great arc"):
        GreatArcs(np.array([[1.0, 0, 0], [0, 0.6, 0.8], [0, -0.6, -0.8]]))


def test_arc_angle_is_accurate_near_zero_and_pi():
    for angle in (1e-9, 1e-4, np.pi - 1e-7):
        p0, p1 = np.array([1.0, 0, 0]), np.array([np.cos(angle), np.sin(angle), 0.0])
        assert arc_angle(p0, p1) == pytest.approx(angle, rel=1e-12)


def test_great_arc_tangent_is_the_derivative():
    rng = np.random.default_rng(2)
    points = unit(rng, (6, 3))
    points[3] = points[2]  # a zero-length arc too
    arcs = GreatArcs(points)
    segment = np.repeat(np.arange(5), 20)
    s = np.tile(np.linspace(0.01, 0.99, 20), 5)
    eps = 1e-6
    numeric = (arcs.point(segment, s + eps) - arcs.point(segment, s - eps)) / (2 * eps)
    np.testing.assert_allclose(arcs.tangent(segment, s), numeric, atol=1e-8)
    np.testing.assert_array_equal(arcs.point(np.array([2]), np.array([0.4])), points[2:3])


def test_swing_chain_carries_the_first_direction_through_the_keyframes():
    rng = np.random.default_rng(6)
    d = unit(rng, (6, 3))
    d[3] = d[2]
    chain = swing_chain(d)
    np.testing.assert_array_equal(chain[0], rotation.IDENTITY)
    np.testing.assert_allclose(rotation.rotate(chain, d[0]), d, atol=1e-14)
    # each step is the smallest rotation: its angle is the angle between the directions
    steps = rotation.relative(chain[:-1], chain[1:], "global")
    np.testing.assert_allclose(rotation.angle_between(rotation.IDENTITY, steps), arc_angle(d[:-1], d[1:]), atol=1e-14)


# --- the left Jacobian of SO(3) ----------------------------------------------------------

def _mp_terms(x):
    x = mpmath.mpf(x)
    a = (1 - mpmath.cos(x)) / x**2
    b = (x - mpmath.sin(x)) / x**3
    c = mpmath.diff(lambda y: (1 - mpmath.cos(y)) / y**2, x) / x
    d = mpmath.diff(lambda y: (y - mpmath.sin(y)) / y**3, x) / x
    return [float(v) for v in (a, b, c, d)]


@pytest.mark.parametrize("x", [1e-8, 1e-3, 0.1, 0.4999, 0.5, 1.0, 1.5, 3.0, 5.0])
def test_jacobian_terms_against_mpmath(x):
    with mpmath.workdps(40):
        want = _mp_terms(x)
    got = [float(v) for v in jacobian_terms(np.array(x))]
    np.testing.assert_allclose(got, want, rtol=1e-11)


def test_jacobian_terms_of_an_array_mix_series_and_closed_forms():
    x = np.array([[0.0, 0.2, 0.7], [1e-5, 2.5, 0.49]])
    terms = jacobian_terms(x)
    assert all(term.shape == (2, 3) for term in terms)
    for index in np.ndindex(x.shape):
        np.testing.assert_array_equal([term[index] for term in terms],
                                      [float(term) for term in jacobian_terms(np.array(x[index]))])


def test_jacobian_terms_at_zero_are_the_limits():
    np.testing.assert_allclose([float(v) for v in jacobian_terms(np.array(0.0))], [1 / 2, 1 / 6, -1 / 12, -1 / 60],
                               rtol=1e-15)


def test_jacobian_maps_rotvec_rate_to_angular_velocity():
    """ω of exp(θ(t)) (q̇ = ½ ω q) is J(θ) θ̇: checked by differencing exp."""
    rng = np.random.default_rng(3)
    theta, theta_dot = rng.normal(size=(30, 3)) * 1.5, rng.normal(size=(30, 3))
    eps = 1e-6
    forward, backward = rotation.from_rotvec(theta + eps * theta_dot), rotation.from_rotvec(theta - eps * theta_dot)
    numeric = rotation.to_rotvec(rotation.relative(backward, forward, "global")) / (2 * eps)
    a, b, _, _ = jacobian_terms(np.linalg.norm(theta, axis=-1))
    np.testing.assert_allclose(apply_jacobian(theta.T, theta_dot.T, a, b).T, numeric, atol=1e-8)


def test_newton_slope_is_the_derivative_of_the_nonlinear_term():
    rng = np.random.default_rng(4)
    theta, v = rng.normal(size=(10, 3)), rng.normal(size=(10, 3))
    _, b, c, d = jacobian_terms(np.linalg.norm(theta, axis=-1))
    eps = 1e-6
    rate = lambda v: _jacobian_rate(theta.T, v.T, b, c, d).T  # noqa: E731  (component-first inside)
    numeric = np.stack([(rate(v + eps * e) - rate(v - eps * e)) / (2 * eps) for e in np.eye(3)], axis=-1)
    np.testing.assert_allclose(_jacobian_rate_derivative(theta, v, b, c, d), numeric, atol=1e-8)


def test_block_tridiagonal_solve_matches_dense():
    rng = np.random.default_rng(5)
    m = 7
    lower, upper = rng.normal(size=(m, 3, 3)), rng.normal(size=(m, 3, 3))
    diagonal = rng.normal(size=(m, 3, 3)) + 8 * np.eye(3)
    dense = np.zeros((3 * m, 3 * m))
    for i in range(m):
        dense[3 * i:3 * i + 3, 3 * i:3 * i + 3] = diagonal[i]
        if i > 0:
            dense[3 * i:3 * i + 3, 3 * i - 3:3 * i] = lower[i]
        if i < m - 1:
            dense[3 * i:3 * i + 3, 3 * i + 3:3 * i + 6] = upper[i]
    rhs = rng.normal(size=(m, 3))
    np.testing.assert_allclose(_BlockTridiagonal(lower, diagonal, upper).solve(rhs).ravel(),
                               np.linalg.solve(dense, rhs.ravel()), atol=1e-12)


# --- the C1 curve -------------------------------------------------------------------------

def _keyframes(rng, n):
    return rotation.canonicalize(unit(rng, (n, 4)))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 6))
def test_cumulative_bezier_control_points_give_the_catmull_rom_tangents(seed, n):
    rng = np.random.default_rng(seed)
    keyframes, h = _keyframes(rng, n), rng.uniform(0.3, 3.0, n - 1)
    curve = CumulativeBezier(keyframes, h, "mean")
    rates = keyframe_rates(segment_rotvecs(keyframes), h, "mean")
    segment = np.arange(n - 1)
    q0, w0, _ = curve.sample(segment, np.zeros(n - 1))
    q1, w1, _ = curve.sample(segment, np.ones(n - 1))
    np.testing.assert_allclose(q0, keyframes[:-1], atol=1e-14)
    np.testing.assert_allclose(q1, keyframes[1:], atol=1e-12)  # the same sign, not only the same rotation
    np.testing.assert_allclose(w0, rates[:-1], atol=1e-12)
    np.testing.assert_allclose(w1, rates[1:], atol=1e-12)


def test_catmull_rom_rates_and_boundaries():
    phi = np.array([[0.3, 0, 0], [0, 0.6, 0], [0, 0, 0.9]])
    h = np.array([1.0, 2.0, 3.0])
    rest = keyframe_rates(phi, h, "rest")
    np.testing.assert_allclose(rest[1], [0.1, 0.2, 0.0])
    np.testing.assert_allclose(rest[2], [0.0, 0.12, 0.18])
    assert not rest[0].any() and not rest[-1].any()
    mean = keyframe_rates(phi, h, "mean")
    np.testing.assert_allclose(mean[[0, -1]], [[0.3, 0, 0], [0, 0, 0.3]])
    with pytest.raises(InputError, match="boundary must be one of"):
        keyframe_rates(phi, h, "free")
