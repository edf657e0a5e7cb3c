"""Racket clearance: how close the balls come to the plate before and around the strike."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swingstrike.arm.puma560 import Puma560
from swingstrike.estimation.model import MotionModel
from swingstrike.planning.geometry import BallGeometry, Vec
from swingstrike.planning.outcome import ball_centres
from swingstrike.planning.plan import Candidate
from swingstrike.planning.timing import RunUp


def plate_gap(balls: np.ndarray, p0: Vec, n: Vec, s: np.ndarray, plate_radius_m: float) -> float:
    """Smallest distance (m) of the points ``balls`` (k, 3) from the plate disc of radius
    ``plate_radius_m`` centred at P0 + s_k n with normal n."""
    rel = balls - (p0[None, :] + s[:, None] * n[None, :])
    along = rel @ n
    radial = np.linalg.norm(rel - along[:, None] * n[None, :], axis=1)
    out = np.maximum(radial - plate_radius_m, 0.0)
    return float(np.min(np.hypot(out, along)))


class PlateClearance:
    """Gaps between the balls and the plate, taken as a disc of the plate's half diagonal:
    of the strike (:meth:`strike_gap_m`) and of the move to P0 (:meth:`approach_gap_m`).
    ``hold_s``: the hold at P0 before the run-up; ``half_stroke_m``: |P0P1| / 2."""

    def __init__(self, arm: Puma560, balls: Sequence[BallGeometry], hold_s: float,
                 half_stroke_m: float) -> None:
        self.arm = arm
        self.balls = balls
        self.hold_s = hold_s
        self.half_stroke_m = half_stroke_m
        self.plate_radius_m = float(math.hypot(*arm.config.racket.plate_half_size_m))

    def strike_gap_m(self, m1: MotionModel, m2: MotionModel | None, cand: Candidate,
                     t_s: float, t_collision_s: float, run: RunUp) -> float:
        """Smallest gap (m) between a ball and the plate: ball 1 while the plate holds at
        P0 and runs up (until 30 ms before the impact, where the gap closes by design), and
        ball 2 ("ball", "combo") while the plate runs on to P1 after the impact (taken as a
        uniform deceleration from V to rest over the half stroke, T = 2 L / V) until the
        expected collision."""
        b1, b2 = self.balls
        n = cand.normal
        t_start = t_s - run.tau3_s
        t0 = t_start - self.hold_s
        t1 = t_s - 0.03
        gap = math.inf
        if t1 > t0:
            ts = np.linspace(t0, t1, 24)
            s = np.array([run.s_at(t - t_start) for t in ts])
            gap = plate_gap(ball_centres(m1, b1, ts), cand.p0_m, n, s,
                            self.plate_radius_m) - b1.radius_m
        if m2 is not None and t_collision_s > t_s:
            ln = self.half_stroke_m
            v = cand.speed_m_s
            ts = np.linspace(t_s, t_collision_s + 0.05, 16)
            dt = np.minimum(ts - t_s, 2.0 * ln / v)
            s = ln + v * dt - v * v * dt * dt / (4.0 * ln)
            gap2 = plate_gap(ball_centres(m2, b2, ts), cand.p0_m, n, s,
                             self.plate_radius_m) - b2.radius_m
            gap = min(gap, gap2)
        return gap

    def approach_gap_m(self, m1: MotionModel, m2: MotionModel | None, q_now: np.ndarray,
                       q_p0: np.ndarray, t_depart: float, t_arrive: float) -> float:
        """Smallest gap (m) between a ball and the plate on the way from the current pose to
        P0: the joint move is taken as the straight joint-space path with a smooth
        (3 s^2 - 2 s^3) time law over [t_depart, t_arrive], which is what a synchronised
        jerk-limited move from rest to rest nearly is."""
        gap = math.inf
        if not t_arrive > t_depart:
            return gap
        k = np.linspace(0.0, 1.0, 13)
        ts = t_depart + k * (t_arrive - t_depart)
        u = 3.0 * k * k - 2.0 * k ** 3
        half_diag = self.plate_radius_m
        for model, ball in ((m1, self.balls[0]), (m2, self.balls[1])):
            if model is None:
                continue
            centres = ball_centres(model, ball, ts)
            for j in range(len(ts)):
                pose = self.arm.fk(q_now + u[j] * (q_p0 - q_now))
                rel = centres[j] - pose.position_m
                along = float(rel @ pose.normal)
                radial = float(np.linalg.norm(rel - along * pose.normal))
                d = math.hypot(abs(along), max(0.0, radial - half_diag))
                gap = min(gap, d - ball.radius_m)
        return gap
