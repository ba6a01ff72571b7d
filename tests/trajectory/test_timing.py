"""armctl.trajectory.timing: segment time scalings against polynomial closed forms."""

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from armctl.errors import InputError
from armctl.trajectory.timing import EASINGS, scale, scale_segments

TAU = np.linspace(0.0, 1.0, 101)
# independent references: the polynomials by their coefficients, differentiated by numpy
REFERENCE = {
    "linear": Polynomial([0.0, 1.0]),
    "minimum-jerk": Polynomial([0.0, 0.0, 0.0, 10.0, -15.0, 6.0]),
}


@pytest.mark.parametrize("name", EASINGS)
def test_scaling_and_derivatives_match_the_polynomial(name):
    s, ds, dds = scale(name, TAU)
    poly = REFERENCE[name]
    np.testing.assert_allclose(s, poly(TAU), rtol=0, atol=1e-14)
    np.testing.assert_allclose(ds, poly.deriv(1)(TAU), rtol=0, atol=1e-13)
    np.testing.assert_allclose(dds, poly.deriv(2)(TAU), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", EASINGS)
def test_ends_are_exact_and_path_is_monotone(name):
    s, ds, _ = scale(name, np.array([0.0, 1.0]))
    assert s[0] == 0.0 and s[1] == 1.0
    inside = scale(name, TAU)
    assert np.all(np.diff(inside.s) > 0)
    assert np.all(inside.ds >= 0)


def test_minimum_jerk_stops_at_both_ends():
    s, ds, dds = scale("minimum-jerk", np.array([0.0, 1.0]))
    assert np.all(ds == 0.0) and np.all(dds == 0.0)
    # the peak speed 15/8 sits at the middle, where the acceleration changes sign
    mid = scale("minimum-jerk", 0.5)
    assert mid.ds == pytest.approx(1.875, abs=1e-15) and abs(mid.dds) <= 1e-15


def test_shape_follows_tau():
    assert scale("minimum-jerk", 0.25).s.shape == ()
    assert scale("linear", np.zeros((2, 3))).dds.shape == (2, 3)


def test_unknown_easing_names_the_choices():
    with pytest.raises(InputError, match=r"easing must be one of 'linear', 'minimum-jerk'; got 'cubic'"):
        scale("cubic", TAU)
    with pytest.raises(InputError, match="got 'ease'"):
        scale_segments(("linear", "ease"), np.zeros(3, dtype=int), np.zeros(3))


def test_segments_use_their_own_easing():
    rng = np.random.default_rng(7)
    easings = ("linear", "minimum-jerk", "minimum-jerk", "linear")
    segment = rng.integers(0, len(easings), size=200)
    tau = rng.random(200)
    mixed = scale_segments(easings, segment, tau)
    for k, name in enumerate(easings):
        alone = scale(name, tau[segment == k])
        for got, want in zip(mixed, alone):
            np.testing.assert_array_equal(got[segment == k], want)
