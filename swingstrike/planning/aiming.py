"""Aiming one root (paper section 5): where ball 1 must go, and the racket normal and speed."""

from __future__ import annotations

import math

import numpy as np

from swingstrike.estimation.model import MotionModel, positions, state_at
from swingstrike.planning.config import PlannerConfig
from swingstrike.planning.geometry import (
    BallGeometry,
    ImpactConfig,
    StandGeometry,
    Vec,
    aim_racket,
    ball_centre,
    ball_velocity,
    contact_point,
    required_velocity,
    stroke_points,
    target_ball_speed,
    unit_xy,
)
from swingstrike.planning.outcome import post_impact_model
from swingstrike.planning.plan import Candidate, nan3
from swingstrike.planning.roots import bracketed_root
from swingstrike.planning.strike_time import Root
from swingstrike.refusal import Refusal, RefusalReason


def aim(root: Root, operation: str, m1: MotionModel, m2: MotionModel | None,
        stand: StandGeometry, cfg: PlannerConfig) -> Candidate | Refusal:
    """Impact point, strike direction, wanted velocity of ball 1, racket normal and speed
    for one root of ``operation`` (paper section 5; ``cfg.normal_mode`` "compensate" adds
    our corrections), or why the root cannot be aimed."""
    b1, b2 = stand.balls
    t_s = root.t_s
    dx, dy, vx, vy = state_at(m1, t_s)
    rest1 = (m1.rest_x_m, m1.rest_y_m)
    centre1 = ball_centre(b1, rest1, dx, dy)
    if not np.all(np.isfinite(centre1)):
        return Refusal(RefusalReason.ABSURD_MODEL, "ball 1 off its sphere at t_s")
    v_before = ball_velocity(b1, dx, dy, vx, vy)
    ball2 = nan3()
    if operation == "target":
        c = stand.targets_m["target"]
        u = unit_xy(c[0] - rest1[0], c[1] - rest1[1])
        if u is None:
            return Refusal(RefusalReason.NO_TARGET, "the target is at ball 1's rest position")
        s0 = dx * u[0] + dy * u[1]
        s_hit = math.hypot(c[0] - rest1[0], c[1] - rest1[1]) - (
            stand.target_radius_m + b1.radius_m)
        lam = target_ball_speed(s0, s_hit, m1.omega_rad_s, cfg.target_arrival_speed_m_s)
        want = (lam * u[0], lam * u[1])
        direction = u
        arrive = None
    else:
        assert m2 is not None
        t_c = root.t_collision_s
        tau = t_c - t_s
        d2x, d2y, _, _ = state_at(m2, t_c)
        ball2 = ball_centre(b2, (m2.rest_x_m, m2.rest_y_m), d2x, d2y)
        if operation == "ball":
            aim_dir = unit_xy(ball2[0] - centre1[0], ball2[1] - centre1[1])
            direction = aim_dir  # type: ignore[assignment]
        else:
            c = stand.targets_m["combo"]
            aim_dir = unit_xy(c[0] - ball2[0], c[1] - ball2[1])
            direction = unit_xy(c[0] - centre1[0], c[1] - centre1[1])  # type: ignore
            if cfg.normal_mode == "compensate" and aim_dir is not None:
                aim_dir = combo_line_of_centres(stand, cfg.impact, m1, m2, t_s, t_c,
                                                (dx, dy), ball2, aim_dir)
        if aim_dir is None or direction is None:
            return Refusal(RefusalReason.NO_ROOT, "degenerate geometry at the root")
        if tau <= 0.0:
            return Refusal(RefusalReason.NO_ROOT, "the balls touch at t_s (tau = 0)")
        offset = contact_offset(stand, rest1, ball2, aim_dir)
        if offset is None:
            return Refusal(RefusalReason.HEIGHTS, "ball 1 would pass over or under ball 2 "
                                                  "(their heights differ by more than 2 R "
                                                  "there)")
        arrive = (ball2[0] - offset[0] * aim_dir[0] - rest1[0],
                  ball2[1] - offset[0] * aim_dir[1] - rest1[1])
        w = required_velocity((dx, dy), arrive, tau, m1.alpha_per_s, m1.omega_rad_s)
        if w is None:
            return Refusal(RefusalReason.NO_ROOT, f"flight of {tau:.3f} s: no aim")
        want = w
    lo, hi = cfg.ball_speed_range_m_s
    want_speed = math.hypot(*want)
    if operation != "target" and not lo <= want_speed <= hi:
        return Refusal(RefusalReason.TOO_FAST, f"ball 1 would need {want_speed:.3f} m/s "
                                               f"after the strike (allowed {lo}..{hi} m/s)")
    line = direction if cfg.normal_mode == "line" else None
    aimed = aim_racket(v_before, dx, dy, b1, want, cfg.impact, line_xy=line)
    if aimed is None:
        return Refusal(RefusalReason.TOO_FAST,
                       "no racket speed > 0 gives the wanted ball velocity")
    normal, speed, v_after = aimed
    if line is None and arrive is not None:
        better = correct_aim(root, m1, b1, (dx, dy), v_before, want, arrive, v_after,
                             cfg.impact)
        if better is not None:
            normal, speed, v_after = better
    contact = contact_point(centre1, normal, b1.radius_m)
    p0, p1 = stroke_points(contact, normal, cfg.half_stroke_m)
    return Candidate(root=root, aiming=cfg.normal_mode, centre1_m=centre1, ball2_m=ball2,
                     direction=direction, normal=normal, speed_m_s=speed,
                     v_before_m_s=v_before, v_after_m_s=v_after, contact_m=contact, p0_m=p0,
                     p1_m=p1)


