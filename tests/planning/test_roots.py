"""Brent's method (swingstrike.planning.roots) against scipy's brentq, which it replaces."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from swingstrike.planning.roots import NoBracket, bracketed_root


@settings(max_examples=300, deadline=None)
@given(root=st.floats(-0.99, 0.99), gain=st.floats(0.01, 50.0), cubic=st.floats(0.0, 5.0),
       wiggle=st.floats(0.0, 0.9), xtol=st.sampled_from([1e-12, 1e-9, 1e-5, 1e-3]))
def test_the_root_of_a_monotone_function_is_found_to_xtol(root, gain, cubic, wiggle,
                                                          xtol) -> None:
    # strictly increasing: one root, at ``root`` (the sine's slope is below the line's)
    def f(x: float) -> float:
        d = x - root
        return gain * (d + cubic * d ** 3 + wiggle * math.sin(d) * 0.99)

    calls: list[float] = []
    ours = bracketed_root(lambda x: calls.append(x) or f(x), -1.0, 1.0, xtol=xtol)
    n_ours = len(calls)
    calls.clear()
    theirs = brentq(lambda x: calls.append(x) or f(x), -1.0, 1.0, xtol=xtol)
    assert abs(ours - root) <= xtol + 1e-15
    assert abs(ours - theirs) <= 2.0 * xtol
    assert n_ours <= len(calls) + 2                 # as few evaluations as scipy's
    assert n_ours <= math.ceil(math.log2(2.0 / xtol)) + 4   # never much worse than bisection


def test_a_pole_is_returned_as_the_sign_change_and_ends_that_are_roots_as_such() -> None:
    pole = bracketed_root(lambda x: 1.0 / (x - 1.1), 0.0, 3.0, xtol=1e-9)
    assert abs(pole - 1.1) < 1e-9                   # the caller tells it by |f| there
    assert bracketed_root(math.sin, 0.0, 1.0) == 0.0
    assert bracketed_root(math.sin, -1.0, 0.0) == 0.0


def test_a_discontinuous_step_converges_onto_the_step() -> None:
    x = bracketed_root(lambda t: -1.0 if t < 0.3 else 2.0, 0.0, 1.0, xtol=1e-10)
    assert abs(x - 0.3) <= 1e-10


@pytest.mark.parametrize("a, b", [(0.5, 1.0), (2.0, 2.5)])
def test_no_sign_change_is_refused(a, b) -> None:
    with pytest.raises(NoBracket, match="no sign change"):
        bracketed_root(lambda t: (t - 1.5) ** 2 + 0.1, a, b)
    with pytest.raises(NoBracket):
        bracketed_root(lambda t: math.nan, a, b)
