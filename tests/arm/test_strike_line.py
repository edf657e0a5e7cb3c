"""The strike line's joint path, walked once by the planner and carried in the committed plan.

The motion the sequencer builds from the carried path must be the one it builds by walking
the line itself (the same follow_line call, made in the planner), and a carried path that
is not a path along the plan's line must be refused.
"""

from __future__ import annotations

import functools
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swingstrike.arm.joint_motion import JointState
from swingstrike.arm.sequencing import CommittedPlan
from swingstrike.arm.strike_line import (CarriedPath, CheckedPath, carried_strike_path,
                                         strike_line, strike_path)
from swingstrike.arm.strike_path import StrikePath
from swingstrike.arm.strike_trajectory import (StrikeMotion, StrikeTrajectoryConfig,
                                               plan_strike_motion)
from swingstrike.msgs import StrikePlan
from swingstrike.planning.plan import Plan
from swingstrike.planning.plan_message import plan_msg
from swingstrike.planning.geometry import StandGeometry
from swingstrike.refusal import Refusal, RefusalReason
from swingstrike.tools.bench.planning import example_models, random_models

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "planning"))
import plan_helpers as helpers  # noqa: E402

CFG = StrikeTrajectoryConfig()
CASES = ("target", "ball", "combo", "seed 1", "seed 2", "seed 3")


@functools.lru_cache(maxsize=None)
def committed(case: str) -> Plan:
    """The committed plan of a worked example ("target", "ball", "combo") or of seeded
    random orbits ("seed k": operation k % 3)."""
    if case.startswith("seed"):
        k = int(case.split()[1])
        op = ("target", "ball", "combo")[k % 3]
        rng = np.random.default_rng(k)
        for _ in range(50):
            models = random_models(rng, op, StandGeometry.default())
            plan = helpers.planner().plan(models, op, 0.0, helpers.q_ready())
            if isinstance(plan, Plan):
                break
    else:
        op = case
        plan = helpers.planner().plan(example_models(op), op, 0.0, helpers.q_ready())
    assert isinstance(plan, Plan), plan
    return helpers.planner().commit(plan)


def carried(plan: Plan) -> CarriedPath:
    """The plan's path as the sequencer receives it: through the serialized message."""
    msg = StrikePlan.FromString(plan_msg(plan, 0, True, 1.0, 0).SerializeToString())
    path = CommittedPlan.of_msg(msg).path
    assert path is not None
    return path


def motion(plan: Plan, path: CarriedPath | None) -> StrikeMotion | Refusal:
    return plan_strike_motion(helpers.arm(), CFG, t_now_s=0.0,
                              start=JointState.at_rest(0.0, helpers.q_ready()), q_p0=plan.q_p0,
                              q_impact=plan.q_impact, q_p1=plan.q_p1, t_strike_s=plan.t_s,
                              speed_m_s=plan.racket_speed_m_s, path=path)


@pytest.mark.parametrize("case", CASES)
def test_the_motion_from_the_carried_path_is_the_walked_one(case: str) -> None:
    plan = committed(case)
    walked, from_plan = motion(plan, None), motion(plan, carried(plan))
    assert isinstance(walked, StrikeMotion), walked
    assert isinstance(from_plan, StrikeMotion), from_plan
    assert np.array_equal(from_plan.path.s_m, walked.path.s_m)
    for name in ("t_begin_s", "t_depart_s", "t_arrive_p0_s", "t_strike_start_s", "t_end_s",
                 "tau1_s", "tau2_s", "tau3_s", "s_impact_m", "line_deviation_m"):
        assert getattr(from_plan, name) == getattr(walked, name), name
    worst = 0.0
    for t in np.arange(walked.t_begin_s, walked.t_end_s + 0.05, 0.002):
        for a, b in zip(from_plan.setpoint(t), walked.setpoint(t)):
            worst = max(worst, float(np.max(np.abs(a - b))))
    assert worst < 1e-12


