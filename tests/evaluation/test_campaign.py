"""The trials' sequence without a bus: start, overdue, settle, end; the reset commands."""

from __future__ import annotations

import pytest

from swingstrike.evaluation.campaign import WAIT, Action, Campaign, Step
from swingstrike.evaluation.trials import SUCCESS
from swingstrike.msgs import SequencerState, SimTruth
from swingstrike.wire import OPERATION_CODES


def _campaign(n_trials: int = 2, operation: str = "ball") -> Campaign:
    return Campaign(operation=operation, n_trials=n_trials, seed=7, timeout_s=15.0, settle_s=1.5,
                    hang_delay_s=0.1, verdict_after_strike_s=4.0, ball_radius_m=0.0335,
                    start_after_s=10.0)


def test_trials_start_after_the_delay_and_the_settling_and_end_after_the_last() -> None:
    c = _campaign()
    assert c.next_step(9.9) == WAIT and c.next_step(10.0) == Step(Action.START)
    cmd = c.start_trial(10_000_000_000)
    assert (cmd.t_ns, cmd.trial, cmd.seed, cmd.action, cmd.start_ns) == (
        10_000_000_000, 1, 7, "reset", 10_100_000_000)
    assert cmd.operation == OPERATION_CODES["ball"]
    assert c.judge is not None and c.judge.t_reset_s == pytest.approx(10.1)
    assert c.next_step(20.0) == WAIT                   # running, not overdue
    trial = c.conclude(SUCCESS, 21.1)
    assert trial is c.trials[0] and trial.success and trial.outcome_s == pytest.approx(11.0)
    assert c.conclude(SUCCESS, 21.2) is None           # concluded once
    assert c.next_step(22.5) == WAIT and c.next_step(22.6) == Step(Action.START)
    cmd = c.start_trial(23_000_000_000)
    assert (cmd.trial, cmd.seed) == (2, 8) and c.t_done is None
    c.conclude(SUCCESS, 24.0)
    assert c.next_step(25.5) == Step(Action.END)


def test_a_trial_without_a_strike_is_overdue_after_the_timeout() -> None:
    c = _campaign()
    c.start_trial(10_000_000_000)
    assert c.next_step(25.1) == WAIT                   # 15 s after the balls hung at 10.1
    step = c.next_step(25.2)
    assert step.action is Action.CONCLUDE and step.verdict is not None
    assert not step.verdict.success and step.verdict.failure_mode.startswith("no strike")


def test_truth_goes_to_the_running_trial_only() -> None:
    c = _campaign(operation="target")
    truth = SimTruth(t_ns=1_000_000_000, trial=1, target_standing=False)
    assert c.on_truth(truth) is None and c.last_truth is truth     # no trial yet
    c.start_trial(0)
    verdict = c.on_truth(truth)
    assert verdict is not None and verdict.failure_mode == "target knocked by the wrong ball"
    c.conclude(verdict, 1.0)
    assert c.on_truth(SimTruth(t_ns=2_000_000_000, trial=1, target_standing=False)) is None


def test_the_sequencers_last_event_before_a_trial_is_not_its_own() -> None:
    c = _campaign()
    c.on_sequencer(SequencerState(last_event="strike done"))
    c.start_trial(0)
    assert c.judge is not None and c.judge.seq_event_at_reset == "strike done"
    assert c.summary()["trials"] == 0                  # of the concluded trials
    c.conclude(SUCCESS, 1.0)
    assert c.summary()["trials"] == 1 and c.summary()["successes"] == 1
