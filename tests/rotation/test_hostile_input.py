"""armctl.rotation on inputs that cannot give a finite answer: a ValueError naming the argument,
never a silent NaN, infinity, zero or truncation; and scale-invariant normalisation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from armctl import rotation
from tests.conftest import to_scipy


@pytest.mark.parametrize("scale", [5e-324, 1e-310, 1e-200, 1.0, 1e200, 1e308])
def test_normalize_is_scale_invariant(scale):
    q = np.array([1.0, 1.0, 1.0, 1.0]) * scale
    np.testing.assert_allclose(rotation.normalize(q), [0.5, 0.5, 0.5, 0.5], rtol=1e-15)


@given(st.floats(-300, 300), st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
    lambda v: max(map(abs, v)) > 1e-3))
@settings(max_examples=60)
def test_normalize_any_finite_scale_agrees_with_unit_scale(exponent, q):
    q = np.array(q)
    np.testing.assert_allclose(rotation.normalize(q * 10.0 ** exponent), q / np.linalg.norm(q), rtol=1e-14, atol=1e-15)


def test_norm_that_overflows_is_refused():
    with pytest.raises(ValueError, match=r"q: .*too large"):
        rotation.norm([1e308] * 4)
    assert rotation.norm([1e307] * 4) == pytest.approx(2e307)


@pytest.mark.parametrize("axis", [[5e-324, 0, 0], [1e-310, 0, 0], [1e308, 0, 1e308], [3.0, 0, 0]])
def test_from_axis_angle_any_axis_scale(axis):
    expected = Rotation.from_rotvec(np.array(axis) / np.linalg.norm(np.array(axis) / max(axis)) / max(axis))
    got = rotation.from_axis_angle(axis, 1.0)
    np.testing.assert_allclose(to_scipy(got).as_matrix(), expected.as_matrix(), atol=1e-15)


@pytest.mark.parametrize("angle", [np.nan, np.inf, -np.inf])
def test_from_axis_angle_refuses_angle_not_finite(angle):
    with pytest.raises(ValueError, match="angle: contains NaN or infinity"):
        rotation.from_axis_angle([1, 0, 0], angle)


def test_log_of_a_subnormal_quaternion():
    np.testing.assert_allclose(rotation.qlog([1e-310, 0, 0, 0]), [np.log(1e-310), 0, 0, 0])
    out = rotation.qlog([1e-310, 1e-310, 0, 0])
    np.testing.assert_allclose(out, [np.log(np.hypot(1e-310, 1e-310)), np.pi / 4, 0, 0])


def test_exp_that_overflows_is_refused():
    with pytest.raises(ValueError, match=r"q: .*overflows"):
        rotation.qexp([710, 0, 0, 0])
    assert np.isfinite(rotation.qexp([709, 0, 0, 0])).all()


def test_inverse_that_overflows_is_refused():
    with pytest.raises(ValueError, match=r"quaternion: .*overflows"):
        rotation.inv([1e-310, 0, 0, 0])
    np.testing.assert_allclose(rotation.inv([1e-200, 0, 0, 0]), [1e200, 0, 0, 0])
    np.testing.assert_allclose(rotation.inv([1e200, 1e200, 0, 0]), [0.5e-200, -0.5e-200, 0, 0])


@pytest.mark.parametrize("matrix, why", [
    (np.eye(3) * 1e308, "not a rotation"),
    (np.zeros((3, 3)), "not a rotation"),
    (-np.eye(3), "a reflection"),
    (np.diag([1.0, 1.0, 1.01]), "not a rotation"),
])
def test_from_matrix_refuses_what_is_not_a_rotation(matrix, why):
    with pytest.raises(ValueError, match=f"matrix: .*{why}"):
        rotation.from_matrix(matrix)


def test_from_matrix_accepts_rounded_rotations():
    exact = Rotation.from_euler("xyz", [0.3, -0.2, 1.1])
    q = rotation.from_matrix(np.round(exact.as_matrix(), 4))  # as a user types it
    w, x, y, z = q
    assert (to_scipy(q) * exact.inv()).magnitude() < 2e-4


@pytest.mark.parametrize("call", [
    lambda: rotation.normalize([1 + 1j, 0, 0, 0]),
    lambda: rotation.from_axis_angle([1, 0, 0], 1 + 2j),
    lambda: rotation.from_euler([1j, 0, 0], "xyz"),
    lambda: rotation.slerp([1, 0, 0, 0], [0, 1, 0, 0], 0.5j),
    lambda: rotation.from_matrix(np.eye(3) * (1 + 0j)),
])
def test_complex_input_is_refused(call):
    with pytest.raises(ValueError, match="complex"):
        call()


@pytest.mark.parametrize("form", rotation.SLERP_FORMS)
def test_slerp_to_the_antipode_without_shortest_is_refused_by_every_form(form):
    q = np.array([0.6, 0.0, 0.8, 0.0])
    with pytest.raises(ValueError, match="q0 and q1 are opposite"):
        rotation.slerp(q, -q, 0.5, shortest=False, form=form)
    messages = set()
    for other in rotation.SLERP_FORMS:
        try:
            rotation.slerp(q, -q, 0.5, shortest=False, form=other)
        except ValueError as error:
            messages.add((type(error), str(error)))
    assert len(messages) == 1
