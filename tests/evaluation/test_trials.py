"""A trial's verdict from a short sequence of the simulator's truth, its timeline from the
pipeline's outputs, and the void rule (swingstrike.evaluation.trials)."""

from __future__ import annotations

import math

import pytest

from swingstrike.evaluation.trials import (SUCCESS, Trial, TrialJudge, Verdict, conclude,
                                           failure, outcome_msg, timeline_line)
from swingstrike.msgs import BallObservations, SequencerState, SimTruth, StrikePlan
from swingstrike.sim import WORLD_VOID_S
from swingstrike.wire import OPERATION_CODES

T_RESET_S = 100.0
RADIUS_M = 0.02


def _judge(operation: str = "target", seq_event: str = "") -> TrialJudge:
    return TrialJudge(Trial(index=1, seed=7, operation=operation), t_reset_s=T_RESET_S,
                      ball_radius_m=RADIUS_M, seq_event_at_reset=seq_event)


def _plan(strike_time_s: float = 103.0) -> StrikePlan:
    plan = StrikePlan(t_ns=round(101.0 * 1e9), feasible=True, committed=True,
                      strike_time_s=strike_time_s)
    plan.impact_point.x, plan.impact_point.y, plan.impact_point.z = 0.5, 0.0, -2.0
    return plan


def _truth(*events: tuple[float, str, str], standing: bool = True) -> SimTruth:
    t = SimTruth(t_ns=1, trial=1, target_standing=standing)
    for t_s, kind, bodies in events:
        ev = t.events.add(t_s=t_s, kind=kind, bodies=bodies)
        # contact on the racket 2 cm below the planned centre, normal up: the centre is there
        ev.point.x, ev.point.y, ev.point.z = 0.5, 0.0, -2.0 - RADIUS_M
        ev.normal.z = 1.0
    return t


def test_a_strike_then_the_target_down_is_a_success_with_its_errors() -> None:
    judge = _judge()
    judge.on_plan(_plan())
    assert judge.trial.plan_committed_s == pytest.approx(1.0)
    assert judge.on_truth(_truth((103.01, "racket-ball", "racket-ball1"))) is None
    tr = judge.trial
    assert tr.strike_s == pytest.approx(3.01)
    assert tr.strike_time_error_s == pytest.approx(0.01)
    assert tr.strike_position_error_m == pytest.approx(0.0, abs=1e-12)
    # the target still standing: not yet; down after ball 1 hit it: a success
    assert judge.on_truth(_truth((104.0, "ball-target", "ball1-target"))) is None
    verdict = judge.on_truth(_truth((104.1, "ball-target", "ball1-target"), standing=False))
    assert verdict == SUCCESS
    assert tr.events == ["3.010 racket-ball racket-ball1", "4.000 ball-target ball1-target",
                         "4.100 ball-target ball1-target"]


@pytest.mark.parametrize(("plan", "bodies", "mode"), [
    (True, "racket-ball2", "racket hit ball 2"),
    (False, "racket-ball1", "unplanned racket contact"),
])
def test_a_wrong_racket_contact_fails_at_once(plan: bool, bodies: str, mode: str) -> None:
    judge = _judge()
    if plan:
        judge.on_plan(_plan())
    assert judge.on_truth(_truth((103.0, "racket-ball", bodies))) == failure(mode)


def test_the_ball_operation_succeeds_on_the_ball_contact_after_the_strike() -> None:
    judge = _judge("ball")
    judge.on_plan(_plan())
    assert judge.on_truth(_truth((102.0, "ball-ball", "ball1-ball2"))) is None  # before it
    assert judge.on_truth(_truth((103.0, "racket-ball", "racket-ball1"),
                                 (103.5, "ball-ball", "ball1-ball2"))) == SUCCESS


def test_a_target_down_without_the_strike_is_a_failure_and_truth_of_another_trial_is_not_read(
        ) -> None:
    judge = _judge()
    assert judge.on_truth(SimTruth(trial=2, target_standing=False)) is None
    assert judge.on_truth(_truth(standing=False)) == Verdict(
        False, "target knocked by the wrong ball")


def test_overdue_trials_fail_by_what_they_lack() -> None:
    judge = _judge()
    assert judge.overdue(T_RESET_S + 14.0, verdict_after_strike_s=4.0, timeout_s=15.0) is None
    assert judge.overdue(T_RESET_S + 15.5, verdict_after_strike_s=4.0,
                         timeout_s=15.0) == failure("no strike")
    judge.on_plan(StrikePlan(t_ns=round(101.0 * 1e9), feasible=False, refusal="out of reach"))
    assert judge.overdue(T_RESET_S + 16.0, verdict_after_strike_s=4.0,
                         timeout_s=15.0) == failure("no strike (out of reach)")
    # a strike that has not succeeded within verdict_after_strike_s
    judge.on_plan(_plan())
    judge.on_truth(_truth((103.0, "racket-ball", "racket-ball1")))
    assert judge.overdue(106.0, verdict_after_strike_s=4.0, timeout_s=15.0) is None
    assert judge.overdue(107.5, verdict_after_strike_s=4.0,
                         timeout_s=15.0) == failure("target missed")
    combo = _judge("combo")
    combo.on_plan(_plan())
    combo.on_truth(_truth((103.0, "racket-ball", "racket-ball1")))
    assert combo.overdue(108.0, verdict_after_strike_s=4.0,
                         timeout_s=15.0) == failure("ball missed")


def test_the_timeline_counts_from_the_reset_and_ignores_what_came_before() -> None:
    judge = _judge(seq_event="plan refused: stale")
    obs = BallObservations(exposure_ns=round(99.0 * 1e9))
    obs.balls.add(found=True, ball=0)
    judge.on_observations(obs)                       # before the reset
    assert judge.trial.first_detection_s is None
    obs.exposure_ns = round(100.5 * 1e9)
    judge.on_observations(obs)
    assert judge.trial.first_detection_s == pytest.approx(0.5)
    judge.on_sequencer(SequencerState(last_event="plan refused: stale"))   # the old trial's
    assert judge.trial.last_refusal == ""
    judge.on_sequencer(SequencerState(last_event="stopped: limit"))
    assert judge.trial.last_refusal == "sequencer: stopped: limit"


def test_conclude_voids_and_the_line_and_outcome_say_so() -> None:
    tr = Trial(index=3, seed=9, operation="combo", sim_lag_max_s=2 * WORLD_VOID_S,
               strike_time_error_s=0.0123, strike_position_error_m=0.004, outcome_s=5.0)
    final = conclude(tr, SUCCESS)
    assert final == Verdict(False, "void: world behind real time (80 ms), else a success")
    assert tr.failure_mode == final.failure_mode and not tr.success
    assert timeline_line(tr) == (
        "trial 3: FAILURE void: world behind real time (80 ms), else a success | detect - "
        "predict - commit - strike - outcome  5.00 s, strike error +12.3 ms 4.0 mm")
    msg = outcome_msg(tr, 42)
    assert (msg.t_ns, msg.trial, msg.operation, msg.success) == (42, 3, OPERATION_CODES["combo"],
                                                                 False)
    assert msg.first_detection_s == 0.0 and math.isclose(msg.strike_time_error_s, 0.0123)
    late = Trial(index=1, seed=1, operation="target", setpoints_late=1)
    assert conclude(late, failure("target missed")).failure_mode == (
        "void: setpoint after its moment (1), else target missed")
