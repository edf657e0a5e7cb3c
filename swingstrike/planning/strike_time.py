"""Strike-time equations of paper section 5 on the models' deflections: roots, groups, tau."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from swingstrike.estimation.model import (
    MotionModel,
    deflection_at,
    evaluate,
    position_at,
    positions,
    state_at,
)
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


# --------------------------------------------------------------------------- helpers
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


def _nearest_root(f_grid: GridFn, f_scalar: ScalarFn, t_c: float, half: float, dt: float,
                  xtol: float) -> float | None:
    """The root of f nearest t_c within [t_c - half, t_c + half] (None if there is none)."""
    best: float | None = None
    for r in bracket_roots(f_grid, f_scalar, t_c - half, t_c + half, dt, xtol):
        if best is None or abs(r - t_c) < abs(best - t_c):
            best = r
    return best


# --------------------------------------------------------------------------- operation 1
def target_residual(model: MotionModel, target_xy: tuple[float, float], t_s: float) -> float:
    """Cross-multiplied line condition of operation 1: dx(t)(y_c - y_b) - dy(t)(x_c - x_b)
    (m^2; zero when ball 1 is on the line through its rest position and the target)."""
    dx, dy = deflection_at(model, t_s)
    return dx * (target_xy[1] - model.rest_y_m) - dy * (target_xy[0] - model.rest_x_m)


def target_ratio_residual(model: MotionModel, target_xy: tuple[float, float], t_s: float) -> float:
    """The paper's form (c1 cos wt + c2 sin wt)/(c3 cos wt + c4 sin wt) - (x_c - x_b)/(y_c - y_b),
    i.e. dx/dy - (x_c - x_b)/(y_c - y_b) (has poles where dy = 0; for tests and plots)."""
    dx, dy = deflection_at(model, t_s)
    return dx / dy - (target_xy[0] - model.rest_x_m) / (target_xy[1] - model.rest_y_m)


def target_roots(model: MotionModel, target_xy: tuple[float, float], t_lo: float, t_hi: float,
                 config: StrikeTimeConfig) -> list[Root]:
    """Strike times of operation 1 in [t_lo, t_hi]: ball 1 on the line through its rest
    position (x_b, y_b) and the target (x_c, y_c), with its group.

    With u = (x_c - x_b, y_c - y_b) and tau = t - epoch, the paper's condition
    (c1 cos w tau + c2 sin w tau) / (c3 cos w tau + c4 sin w tau) = u_x / u_y, cross-multiplied
    (which also covers u_y = 0) and with the common factor exp(-alpha tau) cancelled, is

        A cos w tau + B sin w tau = 0,   A = c1 u_y - c3 u_x,   B = c2 u_y - c4 u_x,

    whose roots form the arithmetic progression (cos = B/R, sin = -A/R at the root)

        tau_k = (atan2(-A, B) + k pi) / w,   k integer,   step pi / w.

    Along the line the ball is at s_k = d(tau_k) . u/|u|, and s_{k+1} has the opposite sign
    (cos and sin both flip): the roots alternate between the "near" group (s < 0: ball 1
    on the far side of its rest point from the target, i.e. towards the arm, struck through
    its rest point at the target) and the "far" group (s > 0). If A = B = 0 the orbit is a
    segment along the line itself and every instant qualifies: the turning points
    tau_k = (atan2(b, a) + k pi) / w of s = a cos + b sin (a = c1 u_x + c3 u_y,
    b = c2 u_x + c4 u_y, unit u) are used (the ball momentarily at rest).

    Nonlinear model: the analytic roots of the equivalent linear motion are refined with
    Brent's method on the model's own evaluation within +- ``refine_window`` pi/w
    (precession and the amplitude-dependent period move them); a root that cannot be
    bracketed is dropped.
    """
    ux, uy = target_xy[0] - model.rest_x_m, target_xy[1] - model.rest_y_m
    norm = math.hypot(ux, uy)
    if norm < 1e-9 or not (t_hi > t_lo):
        return []
    ux, uy = ux / norm, uy / norm
    c1, c2, c3, c4 = equivalent_coefficients(model)
    w = model.omega_rad_s
    a_coef, b_coef = c1 * uy - c3 * ux, c2 * uy - c4 * ux
    amp = max(abs(c1), abs(c2), abs(c3), abs(c4), 1e-12)
    if math.hypot(a_coef, b_coef) > 1e-9 * amp:
        theta0 = math.atan2(-a_coef, b_coef)
    else:
        theta0 = math.atan2(c2 * ux + c4 * uy, c1 * ux + c3 * uy)
    k_lo = math.ceil((w * (t_lo - model.epoch_s) - theta0) / math.pi)
    k_hi = math.floor((w * (t_hi - model.epoch_s) - theta0) / math.pi)
    half = config.refine_window * math.pi / w
    roots: list[Root] = []

    def f(t: float) -> float:
        return target_residual(model, target_xy, t)

    def f_grid(t: np.ndarray) -> np.ndarray:
        pos = positions(model, t)
        return (pos[:, 0] - model.rest_x_m) * uy - (pos[:, 1] - model.rest_y_m) * ux

    k_from = k_lo - (1 if model.kind != "linear" else 0)
    k_to = k_hi + (1 if model.kind != "linear" else 0)
    for k in range(k_from, k_to + 1):
        t_k = model.epoch_s + (theta0 + k * math.pi) / w
        if model.kind != "linear":
            r = _nearest_root(f_grid, f, t_k, half, min(config.grid_dt_s, half / 8.0),
                              config.xtol_s)
            if r is None:
                continue
            t_k = r
        if not (t_lo <= t_k <= t_hi) or (roots and t_k - roots[-1].t_s < config.xtol_s * 10):
            continue
        dx, dy = deflection_at(model, t_k)
        s = dx * ux + dy * uy
        roots.append(Root(t_s=t_k, k=k, group="near" if s < 0.0 else "far", tau_s=0.0,
                          t_collision_s=t_k, kind="line"))
    return roots


# --------------------------------------------------------------------------- operation 2
def ball_residual(bat: MotionModel, other: MotionModel, t_s: float, tau_s: float) -> float:
    """(5.1) cross-multiplied (m^2): dx0(t) Y - dy0(t) X with
    X = x_b - x_b0 + dx(t + tau) - dx0(t), Y likewise: zero when the bat ball's deflection
    is parallel to the line from the bat ball at t to the target ball at t + tau."""
    dx0, dy0 = deflection_at(bat, t_s)
    x2, y2 = position_at(other, t_s + tau_s)
    big_x = x2 - bat.rest_x_m - dx0
    big_y = y2 - bat.rest_y_m - dy0
    return dx0 * big_y - dy0 * big_x


def ball_ratio_residual(bat: MotionModel, other: MotionModel, t_s: float, tau_s: float) -> float:
    """(5.1) in the paper's ratio form, dx0/dy0 - X/Y (poles where dy0 = 0 or Y = 0)."""
    dx0, dy0 = deflection_at(bat, t_s)
    x2, y2 = position_at(other, t_s + tau_s)
    return dx0 / dy0 - (x2 - bat.rest_x_m - dx0) / (y2 - bat.rest_y_m - dy0)


