"""Outcome prediction: the balls' motion after the planned impact, and how far they miss."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from swingstrike.estimation.model import MotionModel, positions, state_at
from swingstrike.planning.geometry import (
    BallGeometry,
    ImpactConfig,
    StandGeometry,
    Vec,
    ball_after_ball,
    ball_after_racket,
    ball_velocity,
    bisector_plane,
    string_axis,
)
from swingstrike.planning.plan import Candidate, ExpectedErrors
from swingstrike.planning.strike_time import Root


def post_impact_model(m: MotionModel, t_s: float, dx: float, dy: float, vx: float,
                      vy: float) -> MotionModel:
    """The model of the same kind and constants for the motion starting at t_s with
    deflection (dx, dy) and velocity (vx, vy): linear c1 = dx, c2 = (vx + alpha dx) / w
    (likewise c3, c4); nonlinear (dx, dy, vx, vy). Evaluated with the estimation API."""
    if m.kind == "linear":
        a, w = m.alpha_per_s, m.omega_rad_s
        params = np.array([dx, (vx + a * dx) / w, dy, (vy + a * dy) / w])
    else:
        params = np.array([dx, dy, vx, vy])
    return dataclasses.replace(m, epoch_s=t_s, params=params, covariance=np.zeros((4, 4)),
                               residual_rms_m=0.0, n_measurements=0, first_time_s=t_s,
                               last_time_s=t_s)


def ball2_after_collision(post1: MotionModel, m2: MotionModel, t_contact: float, q1: Vec,
                          q2: Vec, stand: StandGeometry, restitution: float) -> MotionModel:
    """Ball 2's motion model after ball 1 (moving as ``post1``) touches it at t_contact with
    centres q1, q2 (3-D): the frictionless equal-mass collision along the line of centres
    (:func:`ball_after_ball`, 3-D velocities on the spheres), then the horizontal velocity
    as the new initial condition (the string takes the vertical impulse)."""
    g1, g2 = stand.balls
    line = (q2 - q1) / float(np.linalg.norm(q2 - q1))
    s1 = state_at(post1, t_contact)
    s2 = state_at(m2, t_contact)
    d1 = (float(q1[0] - post1.rest_x_m), float(q1[1] - post1.rest_y_m))
    d2 = (float(q2[0] - m2.rest_x_m), float(q2[1] - m2.rest_y_m))
    v1 = ball_velocity(g1, d1[0], d1[1], s1[2], s1[3])
    v2 = ball_velocity(g2, d2[0], d2[1], s2[2], s2[3])
    _, v2a = ball_after_ball(v1, v2, line, restitution)
    return post_impact_model(m2, t_contact, d2[0], d2[1], float(v2a[0]), float(v2a[1]))


def ball_centres(m: MotionModel, ball: BallGeometry, ts: np.ndarray) -> np.ndarray:
    """3-D ball centres (n, 3) of model m at times ts (on the ball's sphere)."""
    pos = positions(m, ts)
    dx = pos[:, 0] - m.rest_x_m
    dy = pos[:, 1] - m.rest_y_m
    z = ball.pivot_z_m - np.sqrt(np.maximum(ball.string_length_m ** 2 - dx * dx - dy * dy, 0.0))
    return np.column_stack((pos, z))


def sampled_minimum(values: np.ndarray) -> float:
    """Minimum of a sampled smooth function, refined by the parabola through the smallest
    sample and its neighbours (sampling a fly-by every 10 ms overestimates it otherwise)."""
    i = int(np.argmin(values))
    v = float(values[i])
    if 0 < i < values.size - 1:
        a, c = float(values[i - 1]), float(values[i + 1])
        den = a - 2.0 * v + c
        if den > 0.0:
            v = v - (c - a) ** 2 / (8.0 * den)
    return v


def first_crossing(ts: np.ndarray, gap: np.ndarray) -> float:
    """First time the gap reaches 0 (linear interpolation), NaN if never."""
    idx = np.nonzero(gap <= 0.0)[0]
    if idx.size == 0:
        return math.nan
    i = int(idx[0])
    if i == 0:
        return float(ts[0])
    g0, g1 = float(gap[i - 1]), float(gap[i])
    return float(ts[i - 1] + (ts[i] - ts[i - 1]) * g0 / (g0 - g1))


@dataclass(frozen=True, eq=False)
class Misses:
    """Ball 1's closest approaches to its object after the strike
    (:meth:`OutcomePredictor.misses`): ``misses_m`` with the nominal impact coefficients
    first, then the four corners of the scatter (m, <= 0 = contact); ``gap_m``: the nominal
    gap sampled at ``ts_s`` (s); ``posts``: ball 1's post-impact models, nominal first."""

    misses_m: list[float]
    gap_m: np.ndarray
    ts_s: np.ndarray
    posts: list[MotionModel]


class OutcomePredictor:
    """What the planned strike does to the balls, with the stand's geometry and the
    nominal impact law (the planner's own consistency check, :class:`ExpectedErrors`)."""

    def __init__(self, stand: StandGeometry, impact: ImpactConfig) -> None:
        self.stand = stand
        self.impact = impact

    def expected_errors(self, operation: str, root: Root, cand: Candidate, m1: MotionModel,
                        m2: MotionModel | None, sigma1: float, sigma2: float,
                        clearance: float, misses: Misses | None = None) -> ExpectedErrors:
        """Predict what happens after the impact (see :class:`ExpectedErrors`).

        Ball 1 leaves with the nominal impact law's velocity and, for the spread, with the
        racket restitution and friction at the four corners (1 -+ scatter) x nominal
        (normal and racket speed unchanged);
        its motion after the impact is the post-impact model of the same kind
        (:func:`post_impact_model`), sampled every ~10 ms with the closest approach refined
        by a parabola through the three samples around it. ``misses``: :meth:`misses`'
        result when the caller has it already."""
        if misses is None:
            misses = self.misses(operation, root, cand, m1, m2)
        spread, gap0, ts, posts = misses.misses_m, misses.gap_m, misses.ts_s, misses.posts
        t_contact = first_crossing(ts, gap0)
        if operation == "target":
            return ExpectedErrors(sigma1, sigma2, spread[0], max(spread), t_contact, math.nan,
                                  spread[0], clearance)
        assert m2 is not None
        g1, g2 = self.stand.balls
        plane_d = target_miss = math.nan
        if math.isfinite(t_contact):
            post = posts[0]
            tc = np.array([t_contact])
            q1 = ball_centres(post, g1, tc)[0]
            q2 = ball_centres(m2, g2, tc)[0]
            mid = 0.5 * (q1 + q2)
            (mx, my), cpl = bisector_plane((post.rest_x_m, post.rest_y_m),
                                           (m2.rest_x_m, m2.rest_y_m))
            plane_d = abs(mx * float(mid[0]) + my * float(mid[1]) - cpl)
            if operation == "combo":
                target_miss = self.ball2_target_miss(post, m2, t_contact, q1, q2,
                                                     math.pi / m1.omega_rad_s)
        return ExpectedErrors(sigma1, sigma2, spread[0], max(spread), t_contact, plane_d,
                              target_miss, clearance)

    def misses(self, operation: str, root: Root, cand: Candidate, m1: MotionModel,
               m2: MotionModel | None) -> Misses:
        """Ball 1's closest approach to its object ("target": the target's surface, else ball
        2's) after the strike, with the nominal impact coefficients first and then the four
        corners of the racket's restitution and friction at (1 -+ scatter) x nominal (normal
        and racket speed as planned)."""
        impact = self.impact
        g1, g2 = self.stand.balls
        t_s = root.t_s
        d1 = (float(cand.centre1_m[0] - m1.rest_x_m), float(cand.centre1_m[1] - m1.rest_y_m))
        axis = string_axis(g1, *d1)
        e0, mu0, sc = (impact.racket_restitution, impact.racket_friction,
                       impact.racket_scatter)
        corners = [(e0, mu0)] + [(min(1.0, e0 * (1.0 + se * sc)), mu0 * (1.0 + sm * sc))
                                 for se in (-1.0, 1.0) for sm in (-1.0, 1.0)]
        posts = []
        for e, mu in corners:
            v_after = ball_after_racket(cand.v_before_m_s, cand.normal, axis, cand.speed_m_s,
                                        e, mu, impact.spin_inertia_factor)
            posts.append(post_impact_model(m1, t_s, d1[0], d1[1], float(v_after[0]),
                                           float(v_after[1])))
        misses: list[float] = []
        gap0 = np.zeros(0)
        if operation == "target":
            c = self.stand.targets_m["target"]
            ts = np.linspace(t_s, t_s + math.pi / m1.omega_rad_s, 151)
            reach = self.stand.target_radius_m + g1.radius_m
            for k, post in enumerate(posts):
                pos = positions(post, ts)
                gap = np.hypot(pos[:, 0] - c[0], pos[:, 1] - c[1]) - reach
                misses.append(sampled_minimum(gap))
                if k == 0:
                    gap0 = gap
            return Misses(misses, gap0, ts, posts)
        assert m2 is not None
        ts = np.linspace(t_s, root.t_collision_s + 0.3, 101)
        p2 = ball_centres(m2, g2, ts)
        reach = g1.radius_m + g2.radius_m
        for k, post in enumerate(posts):
            gap = np.linalg.norm(p2 - ball_centres(post, g1, ts), axis=1) - reach
            misses.append(sampled_minimum(gap))
            if k == 0:
                gap0 = gap
        return Misses(misses, gap0, ts, posts)

    def combo_target_miss(self, m1: MotionModel, m2: MotionModel, misses: Misses) -> float:
        """Ball 2's closest approach to the target surface (m) after the nominal strike
        (:meth:`misses`' result); +inf when ball 1 does not reach ball 2."""
        t_contact = first_crossing(misses.ts_s, misses.gap_m)
        if not math.isfinite(t_contact):
            return math.inf
        g1, g2 = self.stand.balls
        tc = np.array([t_contact])
        q1 = ball_centres(misses.posts[0], g1, tc)[0]
        q2 = ball_centres(m2, g2, tc)[0]
        return self.ball2_target_miss(misses.posts[0], m2, t_contact, q1, q2,
                                      math.pi / m1.omega_rad_s)

    def ball2_target_miss(self, post: MotionModel, m2: MotionModel, t_contact: float,
                          q1: Vec, q2: Vec, half: float) -> float:
        """Ball 2's closest approach to the target surface after ball 1 hits it at
        t_contact (sampled over ``half`` s, half a swing)."""
        post2 = ball2_after_collision(post, m2, t_contact, q1, q2, self.stand,
                                      self.impact.ball_restitution)
        c = self.stand.targets_m["combo"]
        ts2 = np.linspace(t_contact, t_contact + half, 151)
        pos2 = positions(post2, ts2)
        dist = np.hypot(pos2[:, 0] - c[0], pos2[:, 1] - c[1]) - (
            self.stand.target_radius_m + self.stand.balls[1].radius_m)
        return sampled_minimum(dist)
