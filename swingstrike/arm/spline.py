"""A not-a-knot cubic spline through joint samples: q(s) and its first three derivatives.

The strike path's q(s) (swingstrike.arm.strike_path.StrikePath) is a C2 cubic
through the IK solutions at a few dozen arc-length samples. This is that spline, written
out (scipy.interpolate's CubicSpline with its default "not-a-knot" ends gives the same
curve; tests/arm/test_spline.py checks it to 1e-12): importing scipy.interpolate costs
about 0.9 s of CPU, paid at startup by the simulated stand, the planner and the sequencer.

On each interval [x_i, x_{i+1}] with h = x - x_i the spline is
``c[0, i] h^3 + c[1, i] h^2 + c[2, i] h + c[3, i]``. The slopes s_i at the knots solve the
C2 conditions at the interior knots,
``dx_i s_{i-1} + 2 (dx_{i-1} + dx_i) s_i + dx_{i-1} s_{i+1} = 3 (dx_i m_{i-1} + dx_{i-1} m_i)``
(m_i: the slope of the chord of interval i), and at each end the not-a-knot condition
(the third derivative is continuous across the second and the second-to-last knot).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


class NotAKnotSpline:
    """The cubic spline through (x_k, y_k), y of shape (n,) or (n, m) (m curves at once)."""

    def __init__(self, x: ArrayLike, y: ArrayLike) -> None:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or x.size < 2 or y.shape[0] != x.size:
            raise ValueError(f"need n >= 2 increasing knots and n rows of values, got x "
                             f"{x.shape} and y {y.shape}")
        dx = np.diff(x)
        if not np.all(dx > 0.0) or not np.all(np.isfinite(x)):
            raise ValueError("the knots must be finite and strictly increasing")
        flat = y.reshape(x.size, -1)
        self.x = x
        self._shape = y.shape[1:]
        chord = np.diff(flat, axis=0) / dx[:, None]
        slopes = _knot_slopes(x, dx, chord)
        t = (slopes[:-1] + slopes[1:] - 2.0 * chord) / dx[:, None]
        # c: (4, n - 1, m), highest power first (as scipy's PPoly.c)
        self.c = np.stack([t / dx[:, None], (chord - slopes[:-1]) / dx[:, None] - t,
                           slopes[:-1], flat[:-1]]).reshape(4, x.size - 1, *self._shape)

    def __call__(self, s: ArrayLike, nu: int = 0) -> np.ndarray:
        """d^nu y / dx^nu at ``s`` (nu = 0..3); beyond the knots, the end cubics continue."""
        if nu not in (0, 1, 2, 3):
            raise ValueError(f"derivative order must be 0..3, got {nu}")
        s = np.asarray(s, dtype=float)
        i = np.clip(np.searchsorted(self.x, s, side="right") - 1, 0, self.x.size - 2)
        h = (s - self.x[i]).reshape(s.shape + (1,) * len(self._shape))
        c3, c2, c1, c0 = self.c[0, i], self.c[1, i], self.c[2, i], self.c[3, i]
        if nu == 0:
            return ((c3 * h + c2) * h + c1) * h + c0
        if nu == 1:
            return (3.0 * c3 * h + 2.0 * c2) * h + c1
        if nu == 2:
            return 6.0 * c3 * h + 2.0 * c2
        return 6.0 * c3 + 0.0 * h


def _knot_slopes(x: np.ndarray, dx: np.ndarray, chord: np.ndarray) -> np.ndarray:
    """The spline's first derivative at each knot, (n, m), from the chords' slopes (n - 1, m)."""
    n = x.size
    if n == 2:                       # a straight line
        return np.vstack([chord, chord])
    if n == 3:                       # not-a-knot at both ends of one cubic: the parabola
        a = np.array([[1.0, 1.0, 0.0],
                      [dx[1], 2.0 * (dx[0] + dx[1]), dx[0]],
                      [0.0, 1.0, 1.0]])
        b = np.vstack([2.0 * chord[0], 3.0 * (dx[1] * chord[0] + dx[0] * chord[1]),
                       2.0 * chord[1]])
        return np.linalg.solve(a, b)
    a = np.zeros((n, n))
    b = np.empty((n, chord.shape[1]))
    for i in range(1, n - 1):
        a[i, i - 1], a[i, i], a[i, i + 1] = dx[i], 2.0 * (dx[i - 1] + dx[i]), dx[i - 1]
        b[i] = 3.0 * (dx[i] * chord[i - 1] + dx[i - 1] * chord[i])
    d = x[2] - x[0]
    a[0, 0], a[0, 1] = dx[1], d
    b[0] = ((dx[0] + 2.0 * d) * dx[1] * chord[0] + dx[0] ** 2 * chord[1]) / d
    d = x[-1] - x[-3]
    a[-1, -1], a[-1, -2] = dx[-2], d
    b[-1] = ((dx[-1] ** 2) * chord[-2] + (2.0 * d + dx[-1]) * dx[-2] * chord[-1]) / d
    return np.linalg.solve(a, b)
