"""Operation 2's strike times: the roots of (5.1), and the bisecting-plane aiming's."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from swingstrike.estimation.model import (
    MotionModel,
    deflection_at,
    evaluate,
    position_at,
    positions,
    state_at,
)
from swingstrike.planning.strike_time import (
    GridFn,
    Root,
    ScalarFn,
    StrikeTimeConfig,
    TauTable,
    bracket_roots,
    distance_at,
    tau_roots,
)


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
    procedure (swingstrike.planning.strike_time.with_tau). Group: :func:`velocity_group`.
    """
    def for_tau(tau: float) -> tuple[GridFn, ScalarFn]:
        return _ball_grid(bat, other, tau), lambda t: ball_residual(bat, other, t, tau)

    def accept(t_s: float, tau: float) -> bool:
        sine, nd = ball_sine(bat, other, t_s, tau)
        return nd >= config.min_deflection_m and sine <= config.max_sine_residual

    yield from tau_roots(for_tau, bat, other, t_lo, t_hi, tau_table, config, accept,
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