def _ball_grid(bat: MotionModel, other: MotionModel, tau_s: float) -> GridFn:
    def g(t: np.ndarray) -> np.ndarray:
        p1 = positions(bat, t)
        p2 = positions(other, t + tau_s)
        d0x, d0y = p1[:, 0] - bat.rest_x_m, p1[:, 1] - bat.rest_y_m
        return d0x * (p2[:, 1] - p1[:, 1]) - d0y * (p2[:, 0] - p1[:, 0])
    return g


def ball_sine(bat: MotionModel, other: MotionModel, t_s: float,
              tau_s: float) -> tuple[float, float]:
    """(|sin| of the angle between the bat ball's deflection and the line to the target ball,
    |bat deflection| m) at t_s: the scale-free check of a (5.1) root."""
    dx0, dy0 = deflection_at(bat, t_s)
    x2, y2 = position_at(other, t_s + tau_s)
    rx, ry = x2 - bat.rest_x_m - dx0, y2 - bat.rest_y_m - dy0
    nd, nr = math.hypot(dx0, dy0), math.hypot(rx, ry)
    if nd == 0.0 or nr == 0.0:
        return 1.0, nd
    return abs(dx0 * ry - dy0 * rx) / (nd * nr), nd


def velocity_group(bat: MotionModel, other: MotionModel, t_s: float) -> str:
    """"opposite" when the balls' velocities point in opposite directions at t_s
    (v0 . v < 0, the paper's first group of (5.1)), else "same"."""
    v1 = state_at(bat, t_s)
    v2 = state_at(other, t_s)
    return "opposite" if v1[2] * v2[2] + v1[3] * v2[3] < 0.0 else "same"