def contact_offset(stand: StandGeometry, rest1: tuple[float, float], ball2: Vec,
                   m: tuple[float, float]) -> tuple[float, float] | None:
    """Horizontal distance s_h between the centres when ball 1 touches ball 2 coming along
    the horizontal unit m: the centres are 2R apart in 3-D and the balls hang at different
    heights (ball 1 at P2 - s_h m on its own sphere), so s_h = sqrt(4 R^2 - dz^2) with
    dz = z1 - z2, solved by fixed point; returns (s_h, dz) (m). None when |dz| > 0.95 x 2R
    (ball 1 would pass over or under ball 2, or hit its string: the paper's reason for the
    bisecting plane)."""
    b1, b2 = stand.balls
    contact = b1.radius_m + b2.radius_m
    s_h = contact
    dz = 0.0
    l1 = b1.string_length_m
    for _ in range(3):
        dx = float(ball2[0]) - s_h * m[0] - rest1[0]
        dy = float(ball2[1]) - s_h * m[1] - rest1[1]
        h2 = l1 * l1 - dx * dx - dy * dy
        if h2 <= 0.0:
            return None
        dz = b1.pivot_z_m - math.sqrt(h2) - float(ball2[2])
        if abs(dz) > 0.95 * contact:
            return None
        s_h = math.sqrt(contact * contact - dz * dz)
    return s_h, dz


def combo_line_of_centres(stand: StandGeometry, impact: ImpactConfig, m1: MotionModel,
                          m2: MotionModel, t_s: float, t_c: float, d1: tuple[float, float],
                          ball2: Vec, first: tuple[float, float]) -> tuple[float, float]:
    """Operation 3, ours: the direction m of the line of centres at the collision that
    sends ball 2 to the target, allowing for ball 2's own velocity and its pendulum.

    The paper makes m point from ball 2 to the target; ball 2 then keeps its sideways
    velocity and misses (its ~50%). Here m = (cos phi, sin phi) solves
    v2'(phi) x w2(phi) = 0: ball 1 is aimed to touch ball 2 at P2(t_c) - s_h m after
    tau = t_c - t_s (shooting, :func:`required_velocity`; s_h from
    :func:`contact_offset`), arriving at v1; ball 2 leaves with
    v2' = v2 + (1 + e)/2 ((v1 - v2) . l) l_h (l the 3-D line of centres,
    :func:`ball_after_ball`); w2 is the velocity of the same speed that takes ball 2 on
    its pendulum to the target's surface (:func:`shoot_at_speed`). phi is bracketed
    within +-0.6 rad of the paper's direction and refined by Brent's method; the paper's m
    when there is no solution.
    """
    b1, b2 = stand.balls
    c = stand.targets_m["combo"]
    rest1 = (m1.rest_x_m, m1.rest_y_m)
    rest2 = (m2.rest_x_m, m2.rest_y_m)
    tau = t_c - t_s
    e2x, e2y, v2x, v2y = state_at(m2, t_c)
    v2z = float(ball_velocity(b2, e2x, e2y, v2x, v2y)[2])
    x2, y2 = float(ball2[0]), float(ball2[1])
    k = unit_xy(c[0] - x2, c[1] - y2)
    if k is None:
        return first
    reach = stand.target_radius_m + b2.radius_m
    goal = (c[0] - reach * k[0] - rest2[0], c[1] - reach * k[1] - rest2[1])
    d2 = (x2 - rest2[0], y2 - rest2[1])
    dist = math.hypot(goal[0] - d2[0], goal[1] - d2[1])
    contact = b1.radius_m + b2.radius_m
    e_bb = impact.ball_restitution

    def mismatch(phi: float) -> float:
        m = (math.cos(phi), math.sin(phi))
        off = contact_offset(stand, rest1, ball2, m)
        if off is None:
            return math.nan
        s_h, dz = off
        arrive = (x2 - s_h * m[0] - rest1[0], y2 - s_h * m[1] - rest1[1])
        w1 = required_velocity(d1, arrive, tau, m1.alpha_per_s, m1.omega_rad_s)
        if w1 is None:
            return math.nan
        post = post_impact_model(m1, t_s, d1[0], d1[1], w1[0], w1[1])
        e1x, e1y, v1x, v1y = state_at(post, t_c)
        v1z = float(ball_velocity(b1, e1x, e1y, v1x, v1y)[2])
        # the 3-D line of centres l = (s_h m, -dz) / 2R, from ball 1 to ball 2
        cos_h = s_h / contact
        rel = ((v1x - v2x) * m[0] + (v1y - v2y) * m[1]) * cos_h - (v1z - v2z) * dz / contact
        if rel <= 0.0:
            return math.nan
        delta = 0.5 * (1.0 + e_bb) * rel * cos_h
        ax, ay = v2x + delta * m[0], v2y + delta * m[1]
        sp = math.hypot(ax, ay)
        w2 = shoot_at_speed(d2, goal, sp, dist, m2.alpha_per_s, m2.omega_rad_s)
        if w2 is None or sp == 0.0:
            return math.nan
        return (ax * w2[1] - ay * w2[0]) / (sp * math.hypot(*w2))

    phi0 = math.atan2(first[1], first[0])
    phis = phi0 + np.linspace(-0.6, 0.6, 7)
    vals = [mismatch(float(p)) for p in phis]
    best: float | None = None
    for i in range(len(phis) - 1):
        a, b = vals[i], vals[i + 1]
        if math.isfinite(a) and math.isfinite(b) and a * b <= 0.0:
            try:
                r = float(bracketed_root(mismatch, float(phis[i]), float(phis[i + 1]),
                                          xtol=1e-5))
            except ValueError:
                continue
            if best is None or abs(r - phi0) < abs(best - phi0):
                best = r
    if best is None:
        return first
    return math.cos(best), math.sin(best)


