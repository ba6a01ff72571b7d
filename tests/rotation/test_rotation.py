"""armctl.rotation against scipy's Rotation and Slerp, hypothesis properties, input errors,
and slerp numerics near 0° and 180° against a 50-digit mpmath reference.

Quaternion order is converted for scipy only in conftest (`to_scipy`, `from_scipy`).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import from_scipy, random_unit_quaternions, same_rotation_error, to_scipy
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp
from strategies import fractions, quaternions, unit_quaternion_sequences, unit_quaternions

from armctl import rotation
from armctl.rotation import sphere as slerp_kernel
from armctl.errors import ArmctlError, GimbalLockWarning, InputError, QuaternionError, ShapeError
from bench.rotation_speed import reference_error, reference_slerp

N = 10_000  # seeded random cases per scipy comparison
SEED = 20261212
TAIT_BRYAN = [s for s in rotation.EULER_SEQUENCES if len(s) == 3 and len(set(s.lower())) == 3]
PROPER = [s for s in rotation.EULER_SEQUENCES if len(s) == 3 and s[0] == s[2]]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(SEED)


def wrapped(angle: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped to [-π, π)."""
    return np.mod(angle + np.pi, 2.0 * np.pi) - np.pi


# --- against scipy ---------------------------------------------------------------------

def test_qmul_is_scipy_composition_b_first(rng):
    a, b = random_unit_quaternions(rng, N), random_unit_quaternions(rng, N)
    assert same_rotation_error(rotation.qmul(a, b), from_scipy(to_scipy(a) * to_scipy(b))).max() < 2e-15
    np.testing.assert_array_equal(rotation.qmul([0, 1, 0, 0], [0, 0, 1, 0]), [0, 0, 0, 1])  # i j = k


def test_rotate_matches_scipy_apply(rng):
    q, v = random_unit_quaternions(rng, N), rng.normal(size=(N, 3)) * 10.0
    np.testing.assert_allclose(rotation.rotate(q, v), to_scipy(q).apply(v), rtol=0, atol=1e-13)
    # not unit: rotate normalises first
    np.testing.assert_allclose(rotation.rotate(3.0 * q, v), to_scipy(q).apply(v), rtol=0, atol=1e-13)


def test_to_matrix_matches_scipy(rng):
    q = random_unit_quaternions(rng, N)
    np.testing.assert_allclose(rotation.to_matrix(q), to_scipy(q).as_matrix(), rtol=0, atol=2e-15)


def test_from_matrix_matches_scipy_with_w_nonnegative(rng):
    q = random_unit_quaternions(rng, N)
    ours = rotation.from_matrix(to_scipy(q).as_matrix())
    assert same_rotation_error(ours, q).max() < 2e-15
    assert np.all(ours[:, 0] >= 0)
    assert np.abs(np.linalg.norm(ours, axis=-1) - 1).max() < 1e-15


def test_rotvec_both_ways_match_scipy(rng):
    q = random_unit_quaternions(rng, N)
    np.testing.assert_allclose(rotation.to_rotvec(q), to_scipy(q).as_rotvec(), rtol=0, atol=1e-14)
    angle = rng.uniform(0, 4 * np.pi, size=N)  # beyond π too; the half angle's rounding grows with it
    rotvec = random_unit_quaternions(rng, N)[:, 1:] * 2.0 * angle[:, None]
    error = same_rotation_error(rotation.from_rotvec(rotvec), from_scipy(Rotation.from_rotvec(rotvec)))
    assert np.all(error < 1e-15 * np.maximum(1.0, np.linalg.norm(rotvec, axis=-1)))


