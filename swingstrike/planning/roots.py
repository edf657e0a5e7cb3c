"""A root of a scalar function in a sign-changing bracket (Brent's method, 1973).

The strike-time equations (5.1)-(5.3) are solved by bracketing each sign change of the
residual on a time grid (swingstrike.planning.strike_time) and refining it here. Brent's
method keeps a bracket [b, c] with f(b), f(c) of opposite signs and tries, at each step,
inverse quadratic interpolation through the last three points (or the secant through two);
it takes the step only if it falls well inside the bracket and shrinks faster than
bisection would have, and bisects otherwise. So it converges superlinearly on a smooth
function and is never slower than bisection (about log2((b - a) / xtol) steps).

Written here rather than taken from scipy.optimize, whose import costs the planner about
0.9 s of CPU at every start of the stand; tests/planning/test_roots.py checks it against
scipy's brentq.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

DBL_EPS = sys.float_info.epsilon


class NoBracket(ValueError):
    """f(a) and f(b) have the same sign (or one is not finite): no root is bracketed."""


def bracketed_root(f: Callable[[float], float], a: float, b: float, xtol: float = 2e-12,
                   rtol: float = 4.0 * DBL_EPS, max_iter: int = 200) -> float:
    """A point within ``xtol + rtol |x|`` of a sign change of ``f`` in [a, b].

    ``f(a)`` and ``f(b)`` must have opposite signs (a zero at an end is returned as is).
    At a discontinuity where f changes sign without a zero (a pole) it returns the
    discontinuity, as bisection would: the caller tells roots from poles by |f| there.
    Raises NoBracket, or RuntimeError if ``max_iter`` steps did not converge (cannot happen
    for max_iter above about 2100, the bisection count over the whole float range).
    """
    fa, fb = float(f(a)), float(f(b))
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if not (fa < 0.0 < fb or fb < 0.0 < fa):
        raise NoBracket(f"f({a!r}) = {fa!r} and f({b!r}) = {fb!r}: no sign change")
    # b: the best estimate so far; c: the far end of the bracket (f(c) opposite to f(b));
    # a: the previous b (with c, the points of the interpolation).
    c, fc = a, fa
    step = last_step = b - a
    for _ in range(max_iter):
        if (fb > 0.0) == (fc > 0.0):            # the root left [b, c]: take a as far end
            c, fc = a, fa
            step = last_step = b - a
        if abs(fc) < abs(fb):                   # make b the end nearer the root
            a, fa = b, fb
            b, fb = c, fc
            c, fc = a, fa
        tol = 0.5 * (xtol + rtol * abs(b))
        half = 0.5 * (c - b)                    # the bisection step from b
        if abs(half) <= tol or fb == 0.0:
            return b
        if abs(last_step) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:                          # two points: the secant
                p, q = 2.0 * half * s, 1.0 - s
            else:                               # three: inverse quadratic interpolation
                qa, r = fa / fc, fb / fc
                p = s * (2.0 * half * qa * (qa - r) - (b - a) * (r - 1.0))
                q = (qa - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            p = abs(p)
            # accept the interpolated step p / q only if it lands inside the bracket (3/4 of
            # the way at most) and is less than half the step before last
            if 2.0 * p < min(3.0 * half * q - abs(tol * q), abs(last_step * q)):
                last_step, step = step, p / q
            else:
                step = last_step = half
        else:
            step = last_step = half
        a, fa = b, fb
        b += step if abs(step) > tol else (tol if half > 0.0 else -tol)
        fb = float(f(b))
    raise RuntimeError(f"no convergence in {max_iter} steps (bracket [{b!r}, {c!r}])")
