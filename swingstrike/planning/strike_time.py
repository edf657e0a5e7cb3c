"""Strike times of paper section 5: tau table, settings, a root, the shared root bracketing.

The tau re-solve of (5.1) and (5.2) is here too; the roots themselves are per operation:
swingstrike.planning.target_roots (operation 1), ball_roots ((5.1) and the bisecting-plane
aiming) and combo_roots ((5.2)).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from swingstrike.estimation.model import MotionModel, position_at
from swingstrike.planning.roots import bracketed_root
from swingstrike.stand import packaged_stand

OPERATIONS = ("target", "ball", "combo")

ScalarFn = Callable[[float], float]
GridFn = Callable[[np.ndarray], np.ndarray]

#: Two roots closer than this after the tau re-solve are the same root (two tau = 0 roots
#: can converge onto one).
_SAME_ROOT_S = 1e-3


@dataclass(frozen=True)
class TauTable:
    """The flight-time lead tau (s) chosen from the distance d (m) between the balls at t_s.

    The paper picks tau <= 0.3 s "from a discrete set found by experiment" by d. Here:
    breakpoints ``distances_m`` (strictly increasing) -> ``taus_s``, linearly interpolated and
    clamped at the ends (repeat a distance to make a step). Campaigns tune the numbers;
    :meth:`physical` gives the default.
    """

    distances_m: tuple[float, ...]
    taus_s: tuple[float, ...]

    def __post_init__(self) -> None:
        d = tuple(float(v) for v in self.distances_m)
        t = tuple(float(v) for v in self.taus_s)
        if len(d) < 1 or len(d) != len(t):
            raise ValueError("TauTable needs as many taus as distances (at least one)")
        if not all(math.isfinite(v) for v in d + t):
            raise ValueError("TauTable entries must be finite")
        if any(b < a for a, b in zip(d, d[1:])):
            raise ValueError("TauTable.distances_m must be non-decreasing")
        if any(v < 0.0 or v > 1.0 for v in t):
            raise ValueError("TauTable.taus_s must be in [0, 1] s")
        object.__setattr__(self, "distances_m", d)
        object.__setattr__(self, "taus_s", t)

    def lookup(self, distance_m: float) -> float:
        """tau (s) for the distance d (m) between the balls at the strike."""
        return float(np.interp(distance_m, self.distances_m, self.taus_s))

    @classmethod
    def physical(cls, ball_speed_m_s: float = 1.0, contact_distance_m: float | None = None,
                 tau_max_s: float = 0.3, d_max_m: float = 1.0, n: int = 21) -> TauTable:
        """Default: the bat ball's flight to contact at ``ball_speed_m_s``,
        tau(d) = min(tau_max, max(0, d - 2R) / v) (2R = ``contact_distance_m``, the centre
        distance at contact; default: the packaged stand's ball diameter), on n breakpoints
        over [0, d_max]."""
        if contact_distance_m is None:
            contact_distance_m = packaged_stand().balls[0].diameter_m
        d = np.linspace(0.0, d_max_m, n)
        tau = np.clip((d - contact_distance_m) / ball_speed_m_s, 0.0, tau_max_s)
        return cls(tuple(d.tolist()), tuple(tau.tolist()))


@dataclass(frozen=True)
class StrikeTimeConfig:
    """Root finding settings.

    ``grid_dt_s``: sampling step of the residuals (<< pi/w ~ 1.5 s; 10 ms finds roots more
    than 10 ms apart). ``xtol_s``: the root refinement's tolerance (s).
    ``max_sine_residual``: a root of a collinearity equation is accepted when |sin| of the
    angle between the two directions is below it there. ``min_deflection_m``: at a root of (5.1) the bat ball must be at
    least this far from its rest point (the cross-multiplied form vanishes trivially at
    the rest point, where (5.1)'s left side has no direction). ``refine_window``: a
    nonlinear model's analytic root is refined within +- this fraction of pi/w.
    ``tau_iterations``/``tau_tolerance_s``: re-solving with tau = table(d) until tau settles.
    ``tau_search_window``: after a tau change the root is looked for within +- this
    fraction of pi/w of the previous one.
    """

    grid_dt_s: float = 0.01
    xtol_s: float = 1e-7
    max_sine_residual: float = 1e-4
    min_deflection_m: float = 0.003
    refine_window: float = 0.45
    tau_iterations: int = 4
    tau_tolerance_s: float = 1e-4
    tau_search_window: float = 0.4

    def __post_init__(self) -> None:
        if not (0.0 < self.grid_dt_s <= 0.1 and self.xtol_s > 0.0 and self.max_sine_residual > 0.0
                and self.min_deflection_m >= 0.0 and 0.0 < self.refine_window < 0.5
                and self.tau_iterations >= 1 and self.tau_tolerance_s > 0.0
                and 0.0 < self.tau_search_window < 0.5):
            raise ValueError(f"StrikeTimeConfig: invalid settings {self!r}")


@dataclass(frozen=True)
class Root:
    """One candidate strike time.

    ``t_s``: strike time (s, monotonic clock). ``tau_s``: flight-time lead, the collision is
    expected at ``t_collision_s`` = t_s + tau (target operation: tau = 0). ``k``: index of
    the root in its sequence (target: the progression index from the model's epoch;
    others: order in the horizon). ``group``: "near"/"far" (target: ball 1 on the arm's /
    the target's side of its rest point), "opposite"/"same" (ball: velocity directions of
    the balls at the strike), "front"/"behind" (combo: ball 2 inside / outside the paper's
    half-space and between ball 1 and the target). ``kind``: "line" (a root of the
    operation's collinearity equation), "plane" (bisecting-plane aiming: ball 2 crosses
    the plane at t_collision) or "nearest" (ball 2 nearest to the plane then).
    """

    t_s: float
    k: int
    group: str
    tau_s: float = 0.0
    t_collision_s: float = math.nan
    kind: str = "line"


# --------------------------------------------------------------------------- bracketing
def equivalent_coefficients(model: MotionModel) -> tuple[float, float, float, float]:
    """(c1, c2, c3, c4) m of (3.1) at the model's epoch.

    Linear kind: its params. Nonlinear kind: the linear motion with the same deflection
    and velocity at the epoch, c1 = dx0, c2 = (vx0 + alpha dx0) / w (likewise c3, c4): a
    first guess that the numeric refinement corrects on the model's own evaluation.
    """
    p = [float(v) for v in model.params]
    if model.kind == "linear":
        return p[0], p[1], p[2], p[3]
    a, w = model.alpha_per_s, model.omega_rad_s
    return p[0], (p[2] + a * p[0]) / w, p[1], (p[3] + a * p[1]) / w


def half_period_s(model: MotionModel) -> float:
    """pi / w (s): the step of the target operation's roots."""
    return math.pi / model.omega_rad_s


def bracket_roots(f_grid: GridFn, f_scalar: ScalarFn, t_lo: float, t_hi: float, dt: float,
                  xtol: float) -> Iterator[float]:
    """Roots of f in [t_lo, t_hi], in increasing time, found robustly.

    Sample f on a grid of step <= dt (vectorised), bracket every sign change, refine each
    by Brent's method (lazily: a caller that stops early pays only for the roots it used).
    A bracket whose refined point has |f| above both end values is a pole (a ratio whose
    denominator crosses zero changes sign without a root) and is rejected; brackets with
    non-finite samples are skipped.
    """
    if not (t_hi > t_lo):
        return
    n = max(2, int(math.ceil((t_hi - t_lo) / dt)) + 1)
    t = np.linspace(t_lo, t_hi, n)
    y = np.asarray(f_grid(t), dtype=float)
    finite = np.isfinite(y)
    zero = finite & (y == 0.0)
    change = finite[:-1] & finite[1:] & (y[:-1] * y[1:] < 0.0)
    marks = np.nonzero(zero[:-1] | change)[0].tolist()
    if zero[-1]:
        marks.append(n - 1)
    last = -math.inf
    for i in marks:
        yi = float(y[i])
        if yi == 0.0:
            root = float(t[i])
        else:
            yj = float(y[i + 1])
            root = float(bracketed_root(f_scalar, float(t[i]), float(t[i + 1]), xtol=xtol))
            fr = abs(f_scalar(root))
            if fr > min(abs(yi), abs(yj)) and fr > 1e-12:
                continue   # a pole, not a root
        if root - last > 2.0 * xtol:
            last = root
            yield root


def nearest_root(f_grid: GridFn, f_scalar: ScalarFn, t_c: float, half: float, dt: float,
                 xtol: float) -> float | None:
    """The root of f nearest t_c within [t_c - half, t_c + half] (None if there is none)."""
    best: float | None = None
    for r in bracket_roots(f_grid, f_scalar, t_c - half, t_c + half, dt, xtol):
        if best is None or abs(r - t_c) < abs(best - t_c):
            best = r
    return best


# --------------------------------------------------------------------------- the tau lead
def distance_at(bat: MotionModel, other: MotionModel, t_s: float) -> float:
    """d: horizontal distance between the balls at t_s (m), the paper's argument of tau."""
    x1, y1 = position_at(bat, t_s)
    x2, y2 = position_at(other, t_s)
    return math.hypot(x2 - x1, y2 - y1)


def with_tau(f_for_tau: Callable[[float], tuple[GridFn, ScalarFn]], bat: MotionModel,
             other: MotionModel, t0: float, tau_table: TauTable,
             config: StrikeTimeConfig) -> tuple[float, float] | None:
    """Paper: t_s with tau = 0, then tau = table(d(t_s)), then t_s again (repeated until tau
    settles). Returns (t_s, tau) or None when the root is lost."""
    t_s, tau = t0, 0.0
    half = config.tau_search_window * half_period_s(bat)
    for _ in range(config.tau_iterations):
        new_tau = tau_table.lookup(distance_at(bat, other, t_s))
        if abs(new_tau - tau) < config.tau_tolerance_s:
            break
        tau = new_tau
        g, f = f_for_tau(tau)
        r = nearest_root(g, f, t_s, half, config.grid_dt_s, config.xtol_s)
        if r is None:
            return None
        t_s = r
    return t_s, tau


def tau_roots(for_tau: Callable[[float], tuple[GridFn, ScalarFn]], bat: MotionModel,
              other: MotionModel, t_lo: float, t_hi: float, tau_table: TauTable,
              config: StrikeTimeConfig, accept: Callable[[float, float], bool],
              group: Callable[[float, float], str]) -> Iterator[Root]:
    """The roots of a collinearity equation with the flight lead tau, lazily in time order:
    bracketed at tau = 0, then re-solved with tau from the table (:func:`with_tau`); kept
    where ``accept(t_s, tau)``, inside [t_lo, t_hi] and not a repeat of the previous root
    (within _SAME_ROOT_S); ``group(t_s, tau)`` names the root group. Shared by (5.1), (5.2)."""
    g0, f0 = for_tau(0.0)
    k = 0
    last = -math.inf
    for t0 in bracket_roots(g0, f0, t_lo, t_hi, config.grid_dt_s, config.xtol_s):
        res = with_tau(for_tau, bat, other, t0, tau_table, config)
        if res is None:
            continue
        t_s, tau = res
        if not accept(t_s, tau) or t_s < t_lo or t_s - last < _SAME_ROOT_S:
            continue
        last = t_s
        yield Root(t_s=t_s, k=k, group=group(t_s, tau), tau_s=tau, t_collision_s=t_s + tau,
                   kind="line")
        k += 1