def test_axis_angle_both_ways_match_scipy(rng):
    axis = rng.normal(size=(N, 3)) * rng.uniform(0.1, 10, size=(N, 1))  # not unit
    angle = rng.uniform(-2 * np.pi, 2 * np.pi, size=N)
    unit_axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    assert same_rotation_error(rotation.from_axis_angle(axis, angle),
                               from_scipy(Rotation.from_rotvec(unit_axis * angle[:, None]))).max() < 2e-15
    q = random_unit_quaternions(rng, N)
    axis_out, angle_out = rotation.to_axis_angle(q)
    assert np.all((angle_out >= 0) & (angle_out <= np.pi))
    np.testing.assert_allclose(np.linalg.norm(axis_out, axis=-1), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(axis_out * angle_out[:, None], to_scipy(q).as_rotvec(), rtol=0, atol=1e-14)


def test_euler_sequences_are_scipys_24_and_the_named_one():
    scipy_names = {a + b + c for a in "xyz" for b in "xyz" for c in "xyz" if a != b and b != c}
    assert set(rotation.EULER_SEQUENCES) == scipy_names | {s.upper() for s in scipy_names} | {
        "azimuth-elevation-roll"}
    assert len(TAIT_BRYAN) == 12 and len(PROPER) == 12


def scipy_name(seq: str) -> str:
    return "ZXY" if seq == "azimuth-elevation-roll" else seq


@pytest.mark.parametrize("seq", rotation.EULER_SEQUENCES)
def test_from_euler_matches_scipy(rng, seq):
    angles = rng.uniform(-2 * np.pi, 2 * np.pi, size=(N, 3))
    expected = from_scipy(Rotation.from_euler(scipy_name(seq), angles))
    assert same_rotation_error(rotation.from_euler(angles, seq), expected).max() < 2e-15


@pytest.mark.parametrize("seq", rotation.EULER_SEQUENCES)
def test_to_euler_matches_scipy_angles(rng, seq):
    angles = rng.uniform(-np.pi, np.pi, size=(N, 3))
    if seq in PROPER:  # middle angle in (0, π), kept 1e-3 from the singularities
        angles[:, 1] = rng.uniform(1e-3, np.pi - 1e-3, size=N)
    else:              # middle angle in (-π/2, π/2)
        angles[:, 1] = rng.uniform(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3, size=N)
    q = from_scipy(Rotation.from_euler(scipy_name(seq), angles))
    with warnings.catch_warnings():
        warnings.simplefilter("error", GimbalLockWarning)  # none of these is at a singularity
        ours = rotation.to_euler(q, seq)
    expected = to_scipy(q).as_euler(scipy_name(seq))
    assert np.abs(wrapped(ours - expected)).max() < 1e-11
    assert np.abs(wrapped(ours - angles)).max() < 1e-11
    assert np.all((ours[:, [0, 2]] > -np.pi) & (ours[:, [0, 2]] <= np.pi))


def test_azimuth_elevation_roll_is_intrinsic_zxy_closed_form(rng):
    az, el, roll = rng.uniform(-np.pi, np.pi, size=(3, N))
    closed_form = rotation.qmul(rotation.qmul(rotation.from_axis_angle([0, 0, 1], az),
                                              rotation.from_axis_angle([1, 0, 0], el)),
                                rotation.from_axis_angle([0, 1, 0], roll))
    ours = rotation.from_euler(np.stack([az, el, roll], -1), "azimuth-elevation-roll")
    np.testing.assert_allclose(ours, closed_form, rtol=0, atol=2e-15)


def test_slerp_matches_scipy_slerp_on_shortest_arc(rng):
    keys = random_unit_quaternions(rng, N + 1)
    t = rng.uniform(0, 1, size=N)
    expected = from_scipy(Slerp(np.arange(N + 1.0), to_scipy(keys))(np.arange(N) + t))
    # scipy's Slerp (through rotation vectors) is off by up to ~3e-12 towards half turns, where
    # ours still agrees with mpmath to 4e-16 (checked for these cases while writing this test)
    for form in rotation.SLERP_FORMS:
        assert same_rotation_error(rotation.slerp(keys[:-1], keys[1:], t, form=form), expected).max() < 1e-11


@pytest.mark.parametrize("q0_shape, q1_shape, t_shape", [
    ((4,), (4,), ()), ((4,), (4,), (7,)), ((3, 4), (4,), (3,)), ((2, 1, 4), (1, 3, 4), ()),
    ((2, 1, 4), (2, 1, 4), (2, 6)), ((3, 1, 4), (3, 1, 4), (5,)), ((5, 4), (5, 4), (2, 1)),
    ((1, 4), (4,), (2, 3)), ((0, 4), (4,), ()),
])
def test_slerp_broadcasts_like_one_call_per_element(rng, q0_shape, q1_shape, t_shape):
    q0 = random_unit_quaternions(rng, math.prod(q0_shape[:-1])).reshape(q0_shape)
    q1 = random_unit_quaternions(rng, math.prod(q1_shape[:-1])).reshape(q1_shape)
    t = rng.uniform(0, 1, size=t_shape)
    shape = np.broadcast_shapes(q0_shape[:-1], q1_shape[:-1], t_shape)
    out = rotation.slerp(q0, q1, t)
    assert out.shape == shape + (4,)
    b0, b1, bt = (np.broadcast_to(q0, shape + (4,)), np.broadcast_to(q1, shape + (4,)), np.broadcast_to(t, shape))
    for index in np.ndindex(shape):
        np.testing.assert_allclose(out[index], rotation.slerp(b0[index], b1[index], bt[index]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(out[index], rotation.slerp(b0[index], b1[index], bt[index], form="local"),
                                   rtol=0, atol=1e-14)


def test_slerp_over_several_blocks_of_rows(rng):
    n = 2 * slerp_kernel.BLOCK + 123  # the geometric form works in blocks of rows: cross their edges
    q0, q1, t = random_unit_quaternions(rng, n), random_unit_quaternions(rng, n), rng.uniform(0, 1, size=n)
    np.testing.assert_allclose(rotation.slerp(q0, q1, t), rotation.slerp(q0, q1, t, form="local"),
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(rotation.slerp(q0[0], q1[0], t), rotation.slerp(q0[0], q1[0], t, form="local"),
                               rtol=0, atol=1e-14)


@pytest.mark.parametrize("seq", TAIT_BRYAN + PROPER)
@pytest.mark.parametrize("singular", ["low", "high"])
def test_near_singular_euler_sets_third_angle_zero_and_keeps_the_rotation(rng, seq, singular):
    n = 500
    angles = rng.uniform(-np.pi, np.pi, size=(n, 3))
    offset = rng.uniform(-1e-9, 1e-9, size=n)
    offset[:5] = [0.0, 1e-9, -1e-9, 1e-12, -1e-15]
    if seq in PROPER:
        centre = 0.0 if singular == "low" else np.pi
    else:
        centre = -np.pi / 2 if singular == "low" else np.pi / 2
    angles[:, 1] = centre + offset
    q = rotation.from_euler(angles, seq)
    with pytest.warns(GimbalLockWarning, match=rf"gimbal lock in Euler sequence '{seq}'.*third angle was set to 0"):
        ours = rotation.to_euler(q, seq)
    assert np.all(ours[:, 2] == 0.0)
    # the rotation is kept (to the size of the dropped offset), by our conversion and by scipy's
    back = to_scipy(rotation.from_euler(ours, seq))
    assert (back * to_scipy(q).inv()).magnitude().max() < 5e-9
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's own gimbal-lock warning
        scipy_angles = to_scipy(q).as_euler(seq)
    scipy_back = Rotation.from_euler(seq, scipy_angles)
    assert (back * scipy_back.inv()).magnitude().max() < 1e-8


# --- properties --------------------------------------------------------------------------

@given(unit_quaternions(), unit_quaternions())
def test_slerp_endpoints(q0, q1):
    sign = 1.0 if q0 @ q1 >= 0 else -1.0  # shortest: q1 taken as -q1 when the dot is negative
    for form in rotation.SLERP_FORMS:
        start, end = rotation.slerp(q0, q1, [0.0, 1.0], form=form)
        np.testing.assert_allclose(start, q0, rtol=0, atol=1e-15)
        np.testing.assert_allclose(end, sign * q1, rtol=0, atol=1e-15)


@given(quaternions(), quaternions(), st.one_of(fractions(), st.floats(-2.0, 3.0)), st.booleans())
def test_slerp_is_unit(q0, q1, t, shortest):
    assume(shortest or q0 @ q1 > -0.99 * np.sqrt((q0 @ q0) * (q1 @ q1)))  # ill-conditioned at q1 = -q0
    for form in rotation.SLERP_FORMS:
        assert abs(rotation.norm(rotation.slerp(q0, q1, t, shortest=shortest, form=form)) - 1.0) <= 1e-15


@given(unit_quaternions(), unit_quaternions(), fractions())
def test_slerp_takes_the_shortest_path(q0, q1, t):
    total = rotation.angle_between(q0, q1)
    assert total <= np.pi
    q = rotation.slerp(q0, q1, t)
    # on the shorter arc, the distances from both ends add up to the whole rotation
    np.testing.assert_allclose(rotation.angle_between(q0, q) + rotation.angle_between(q, q1), total,
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(rotation.angle_between(q0, q), t * total, rtol=0, atol=1e-14)


@given(unit_quaternions(), unit_quaternions())
def test_slerp_long_way_when_asked(q0, q1):
    assume(-0.99 < q0 @ q1 < -0.01)
    mid = rotation.slerp(q0, q1, 0.5, shortest=False)
    assert rotation.angle_between(q0, mid) * 2 > np.pi  # half the long 3-D arc is past 90°


@given(unit_quaternions(), unit_quaternions(), st.sampled_from(rotation.SLERP_FORMS))
def test_slerp_angular_speed_is_constant(q0, q1, form):
    assume(rotation.angle_between(q0, q1) > 1e-3)
    steps = rotation.angle_between(*(lambda qs: (qs[:-1], qs[1:]))(
        rotation.slerp(q0, q1, np.linspace(0.0, 1.0, 65), form=form)))
    assert (steps.max() - steps.min()) / steps.mean() <= 1e-9


@given(unit_quaternions(), unit_quaternions(), st.floats(-1.0, 2.0), st.booleans())
def test_slerp_forms_agree(q0, q1, t, shortest):
    assume(shortest or q0 @ q1 > -0.99)
    geometric = rotation.slerp(q0, q1, t, shortest=shortest)
    for form in rotation.SLERP_FORMS[1:]:
        np.testing.assert_allclose(rotation.slerp(q0, q1, t, shortest=shortest, form=form), geometric,
                                   rtol=0, atol=1e-12)


@given(unit_quaternions(), st.integers(-6, 6))
def test_qpow_integer_powers_are_repeated_products(q, n):
    expected = rotation.IDENTITY
    for _ in range(abs(n)):
        expected = rotation.qmul(expected, q if n > 0 else rotation.inv(q))
    np.testing.assert_allclose(rotation.qpow(q, n), expected, rtol=0, atol=1e-14)


@given(unit_quaternions(), unit_quaternions())
def test_relative_recomposes_in_both_frames(q0, q1):
    np.testing.assert_allclose(rotation.qmul(rotation.relative(q0, q1, "global"), q0), q1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rotation.qmul(q0, rotation.relative(q0, q1, "local")), q1, rtol=0, atol=1e-15)


@given(unit_quaternion_sequences())
def test_canonicalize_keeps_rotations_and_makes_neighbours_agree(qs):
    out = rotation.canonicalize(qs)
    np.testing.assert_array_equal(out[0], qs[0])
    assert np.all((out == qs).all(-1) | (out == -qs).all(-1))
    assert np.all(np.einsum("ij,ij->i", out[1:], out[:-1]) >= 0)


@given(quaternions())
def test_qexp_inverts_qlog(q):
    np.testing.assert_allclose(rotation.qexp(rotation.qlog(q)), q, rtol=1e-14, atol=1e-14 * np.abs(q).max())


@given(st.tuples(*[st.floats(-3.0, 3.0)] * 4).map(np.array))
def test_qlog_inverts_qexp_on_the_principal_branch(p):
    assume(0 < np.linalg.norm(p[1:]) < np.pi - 1e-3)
    np.testing.assert_allclose(rotation.qlog(rotation.qexp(p)), p, rtol=0, atol=1e-13)


@given(quaternions())
def test_inverse_times_q_is_identity(q):
    np.testing.assert_allclose(rotation.qmul(rotation.inv(q), q), rotation.IDENTITY, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rotation.qmul(q, rotation.inv(q)), rotation.IDENTITY, rtol=0, atol=1e-15)


# --- input errors ----------------------------------------------------------------------

ONE_QUATERNION = [
    ("normalize", lambda q: rotation.normalize(q)),
    ("rotate", lambda q: rotation.rotate(q, [1.0, 0.0, 0.0])),
    ("to_matrix", lambda q: rotation.to_matrix(q)),
    ("to_euler", lambda q: rotation.to_euler(q, "ZYX")),
    ("to_rotvec", lambda q: rotation.to_rotvec(q)),
    ("qpow", lambda q: rotation.qpow(q, 0.5)),
]


@pytest.mark.parametrize("name, call", ONE_QUATERNION, ids=[name for name, _ in ONE_QUATERNION])
def test_zero_quaternion_is_refused(name, call):
    with pytest.raises(QuaternionError, match=r"^quaternion: a zero quaternion is not a rotation$"):
        call([0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("name, call", ONE_QUATERNION, ids=[name for name, _ in ONE_QUATERNION])
def test_non_finite_quaternion_is_refused(name, call, bad):
    with pytest.raises(QuaternionError, match=r"^quaternion: contains NaN or infinity$"):
        call([[1.0, 0.0, 0.0, 0.0], [0.5, bad, 0.5, 0.5]])


@pytest.mark.parametrize("form", rotation.SLERP_FORMS)
def test_slerp_names_the_bad_argument(form):
    good = np.array([[1.0, 0.0, 0.0, 0.0]] * 3)
    zero, nan = good.copy(), good.copy()
    zero[1], nan[2, 3] = 0.0, np.nan
    with pytest.raises(QuaternionError, match=r"^q0: a zero quaternion is not a rotation$"):
        rotation.slerp(zero, good, 0.5, form=form)
    with pytest.raises(QuaternionError, match=r"^q1: contains NaN or infinity$"):
        rotation.slerp(good, nan, 0.5, form=form)
    with pytest.raises(InputError, match=r"^t: contains NaN or infinity$"):
        rotation.slerp(good, good, [0.0, np.nan, 1.0], form=form)


def test_errors_are_value_errors_under_the_armctl_root():
    assert issubclass(QuaternionError, ValueError) and issubclass(QuaternionError, ArmctlError)
    assert issubclass(ShapeError, ValueError) and issubclass(ShapeError, ArmctlError)


def test_huge_and_tiny_quaternions_are_normalised_not_refused():
    # squares of these over- or underflow (or turn subnormal and lose digits)
    np.testing.assert_allclose(rotation.normalize([1e200, 0, 0, 1e200]), [2**-0.5, 0, 0, 2**-0.5], atol=1e-16)
    np.testing.assert_allclose(rotation.normalize([1e-160, 1e-160, 0, 0]), [2**-0.5, 2**-0.5, 0, 0], atol=1e-16)
    np.testing.assert_allclose(rotation.normalize([0, 1e-200, 0, 0]), [0, 1, 0, 0], atol=0)
    np.testing.assert_allclose(rotation.norm([3e200, 4e200, 0, 0]), 5e200, rtol=1e-15)
    np.testing.assert_allclose(rotation.norm([3e-170, 0, 4e-170, 0]), 5e-170, rtol=1e-15)
    np.testing.assert_allclose(rotation.inv([0, 0, 2e-200, 0]), [0, 0, -5e199, 0], rtol=1e-15)
    np.testing.assert_allclose(rotation.inv([2e200, 0, 0, 0]), [5e-201, 0, 0, 0], rtol=1e-15)
    axis, angle = rotation.to_axis_angle(rotation.from_rotvec([0, 3e-160, 4e-160]))
    np.testing.assert_allclose(axis, [0, 0.6, 0.8], rtol=1e-15)
    np.testing.assert_allclose(angle, 5e-160, rtol=1e-15)
    for form in rotation.SLERP_FORMS:
        np.testing.assert_allclose(rotation.slerp([1e200, 0, 0, 0], [0, 0, 1e-200, 0], 0.5, form=form),
                                   [2**-0.5, 0, 2**-0.5, 0], atol=1e-16)
        np.testing.assert_allclose(rotation.slerp([1e-160, 0, 0, 0], [0, 1e-160, 0, 0], 0.5, form=form),
                                   [2**-0.5, 2**-0.5, 0, 0], atol=1e-16)


def test_qpow_near_a_full_turn_keeps_the_tiny_vector_part():
    # q ≈ -1 with a vector part whose square is subnormal (found by hypothesis)
    q = np.array([-1.0, 0.0, 0.0, 9.690051085146956e-157])
    np.testing.assert_allclose(rotation.qpow(q, 1), q, rtol=0, atol=2e-16)
    np.testing.assert_allclose(rotation.qpow(q, 2), rotation.qmul(q, q), rtol=0, atol=4e-16)


@pytest.mark.parametrize("call, message", [
    (lambda: rotation.qmul(np.ones((3, 4)), np.ones((2, 4))), r"shapes do not broadcast: a \(3,\), b \(2,\)"),
    (lambda: rotation.slerp(np.ones((3, 4)), np.ones((2, 4)), 0.5),
     r"shapes do not broadcast: q0 \(3,\), q1 \(2,\), t \(\)"),
    (lambda: rotation.slerp(np.ones((3, 4)), np.ones(4), np.ones(2)),
     r"shapes do not broadcast: q0 \(3,\), q1 \(\), t \(2,\)"),
    (lambda: rotation.rotate(np.ones((3, 4)), np.ones((2, 3))), r"shapes do not broadcast: q \(3,\), v \(2,\)"),
    (lambda: rotation.relative(np.ones((3, 4)), np.ones((4, 4))), r"shapes do not broadcast: q0 \(3,\), q1 \(4,\)"),
    (lambda: rotation.angle_between(np.ones((2, 2, 4)), np.ones((3, 4))),
     r"shapes do not broadcast: q0 \(2, 2\), q1 \(3,\)"),
    (lambda: rotation.qpow(np.ones((3, 4)), np.ones(2)), r"shapes do not broadcast: q \(3,\), t \(2,\)"),
    (lambda: rotation.from_axis_angle(np.ones((3, 3)), np.ones(2)),
     r"shapes do not broadcast: axis \(3,\), angle \(2,\)"),
    (lambda: rotation.qmul(np.ones(3), np.ones(4)), r"^a: expected shape \(\.\.\., 4\), got shape \(3,\)$"),
    (lambda: rotation.rotate(np.ones(4), np.ones((2, 4))), r"^v: expected shape \(\.\.\., 3\), got shape \(2, 4\)$"),
    (lambda: rotation.from_matrix(np.eye(4)), r"^matrix: expected shape \(\.\.\., 3, 3\), got shape \(4, 4\)$"),
])
def test_shape_errors_give_the_shapes(call, message):
    with pytest.raises(ShapeError, match=message):
        call()


@pytest.mark.parametrize("seq", ["xyY", "XXY", "xyzx", "XYZ ", "abc", "", "azimuth"])
def test_unknown_euler_sequence(seq):
    message = (rf"^Euler sequence '{seq}' not understood: expected 3 axes from xyz, no axis twice in a row, "
               r"upper case for intrinsic \(e\.g\. 'ZYX'\), lower case for extrinsic \(e\.g\. 'xyz'\), "
               r"or 'azimuth-elevation-roll'$")
    with pytest.raises(InputError, match=message):
        rotation.from_euler([0.0, 0.0, 0.0], seq)
    with pytest.raises(InputError, match=message):
        rotation.to_euler(rotation.IDENTITY, seq)


def test_unknown_slerp_form_and_frame():
    with pytest.raises(InputError, match=r"^slerp form must be one of geometric, local, local-reverse, global, "
                                         r"global-reverse; got 'squad'$"):
        rotation.slerp(rotation.IDENTITY, rotation.IDENTITY, 0.5, form="squad")
    with pytest.raises(InputError, match=r"^frame must be 'global' or 'local', got 'world'$"):
        rotation.relative(rotation.IDENTITY, rotation.IDENTITY, "world")


def test_opposite_quaternions_the_long_way_are_refused():
    with pytest.raises(QuaternionError, match=r"^q0 and q1 are opposite \(q1 = -q0\): with shortest=False"):
        rotation.slerp([0.5, 0.5, 0.5, 0.5], [-0.5, -0.5, -0.5, -0.5], 0.3, shortest=False)


# --- slerp numerics near 0° and 180° against mpmath --------------------------------------

def close_pairs(rng, n: int, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (q0, q0 · e^(u·angle/2)) with random q0 and axes u, rounded to float."""
    q0 = random_unit_quaternions(rng, n)
    axes = rng.normal(size=(n, 3))
    return q0, rotation.qmul(q0, rotation.from_axis_angle(axes, angles))


@pytest.mark.parametrize("where", ["near 0°", "near 180°", "near 360°"])
def test_slerp_matches_50_digit_reference(rng, where):
    n = 120
    tiny = 10.0 ** rng.uniform(-15, -9, size=n) if where == "near 0°" else 10.0 ** rng.uniform(-12, -9, size=n)
    angles = {"near 0°": tiny, "near 180°": np.pi - tiny * rng.choice([-1, 1], size=n),
              "near 360°": 2 * np.pi - tiny}[where]
    q0, q1 = close_pairs(rng, n, angles)
    t = rng.uniform(0, 1, size=n)
    t[:3] = [0.0, 1.0, 0.5]
    errors = reference_error(rotation.slerp(q0, q1, t), reference_slerp(q0, q1, t))
    assert errors.max() <= 1e-15


def test_slerp_within_rounding_of_a_half_turn_takes_one_of_the_two_arcs(rng):
    # 3-D angle within 1e-16…1e-12 of π: the 4-D dot product (≈ ε/2) may round to either sign,
    # so either great arc is a shortest one; the result must be exact on the one taken
    n = 60
    q0, q1 = close_pairs(rng, n, np.pi - 10.0 ** rng.uniform(-16, -12, size=n) * rng.choice([-1, 1], size=n))
    t = rng.uniform(0, 1, size=n)
    ours = rotation.slerp(q0, q1, t)
    errors = np.minimum(reference_error(ours, reference_slerp(q0, q1, t, shortest=False)),
                        reference_error(ours, reference_slerp(q0, -q1, t, shortest=False)))
    assert errors.max() <= 1e-15


def test_slerp_exact_half_turn_pair():
    # dot exactly 0: the pair is kept as given, the arc runs from the identity to x by 180°
    t = np.linspace(0, 1, 9)
    expected = np.stack([np.cos(t * np.pi / 2), np.sin(t * np.pi / 2), 0 * t, 0 * t], -1)
    np.testing.assert_allclose(rotation.slerp(rotation.IDENTITY, [0, 1, 0, 0], t), expected, rtol=0, atol=2e-16)


def test_from_two_vectors_is_the_smallest_rotation_between_them():
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(1000, 3)), rng.normal(size=(1000, 3))
    q = rotation.from_two_vectors(a, b)
    ua, ub = a / np.linalg.norm(a, axis=1, keepdims=True), b / np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(rotation.rotate(q, ua), ub, atol=1e-12)
    expected = np.arccos(np.clip(np.einsum("ij,ij->i", ua, ub), -1, 1))  # the angle between them
    np.testing.assert_allclose(rotation.to_axis_angle(q)[1], expected, atol=1e-7)
    axis = rotation.to_axis_angle(q)[0]
    np.testing.assert_allclose(np.einsum("ij,ij->i", axis, ua), 0.0, atol=1e-9)  # about a × b
    half = rotation.from_two_vectors([0.0, 0.0, 2.0], [0.0, 0.0, -1.0])
    np.testing.assert_allclose(rotation.rotate(half, [0, 0, 1.0]), [0, 0, -1.0], atol=1e-15)
    with pytest.raises(InputError, match="a zero vector has no direction"):
        rotation.from_two_vectors([0, 0, 0], [1, 0, 0])