def test_only_the_committed_plan_carries_a_path() -> None:
    planner = helpers.planner()
    plan = planner.plan(example_models("target"), "target", 0.0, helpers.q_ready())
    assert isinstance(plan, Plan) and plan.path is None     # a re-plan does not walk
    assert not plan_msg(plan, 0, False, 1.0, 0).path_s_m
    done = planner.commit(plan)
    assert isinstance(done.path, StrikePath)
    assert np.array_equal(done.path.q_samples[0], plan.q_p0)
    same = planner.plan(example_models("target"), "target", done.commit_time_s, helpers.q_ready())
    assert same is done                                     # after the commit: unchanged
    msg = plan_msg(done, 0, True, 1.0, 0)
    assert len(msg.path_q_rad) == 6 * len(msg.path_s_m) == 6 * len(done.path.s_m)


def test_a_plan_without_a_path_is_walked_as_before() -> None:
    plan = committed("target")
    msg = plan_msg(replace(plan, path=None), 0, True, 1.0, 0)
    assert CommittedPlan.of_msg(msg).path is None
    assert isinstance(motion(plan, None), StrikeMotion)


def _check(plan: Plan, s: np.ndarray, q: np.ndarray) -> CheckedPath | Refusal:
    arm = helpers.arm()
    line = strike_line(arm, CFG, plan.q_p0, plan.q_impact, plan.q_p1)
    assert not isinstance(line, Refusal)
    return carried_strike_path(arm, CFG, line, np.asarray(plan.q_p0), CarriedPath(
        tuple(np.ravel(s)), tuple(np.ravel(q))))


def _bent(s: np.ndarray, q: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    s, q = s.copy(), q.copy()
    mid = len(s) // 2
    if what == "nan":
        q[mid, 2] = np.nan
    elif what == "rows":
        q = q[:-1]
    elif what == "short":
        s, q = s[:2], q[:2]
    elif what == "not from 0":
        s = s + 1e-3
    elif what == "not to P1":
        s = s * 0.9
    elif what == "not increasing":
        s[mid] = s[mid - 1]
    elif what == "coarse":
        s, q = s[::2], q[::2]
    elif what == "not at q_p0":
        q[0, 0] += 1e-9
    elif what == "limits":
        q[mid, 1] = 10.0
    elif what == "jump":
        q[mid, 0] += 0.2
    return s, q


@pytest.mark.parametrize("what, reason", [
    ("nan", RefusalReason.INVALID_INPUT), ("rows", RefusalReason.INVALID_INPUT),
    ("short", RefusalReason.INVALID_INPUT), ("not from 0", RefusalReason.INVALID_INPUT),
    ("not to P1", RefusalReason.INVALID_INPUT), ("not increasing", RefusalReason.INVALID_INPUT),
    ("coarse", RefusalReason.INVALID_INPUT), ("not at q_p0", RefusalReason.INCONSISTENT),
    ("limits", RefusalReason.JOINT_LIMIT), ("jump", RefusalReason.LINE_UNREACHABLE)])
def test_a_carried_path_that_is_no_path_along_the_line_is_refused(
        what: str, reason: RefusalReason) -> None:
    plan = committed("target")
    assert plan.path is not None
    ok = _check(plan, plan.path.s_m, plan.path.q_samples)
    assert isinstance(ok, CheckedPath) and ok.path.length_m == plan.path.length_m
    bad = _check(plan, *_bent(plan.path.s_m, plan.path.q_samples, what))
    assert isinstance(bad, Refusal) and bad.reason == reason, bad
    assert "strike path" in bad.detail


def test_a_carried_path_off_the_line_is_refused_by_its_deviation() -> None:
    plan = committed("target")
    assert plan.path is not None
    q = plan.path.q_samples.copy()
    q[len(q) // 2] += 0.003                 # a small bend: every other check passes
    r = motion(plan, CarriedPath(tuple(plan.path.s_m), tuple(q.ravel())))
    assert isinstance(r, Refusal) and r.reason == RefusalReason.LINE_UNREACHABLE, r
    assert "strike path leaves the strike line" in r.detail


def test_the_planner_walks_the_line_as_the_sequencer_would() -> None:
    plan = committed("ball")
    walked = strike_path(helpers.arm(), CFG, plan.q_p0, plan.q_impact, plan.q_p1)
    assert isinstance(walked, StrikePath) and plan.path is not None
    assert np.array_equal(walked.q_samples, plan.path.q_samples)
    m = motion(plan, carried(plan))
    assert isinstance(m, StrikeMotion)
    assert m.normal_deviation_rad < 0.1 * CFG.normal_tolerance_rad
