"""Operation 1's strike times: ball 1 on the line through its rest position and the target."""

from __future__ import annotations

import math

import numpy as np

from swingstrike.estimation.model import MotionModel, deflection_at, positions
from swingstrike.planning.strike_time import (
    Root,
    StrikeTimeConfig,
    equivalent_coefficients,
    nearest_root,
)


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
            r = nearest_root(f_grid, f, t_k, half, min(config.grid_dt_s, half / 8.0),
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
