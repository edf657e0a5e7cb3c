"""Aiming one root: a typed Candidate (racket on ball 1's surface) or a typed Refusal."""

from __future__ import annotations

import dataclasses

import numpy as np
from planning.plan_helpers import target_case

from swingstrike.planning.aiming import aim
from swingstrike.planning.config import PlannerConfig
from swingstrike.planning.geometry import StandGeometry
from swingstrike.planning.plan import Candidate
from swingstrike.planning.strike_time import Root, StrikeTimeConfig
from swingstrike.planning.target_roots import target_roots
from swingstrike.refusal import Refusal, RefusalReason

CFG = PlannerConfig()


def _root(stand: StandGeometry) -> Root:
    tgt = stand.targets_m["target"]
    return next(iter(target_roots(target_case()[0], (tgt[0], tgt[1]), 0.0, 8.0,
                                  StrikeTimeConfig())))


def test_an_aimed_root_is_a_candidate_with_the_racket_on_ball_1() -> None:
    stand = StandGeometry.default()
    root = _root(stand)
    cand = aim(root, "target", target_case()[0], None, stand, CFG)
    assert isinstance(cand, Candidate) and cand.root is root
    assert np.isclose(np.linalg.norm(cand.normal), 1.0) and cand.speed_m_s > 0.0
    radius = stand.balls[0].radius_m
    assert np.allclose(cand.contact_m, cand.centre1_m - radius * cand.normal)
    assert np.allclose(cand.p1_m - cand.p0_m, 2.0 * CFG.half_stroke_m * cand.normal)
    assert np.all(np.isnan(cand.ball2_m))                   # "target": no ball 2


def test_a_target_at_ball_1s_rest_position_is_refused() -> None:
    stand = StandGeometry.default()
    root = _root(stand)
    m1 = target_case()[0]
    here = dataclasses.replace(stand, targets_m={"target": (m1.rest_x_m, m1.rest_y_m, 0.2)})
    out = aim(root, "target", m1, None, here, CFG)
    assert isinstance(out, Refusal) and out.reason is RefusalReason.NO_TARGET
