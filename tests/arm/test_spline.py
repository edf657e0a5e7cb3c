"""The strike path's spline (swingstrike.arm.spline) against scipy's CubicSpline, whose
default not-a-knot ends it writes out, and the strike path built on it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from swingstrike.arm.spline import NotAKnotSpline


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 40), curves=st.integers(1, 6), seed=st.integers(0, 2**32 - 1))
def test_the_spline_and_its_derivatives_are_scipys_not_a_knot_spline(n, curves, seed) -> None:
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.001, 0.1, n))
    y = rng.normal(scale=2.0, size=(n, curves))
    ours, ref = NotAKnotSpline(x, y), CubicSpline(x, y, axis=0)
    s = np.concatenate([x, rng.uniform(x[0] - 0.02, x[-1] + 0.02, 200)])
    for nu in range(4):
        want = ref(s, nu)
        scale = max(1.0, float(np.max(np.abs(want))))
        # 1e-10 of the largest value: the third derivative of close knots reaches 1e6 and
        # differs from scipy's by rounding (seen: 1.2e-6 at 1.2e6)
        assert np.max(np.abs(ours(s, nu) - want)) <= 1e-10 * scale, nu
    assert ours(float(s[-1]), 1).shape == (curves,)          # a scalar gives one row
    np.testing.assert_allclose(ours(x), y, rtol=0, atol=1e-12)  # it goes through the knots


def test_one_dimensional_values_give_scalars() -> None:
    x, y = np.array([0.0, 1.0, 2.5, 3.0]), np.array([0.0, 2.0, -1.0, 0.5])
    assert NotAKnotSpline(x, y)(1.7).shape == ()
    assert NotAKnotSpline(x, y)(np.array([0.5, 1.7])).shape == (2,)
    np.testing.assert_allclose(NotAKnotSpline(x, y)(x), y, atol=1e-14)


@pytest.mark.parametrize("x, y, why", [
    ([0.0], [[1.0]], "n >= 2"),
    ([0.0, 0.0, 1.0], [1.0, 2.0, 3.0], "strictly increasing"),
    ([0.0, 1.0, np.nan], [1.0, 2.0, 3.0], "strictly increasing"),
    ([0.0, 1.0], [1.0, 2.0, 3.0], "n rows"),
])
def test_bad_knots_are_refused(x, y, why) -> None:
    with pytest.raises(ValueError, match=why):
        NotAKnotSpline(x, y)


def test_the_derivative_order_is_checked() -> None:
    with pytest.raises(ValueError, match="0..3"):
        NotAKnotSpline([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])(0.5, 4)
