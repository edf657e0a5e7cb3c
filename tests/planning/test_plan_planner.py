"""The strike planner: earliest feasible root, a self-consistent plan, refusals, re-planning."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from planning.plan_helpers import (
    REST1,
    TARGET,
    arm,
    ball_case,
    combo_case,
    linear,
    planner,
    q_ready,
    target_case,
)

from swingstrike.arm.joint_motion import JointState
from swingstrike.arm.strike_trajectory import StrikeMotion, plan_strike_motion
from swingstrike.estimation.model import MotionModel, position_at
from swingstrike.tools.bench.planning import orbit_model
from swingstrike.planning.geometry import (
    BallGeometry,
    StandGeometry,
    bisector_plane,
    tangent_residual,
)
from swingstrike.planning.config import PlannerConfig
from swingstrike.planning.outcome import Misses
from swingstrike.planning.plan import Plan
from swingstrike.planning.planner import StrikePlanner
from swingstrike.planning.ball_roots import plane_distance
from swingstrike.planning.strike_time import StrikeTimeConfig, distance_at
from swingstrike.planning.target_roots import target_roots
from swingstrike.refusal import Refusal

OPS = ("target", "ball", "combo")
CASES = {"target": target_case, "ball": ball_case, "combo": combo_case}


def _plan(op: str, t_now: float = 0.0, **cfg: object) -> Plan:
    p = planner(**cfg).plan(CASES[op](), op, t_now, q_ready())
    assert isinstance(p, Plan), p
    return p


def test_target_takes_the_earliest_feasible_root_of_the_near_group() -> None:
    models = target_case()
    p = _plan("target")
    assert p.root_group == "near" and p.root_kind == "line"
    roots = target_roots(models[0], TARGET, 0.0, 8.0, StrikeTimeConfig())
    near = [r.t_s for r in roots if r.group == "near"]
    assert min(abs(t - p.t_s) for t in near) < 1e-12        # it is a root of the near group
    dx, dy = p.impact_point_m[0] - REST1[0], p.impact_point_m[1] - REST1[1]
    assert dy < 0.0                                          # on the arm's side of the rest
    # no earlier root is feasible: a planner that may only look before it refuses
    early = planner(horizon_s=p.t_s - 1e-3).plan(models, "target", 0.0, q_ready())
    assert isinstance(early, Refusal)
    # once this root is too late, the next root of the near group (2 pi / w later) is taken
    later = planner().plan(models, "target", p.commit_time_s + 0.05, q_ready())
    assert isinstance(later, Plan)
    assert later.t_s == pytest.approx(p.t_s + 2.0 * math.pi / models[0].omega_rad_s, abs=1e-9)


@pytest.mark.parametrize("op", OPS)
@pytest.mark.parametrize("mode", ["line", "compensate"])
def test_plan_is_self_consistent(op: str, mode: str) -> None:
    p = _plan(op, normal_mode=mode)
    a = arm()
    ball = StandGeometry.default().balls[0]
    n = p.normal
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
    dx, dy = p.impact_point_m[0] - REST1[0], p.impact_point_m[1] - REST1[1]
    assert abs(tangent_residual(n, dx, dy, ball.string_length_m)) < 1e-12
    np.testing.assert_allclose(p.impact_point_m - p.contact_point_m, ball.radius_m * n,
                               atol=1e-12)
    for end, sign in ((p.p0_m, -1.0), (p.p1_m, 1.0)):
        np.testing.assert_allclose(end - p.contact_point_m, sign * 0.20 * n, atol=1e-12)
    if mode == "line":                    # the paper: the normal along the strike line
        h = n[:2] / np.linalg.norm(n[:2])
        np.testing.assert_allclose(h, p.strike_direction[:2], atol=1e-12)
    # the configurations put the racket there, inside the limits
    for q, point in ((p.q_p0, p.p0_m), (p.q_impact, p.contact_point_m), (p.q_p1, p.p1_m)):
        pose = a.fk(q)
        np.testing.assert_allclose(pose.position_m, point, atol=1e-5)
        np.testing.assert_allclose(pose.normal, n, atol=1e-5)
        assert a.within_limits(q)
    np.testing.assert_allclose(a.base_to_stand_point(p.contact_point_base_m),
                               p.contact_point_m, atol=1e-12)
    np.testing.assert_allclose(a.base_to_stand_vector(p.normal_base), n, atol=1e-12)
    # the time budget
    cfg = PlannerConfig()
    lead, hold = cfg.trajectory.command_lead_s, cfg.trajectory.min_hold_s
    assert p.tau1_s == pytest.approx(lead + p.approach_s + hold + p.tau3_s)
    assert p.slack_s == pytest.approx(p.t_s - 0.0 - p.tau1_s - cfg.margin_s)
    assert p.slack_s > 0.0
    assert p.commit_time_s == pytest.approx(p.t_s - p.tau1_s - cfg.margin_s)
    assert 0.0 < p.racket_speed_m_s <= cfg.racket_speed_max_m_s
    assert p.errors.sigma_ball1_m < cfg.max_sigma_m
    if mode == "compensate":                          # (the paper's aiming can miss: below)
        assert p.errors.miss_m <= 0.0                 # ball 1 is predicted to reach its object
    assert [r.ball for r in p.models] == ([0] if op == "target" else [0, 1])
    if op != "target":
        assert 0.0 < p.tau_s <= 0.7          # a bat ball of ~0.8 m/s (PlannerConfig.tau_table)
        assert p.t_collision_s == pytest.approx(p.t_s + p.tau_s)


def test_the_sequencer_accepts_the_plan() -> None:
    p = _plan("target")
    motion = plan_strike_motion(arm(), PlannerConfig().trajectory, t_now_s=0.0,
                                start=JointState.at_rest(0.0, q_ready()), q_p0=p.q_p0,
                                q_impact=p.q_impact, q_p1=p.q_p1, t_strike_s=p.t_s,
                                speed_m_s=p.racket_speed_m_s)
    assert isinstance(motion, StrikeMotion), motion
    # the planner's tau1 estimate agrees with the sequencer's within the margin
    assert abs(p.tau1_s - (motion.tau1_s + motion.command_lead_s)) < PlannerConfig().margin_s


def test_bisecting_plane_aiming_puts_the_collision_in_the_plane() -> None:
    models = ball_case()
    p = _plan("ball")
    assert p.root_kind == "plane"
    plane = bisector_plane(REST1, (models[1].rest_x_m, models[1].rest_y_m))
    r = StandGeometry.default().balls[1].radius_m
    assert plane_distance(models[1], plane, p.t_collision_s) == pytest.approx(r, abs=1e-6)
    assert p.errors.miss_m < 0.0 and abs(p.errors.contact_time_s - p.t_collision_s) < 0.02
    assert p.errors.plane_distance_m < 0.01          # the contact point is near the plane
    line = _plan("ball", ball_aiming="line")          # (5.1) alone does not aim at the plane
    assert line.root_kind == "line"


def test_compensating_the_sideways_velocity_hits_where_the_paper_misses() -> None:
    # a round orbit: on the line through the rest point the velocity is all sideways
    models = [orbit_model(0, REST1, 0.15, 0.15, 0.0, 0.3), orbit_model(1, (0.25, 0.0), 0.1,
                                                                       0.0, 0.0, 0.0)]
    comp = planner(normal_mode="compensate").plan(models, "target", 0.0, q_ready())
    paper = planner(normal_mode="line").plan(models, "target", 0.0, q_ready())
    assert isinstance(comp, Plan) and isinstance(paper, Plan)
    assert comp.errors.miss_m < 0.0
    assert paper.errors.miss_m > 0.01
    vh = comp.ball_velocity_after_m_s[:2]
    u = comp.strike_direction[:2]
    assert abs(vh[0] * u[1] - vh[1] * u[0]) < 0.01 * np.linalg.norm(vh)   # along the line


def test_garbage_containers_are_refused() -> None:
    pl = planner()
    m = target_case()[0]
    for models in (m, 3.0, "models", {"a": 1}):
        out = pl.plan(models, "target", 0.0, q_ready())   # type: ignore[arg-type]
        assert isinstance(out, Refusal)
    assert isinstance(pl.plan([m], "target", 0.0, "q"), Refusal)   # type: ignore[arg-type]
    assert isinstance(pl.plan([m], None, 0.0, q_ready()), Refusal)   # type: ignore[arg-type]


def test_refusals() -> None:
    pl = planner()
    models = target_case()
    q = q_ready()
    bad = dataclasses.replace(models[0], params=np.array([0.1, math.nan, 0.0, 0.0]))
    assert pl.plan([bad], "target", 0.0, q).reason == "NaN in model"
    inf_cov = dataclasses.replace(models[0], covariance=np.full((4, 4), math.inf))
    assert pl.plan([inf_cov], "target", 0.0, q).reason == "NaN in model"
    assert pl.plan([None], "target", 0.0, q).reason == "no model"
    assert pl.plan([], "target", 0.0, q).reason == "no model"
    assert pl.plan(models[:1], "ball", 0.0, q).reason == "no model"
    assert pl.plan(models, "dance", 0.0, q).reason == "unknown operation"
    assert pl.plan(models, "target", math.nan, q).reason == "invalid input"
    assert pl.plan(models, "target", 0.0, np.full(6, math.nan)).reason == "invalid input"
    assert pl.plan(models, "target", 0.0, np.zeros(5)).reason == "invalid input"
    assert pl.plan(models, "target", 0.0, np.full(6, 10.0)).reason == "invalid input"
    huge = dataclasses.replace(models[0], params=np.array([3.0, 0.0, 0.0, 0.0]))
    assert pl.plan([huge], "target", 0.0, q).reason == "model out of range"
    moved = dataclasses.replace(models[0], rest_x_m=3.0)
    assert pl.plan([moved], "target", 0.0, q).reason == "model out of range"
    same = [models[0], dataclasses.replace(models[1], ball=0)]
    assert pl.plan(same, "ball", 0.0, q).reason == "invalid input"
    vague = dataclasses.replace(models[0], covariance=np.eye(4) * 0.05 ** 2)
    r = pl.plan([vague], "target", 0.0, q)
    assert isinstance(r, Refusal) and r.reason == "model too uncertain"


def test_too_late_and_unreachable() -> None:
    models = target_case()
    p = _plan("target")
    t_now = p.commit_time_s + 0.05
    late = planner(horizon_s=p.t_s - t_now + 0.5).plan(models, "target", t_now, q_ready())
    assert isinstance(late, Refusal) and late.reason == "too late"
    assert late.candidates and abs(late.candidates[0][0] - p.t_s) < 1e-6
    # a stand whose balls hang 2 m from the arm
    far = StandGeometry(balls=(BallGeometry((1.5, 1.5, 0.2), 2.2, 0.0335),
                               BallGeometry((2.0, 1.5, 0.2), 2.2, 0.0335)),
                        targets_m={"target": (1.5, 1.95, 0.2)})
    far_models = [orbit_model(0, (1.5, 1.5), 0.15, 0.08, 0.3, 0.5)]
    r = StrikePlanner(PlannerConfig(), arm(), far).plan(far_models, "target", 0.0, q_ready())
    assert isinstance(r, Refusal) and r.reason == "unreachable"


def test_no_root_within_horizon() -> None:
    # ball 1 hanging still: no root of the line condition (A = B = 0, no turning point)
    still = [linear(0, REST1, (0.0, 0.0, 0.0, 0.0))]
    r = planner().plan(still, "target", 0.0, q_ready())
    assert isinstance(r, Refusal)
    assert r.reason in ("no feasible root within horizon", "racket in the ball's path",
                        "too late", "unreachable")


def test_replanning_keeps_the_plan_id_and_commits() -> None:
    pl = planner()
    models = target_case()
    q = q_ready()
    p1 = pl.plan(models, "target", 0.0, q)
    assert isinstance(p1, Plan)
    rng = np.random.default_rng(3)
    for k in range(1, 4):
        jittered = [dataclasses.replace(m, params=m.params + rng.normal(0.0, 5e-4, 4))
                    for m in models]
        pk = pl.plan(jittered, "target", 0.04 * k, q)
        assert isinstance(pk, Plan)
        assert pk.plan_id == p1.plan_id and abs(pk.t_s - p1.t_s) < 0.05
    last = pk
    # after the commit time the plan does not change, whatever the estimate says
    other = [orbit_model(0, REST1, 0.2, 0.1, 1.0, 2.0)]
    t_c = pl.commit_time_s(last)
    assert pl.plan(other, "target", t_c + 1e-3, q) is last
    # after the strike it is forgotten: a new root, a new id
    after = pl.plan(models, "target", last.t_s + 0.01, q)
    assert not (isinstance(after, Plan) and after.plan_id == last.plan_id)
    pl.reset()
    fresh = pl.plan(models, "target", 0.0, q)
    assert isinstance(fresh, Plan) and fresh.plan_id != p1.plan_id


finite_or_not = st.one_of(st.floats(-1e3, 1e3), st.sampled_from([math.nan, math.inf, -math.inf]))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params=st.lists(finite_or_not, min_size=4, max_size=4),
       scalars=st.lists(finite_or_not, min_size=5, max_size=5),
       kind=st.sampled_from(["linear", "nonlinear"]),
       op=st.sampled_from(OPS + ("bogus",)), t_now=finite_or_not,
       q=st.lists(finite_or_not, min_size=6, max_size=6))
def test_garbage_never_raises_and_never_plans(params: list[float], scalars: list[float],
                                              kind: str, op: str, t_now: float,
                                              q: list[float]) -> None:
    epoch, alpha, omega, rest_x, last = scalars
    m = MotionModel(kind=kind, ball=0, epoch_s=epoch, alpha_per_s=alpha,
                    omega_rad_s=omega, params=np.array(params), rest_x_m=rest_x, rest_y_m=0.0,
                    covariance=np.eye(4) * 1e-8, residual_rms_m=1e-4, n_measurements=5,
                    first_time_s=epoch, last_time_s=last, string_length_m=2.2)
    ok2 = ball_case()[1]
    for qq in (np.array(q), q_ready()):
        out = planner().plan([m, ok2], op, t_now, qq)
        assert isinstance(out, (Plan, Refusal))
        values = params + scalars + [t_now] + list(qq)
        if not all(math.isfinite(v) for v in values) or op == "bogus":
            assert isinstance(out, Refusal)
        if isinstance(out, Plan):
            assert all(np.all(np.isfinite(v)) for v in (out.q_p0, out.q_impact, out.q_p1,
                                                         out.normal, out.p0_m, out.p1_m))
            x, y = position_at(m, out.t_s)
            assert abs(x - out.impact_point_m[0]) < 1e-9 and abs(y - out.impact_point_m[1]) < 1e-9


def _with_fragile_roots(p: StrikePlanner, fragile_before_s: float) -> None:
    """Make every root before ``fragile_before_s`` miss at a corner of the impact scatter
    (the planner's own prediction replaced for those roots only)."""
    own = p.outcome.misses

    def misses(operation, root, cand, m1, m2) -> Misses:
        out = own(operation, root, cand, m1, m2)
        if root.t_s < fragile_before_s:
            corners = [0.05] * (len(out.misses_m) - 1)
            return dataclasses.replace(out, misses_m=[out.misses_m[0]] + corners)
        return out

    p.outcome.misses = misses  # type: ignore[method-assign]


def test_a_root_that_misses_at_a_corner_of_the_scatter_gives_way_to_a_robust_one() -> None:
    models = target_case()
    earliest = planner(robust_operations=()).plan(models, "target", 0.0, q_ready())
    assert isinstance(earliest, Plan)
    p = planner()
    assert p.plan(models, "target", 0.0, q_ready()).t_s == earliest.t_s   # it is robust
    p = planner()
    _with_fragile_roots(p, earliest.t_s + 0.5)
    robust = p.plan(models, "target", 0.0, q_ready())
    assert isinstance(robust, Plan)
    assert robust.t_s > earliest.t_s + 0.5                  # a later root, the next robust one
    assert robust.errors.miss_spread_m <= -p.config.robust_margin_m
    # nothing robust within the horizon: the earliest feasible root is still struck
    p = planner()
    _with_fragile_roots(p, math.inf)
    fallback = p.plan(models, "target", 0.0, q_ready())
    assert isinstance(fallback, Plan) and fallback.t_s == earliest.t_s
    assert fallback.errors.miss_spread_m > -p.config.robust_margin_m


def test_the_slower_tau_table_is_tried_when_the_fast_one_needs_too_much_racket_speed() -> None:
    # an orbit pair whose roots with a 1.2 m/s bat ball all need more racket speed than
    # the arm gives on those strike lines
    models = [orbit_model(0, REST1, 0.18, -0.025, 0.18, 0.017),
              orbit_model(1, (0.25, 0.0), 0.138, -0.024, 2.916, 5.59)]
    fast_only = planner(fallback_tau_tables=()).plan(models, "ball", 0.0, q_ready())
    assert isinstance(fast_only, Refusal) and fast_only.reason == "racket speed beyond the arm's limits"
    p = planner()
    plan = p.plan(models, "ball", 0.0, q_ready())
    assert isinstance(plan, Plan)
    d = distance_at(models[0], models[1], plan.t_s)
    assert plan.tau_s == pytest.approx(p.config.fallback_tau_tables[0].lookup(d), abs=2e-3)
    assert plan.tau_s > p.config.tau_table.lookup(d) + 0.01


def test_combo_roots_predicted_to_miss_the_target_give_way() -> None:
    models = combo_case()
    first = planner().plan(models, "combo", 0.0, q_ready())
    assert isinstance(first, Plan)
    assert first.errors.target_miss_m <= -0.01            # ball 2 predicted onto the target
    p = planner()
    own = p.outcome.combo_target_miss
    p.outcome.combo_target_miss = lambda m1, m2, misses: (    # type: ignore[method-assign]
        0.05 if misses.ts_s[0] < first.t_s + 0.5 else own(m1, m2, misses))
    later = p.plan(models, "combo", 0.0, q_ready())
    assert isinstance(later, Refusal) or later.t_s > first.t_s + 0.5


def test_replanning_does_not_redo_failures_a_newer_estimate_cannot_cure() -> None:
    models = ball_case()
    p = planner()
    checked: list[float] = []
    own = p._check_root

    def counting(root, *args, **kwargs):
        checked.append(root.t_s)
        return own(root, *args, **kwargs)

    p._check_root = counting  # type: ignore[method-assign]
    first = p.plan(models, "ball", 0.0, q_ready())
    assert isinstance(first, Plan)
    n_first = len(checked)
    checked.clear()
    again = p.plan(models, "ball", 0.04, q_ready())
    assert isinstance(again, Plan) and again.plan_id == first.plan_id
    assert again.t_s == pytest.approx(first.t_s, abs=1e-9)
    assert n_first > 1 and checked == [pytest.approx(first.t_s, abs=1e-9)]   # only the plan's root
    # "model too uncertain" is not remembered: the same roots with a sharper estimate plan
    vague = [dataclasses.replace(m, covariance=m.covariance * 1e6) for m in models]
    q = planner()
    assert isinstance(q.plan(vague, "ball", 0.0, q_ready()), Refusal)
    sharp = q.plan(models, "ball", 0.04, q_ready())
    assert isinstance(sharp, Plan) and sharp.t_s == pytest.approx(first.t_s, abs=1e-6)
    q.reset()                                          # a new trial forgets everything
    assert not q.memory
