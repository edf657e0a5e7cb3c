"""Operation 3's strike times: the roots of (5.2), target and both balls on one line."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from swingstrike.estimation.model import MotionModel, position_at, positions
from swingstrike.planning.strike_time import (
    GridFn,
    Root,
    ScalarFn,
    StrikeTimeConfig,
    TauTable,
    tau_roots,
)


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

    yield from tau_roots(
        for_tau, bat, other, t_lo, t_hi, tau_table, config,
        lambda t_s, tau: combo_sine(bat, other, target_xy, t_s, tau) <= config.max_sine_residual,
        lambda t_s, tau: combo_group(bat, other, target_xy, t_s, tau))