def distance_at(bat: MotionModel, other: MotionModel, t_s: float) -> float:
    """d: horizontal distance between the balls at t_s (m), the paper's argument of tau."""
    x1, y1 = position_at(bat, t_s)
    x2, y2 = position_at(other, t_s)
    return math.hypot(x2 - x1, y2 - y1)


def _with_tau(f_for_tau: Callable[[float], tuple[GridFn, ScalarFn]], bat: MotionModel,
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
        r = _nearest_root(g, f, t_s, half, config.grid_dt_s, config.xtol_s)
        if r is None:
            return None
        t_s = r
    return t_s, tau


def _tau_roots(for_tau: Callable[[float], tuple[GridFn, ScalarFn]], bat: MotionModel,
               other: MotionModel, t_lo: float, t_hi: float, tau_table: TauTable,
               config: StrikeTimeConfig, accept: Callable[[float, float], bool],
               group: Callable[[float, float], str]) -> Iterator[Root]:
    """The roots of a collinearity equation with the flight lead tau, lazily in time order:
    bracketed at tau = 0, then re-solved with tau from the table (:func:`_with_tau`); kept
    where ``accept(t_s, tau)``, inside [t_lo, t_hi] and not a repeat of the previous root
    (within _SAME_ROOT_S); ``group(t_s, tau)`` names the root group. Shared by (5.1), (5.2)."""
    g0, f0 = for_tau(0.0)
    k = 0
    last = -math.inf
    for t0 in bracket_roots(g0, f0, t_lo, t_hi, config.grid_dt_s, config.xtol_s):
        res = _with_tau(for_tau, bat, other, t0, tau_table, config)
        if res is None:
            continue
        t_s, tau = res
        if not accept(t_s, tau) or t_s < t_lo or t_s - last < _SAME_ROOT_S:
            continue
        last = t_s
        yield Root(t_s=t_s, k=k, group=group(t_s, tau), tau_s=tau, t_collision_s=t_s + tau,
                   kind="line")
        k += 1


def ball_roots(bat: MotionModel, other: MotionModel, t_lo: float, t_hi: float,
               tau_table: TauTable, config: StrikeTimeConfig) -> Iterator[Root]:
    """Roots of (5.1) in [t_lo, t_hi], lazily in time order, each with its tau and group.

    (5.1): dx0(t)/dy0(t) = [x_b - x_b0 + dx(t + tau) - dx0(t)]
                          / [y_b - y_b0 + dy(t + tau) - dy0(t)]:
    the bat ball (0) lies on the line through its own rest point and the target ball's
    position at t + tau. Physically: struck along that line, the bat ball stays on it, since
    the (linearised) restoring force is central. Solved cross-multiplied (no poles) on a grid,
    each sign change refined by Brent's method; a root is kept only where the bat ball is at
    least ``min_deflection_m`` from its rest point and |sin(angle)| < ``max_sine_residual`` (else
    it is the spurious zero of the cross product at the rest point). tau: the paper's
    procedure (:func:`_with_tau`). Group: :func:`velocity_group`.
    """
    def for_tau(tau: float) -> tuple[GridFn, ScalarFn]:
        return _ball_grid(bat, other, tau), lambda t: ball_residual(bat, other, t, tau)

    def accept(t_s: float, tau: float) -> bool:
        sine, nd = ball_sine(bat, other, t_s, tau)
        return nd >= config.min_deflection_m and sine <= config.max_sine_residual

    yield from _tau_roots(for_tau, bat, other, t_lo, t_hi, tau_table, config, accept,
                          lambda t_s, tau: velocity_group(bat, other, t_s))


def plane_distance(other: MotionModel, plane: tuple[tuple[float, float], float],
                   t_s: float) -> float:
    """Signed horizontal distance (m) of the target ball's centre from the bisecting plane
    (m . p - c, > 0 on its own side)."""
    (mx, my), c = plane
    x, y = position_at(other, t_s)
    return mx * x + my * y - c


def bisector_roots(bat: MotionModel, other: MotionModel, plane: tuple[tuple[float, float], float],
                   contact_offset_m: float, t_lo: float, t_hi: float, tau_table: TauTable,
                   config: StrikeTimeConfig) -> Iterator[Root]:
    """Improved aiming of operation 2: strikes whose collision happens in the bisecting plane.

    Collision times t_c: the target ball's centre at ``contact_offset_m`` (one ball radius)
    on its side of the plane (m . p2(t_c) - c = R), so the contact point, midway between
    the centres, is in the plane: both balls then hang at the same height and the bat ball
    cannot hit the target ball's string. If the target ball never gets there within the
    horizon, t_c are its moments nearest to the plane (minima of m . p2: m . v2 crosses 0
    upwards; kind "nearest"). The bat ball's finite speed: t_s = t_c - tau with
    tau = table(d(t_s)), iterated to a fixed point; the racket then aims ball 1 at ball 2's
    position at t_c (the planner's shooting aim). Group as in (5.1).
    """
    (mx, my), c = plane
    tau_max = max(tau_table.taus_s)

    def g_grid(t: np.ndarray) -> np.ndarray:
        p = positions(other, t)
        return mx * p[:, 0] + my * p[:, 1] - c - contact_offset_m

    def g(t: float) -> float:
        return plane_distance(other, plane, t) - contact_offset_m

    lo, hi = t_lo, t_hi + tau_max
    times = [(t, "plane") for t in bracket_roots(g_grid, g, lo, hi, config.grid_dt_s,
                                                 config.xtol_s)]
    if not times:
        def gv_grid(t: np.ndarray) -> np.ndarray:
            v = evaluate(other, t)[1]
            return mx * v[:, 0] + my * v[:, 1]

        def gv(t: float) -> float:
            s = state_at(other, t)
            return mx * s[2] + my * s[3]

        for t in bracket_roots(gv_grid, gv, lo, hi, config.grid_dt_s, config.xtol_s):
            if gv(t + 1e-3) > gv(t - 1e-3):    # minimum of the distance to the plane
                times.append((t, "nearest"))
    k = 0
    for t_c, kind in times:
        tau = tau_table.lookup(distance_at(bat, other, t_c))
        for _ in range(config.tau_iterations):
            new_tau = tau_table.lookup(distance_at(bat, other, t_c - tau))
            if abs(new_tau - tau) < config.tau_tolerance_s:
                tau = new_tau
                break
            tau = new_tau
        t_s = t_c - tau
        if not (t_lo <= t_s <= t_hi):
            continue
        yield Root(t_s=t_s, k=k, group=velocity_group(bat, other, t_s), tau_s=tau,
                   t_collision_s=t_c, kind=kind)
        k += 1


# --------------------------------------------------------------------------- operation 3
def combo_residual(bat: MotionModel, other: MotionModel, target_xy: tuple[float, float],
                   t_s: float, tau_s: float) -> float:
    """(5.2) cross-multiplied (m^2): [x_b - x_c + dx(t+tau)] [y_b0 - y_c + dy0(t)]
    - [y_b - y_c + dy(t+tau)] [x_b0 - x_c + dx0(t)]: zero when the target, ball 1 at t and
    ball 2 at t + tau are on one line."""
    x1, y1 = position_at(bat, t_s)
    x2, y2 = position_at(other, t_s + tau_s)
    xc, yc = target_xy
    return (x2 - xc) * (y1 - yc) - (y2 - yc) * (x1 - xc)


def combo_ratio_residual(bat: MotionModel, other: MotionModel, target_xy: tuple[float, float],
                         t_s: float, tau_s: float) -> float:
    """(5.2) in the paper's ratio form (poles where a denominator vanishes)."""
    x1, y1 = position_at(bat, t_s)
    x2, y2 = position_at(other, t_s + tau_s)
    xc, yc = target_xy
    return (x2 - xc) / (y2 - yc) - (x1 - xc) / (y1 - yc)


def _combo_grid(bat: MotionModel, other: MotionModel, target_xy: tuple[float, float],
                tau_s: float) -> GridFn:
    xc, yc = target_xy

    def g(t: np.ndarray) -> np.ndarray:
        p1 = positions(bat, t)
        p2 = positions(other, t + tau_s)
        return (p2[:, 0] - xc) * (p1[:, 1] - yc) - (p2[:, 1] - yc) * (p1[:, 0] - xc)
    return g


def combo_sine(bat: MotionModel, other: MotionModel, target_xy: tuple[float, float],
               t_s: float, tau_s: float) -> float:
    """|sin| of the angle at the target between the directions to ball 1 (t) and ball 2 (t+tau)."""
    x1, y1 = position_at(bat, t_s)
    x2, y2 = position_at(other, t_s + tau_s)
    ax, ay = x1 - target_xy[0], y1 - target_xy[1]
    bx, by = x2 - target_xy[0], y2 - target_xy[1]
    na, nb = math.hypot(ax, ay), math.hypot(bx, by)
    if na == 0.0 or nb == 0.0:
        return 1.0
    return abs(bx * ay - by * ax) / (na * nb)


def combo_group(bat: MotionModel, other: MotionModel, target_xy: tuple[float, float],
                t_s: float, tau_s: float) -> str:
    """"front" when ball 2 at t_s is in the paper's half-space
    (x_b - x_b0)(x_b - x) + (y_b - y_b0)(y_b - y) > 0 (deflected towards ball 1) and,
    ours, at t_s + tau lies between ball 1 and the target on the strike line; else "behind"."""
    x, y = position_at(other, t_s)
    xb, yb, xb0, yb0 = other.rest_x_m, other.rest_y_m, bat.rest_x_m, bat.rest_y_m
    half_space = (xb - xb0) * (xb - x) + (yb - yb0) * (yb - y) > 0.0
    x1, y1 = position_at(bat, t_s)
    x2, y2 = position_at(other, t_s + tau_s)
    cx, cy = target_xy[0] - x1, target_xy[1] - y1
    bx, by = x2 - x1, y2 - y1
    between = bx * cx + by * cy > 0.0 and math.hypot(bx, by) < math.hypot(cx, cy)
    return "front" if half_space and between else "behind"


def combo_roots(bat: MotionModel, other: MotionModel, target_xy: tuple[float, float],
                t_lo: float, t_hi: float, tau_table: TauTable,
                config: StrikeTimeConfig) -> Iterator[Root]:
    """Roots of (5.2) in [t_lo, t_hi], lazily in time order, with tau and group.

    (5.2): [x_b - x_c + dx(t + tau)] / [y_b - y_c + dy(t + tau)]
         = [x_b0 - x_c + dx0(t)] / [y_b0 - y_c + dy0(t)]:
    target, ball 1 at t and ball 2 at t + tau collinear. Solved cross-multiplied on a grid
    by Brent's method, at tau = 0, then tau from the table by d(t_s), re-solved (as for 5.1);
    kept where |sin(angle)| < ``max_sine_residual``. Group: :func:`combo_group`.
    """
    def for_tau(tau: float) -> tuple[GridFn, ScalarFn]:
        return (_combo_grid(bat, other, target_xy, tau),
                lambda t: combo_residual(bat, other, target_xy, t, tau))

    yield from _tau_roots(
        for_tau, bat, other, t_lo, t_hi, tau_table, config,
        lambda t_s, tau: combo_sine(bat, other, target_xy, t_s, tau) <= config.max_sine_residual,
        lambda t_s, tau: combo_group(bat, other, target_xy, t_s, tau))