def correct_aim(root: Root, m1: MotionModel, b1: BallGeometry, d0: tuple[float, float],
                v_before: Vec, want: tuple[float, float], arrive: tuple[float, float],
                v_after: Vec, impact: ImpactConfig) -> tuple[Vec, float, Vec] | None:
    """One shooting correction on the model's own dynamics (matters for the nonlinear
    kind): the miss of ball 1's predicted arrival, divided by the linear sensitivity
    d(arrival)/d(v0) = e^{-a T} sin(w T) / w, is added to the wanted velocity; returns
    :func:`aim_racket`'s (normal, racket speed, ball velocity after), None for a linear model."""
    if m1.kind == "linear":
        return None
    tau = root.t_collision_s - root.t_s
    post = post_impact_model(m1, root.t_s, d0[0], d0[1], float(v_after[0]), float(v_after[1]))
    pos = positions(post, root.t_collision_s)[0]
    ex = arrive[0] + m1.rest_x_m - pos[0]
    ey = arrive[1] + m1.rest_y_m - pos[1]
    sens = math.exp(-m1.alpha_per_s * tau) * math.sin(m1.omega_rad_s * tau) / m1.omega_rad_s
    if abs(sens) < 1e-6:
        return None
    w2 = (want[0] + ex / sens, want[1] + ey / sens)
    return aim_racket(v_before, d0[0], d0[1], b1, w2, impact, line_xy=None)


def shoot_at_speed(d0: tuple[float, float], goal: tuple[float, float], speed: float,
                   distance: float, alpha: float, omega: float) -> tuple[float, float] | None:
    """The velocity of magnitude ~``speed`` that takes a pendulum from deflection d0 to
    ``goal`` (:func:`required_velocity` for the flight time T with |v(T)| = speed, found by
    bisection on T in (0.2 d / v, 0.9 pi / w); |v| falls as T grows). None if no T fits."""
    lo, hi = 0.2 * distance / max(speed, 1e-3), 0.9 * math.pi / omega
    if not lo < hi:
        return None
    w_lo = required_velocity(d0, goal, lo, alpha, omega)
    w_hi = required_velocity(d0, goal, hi, alpha, omega)
    if w_lo is None or w_hi is None:
        return None
    if math.hypot(*w_hi) > speed:
        return w_hi                 # too slow for any flight: the slowest aim
    if math.hypot(*w_lo) < speed:
        return w_lo
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        w = required_velocity(d0, goal, mid, alpha, omega)
        if w is None:
            return None
        if math.hypot(*w) > speed:
            lo = mid
        else:
            hi = mid
    return required_velocity(d0, goal, 0.5 * (lo + hi), alpha, omega)
