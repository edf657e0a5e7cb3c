"""The trial gate the tracker, estimator and planner share (swingstrike.runtime.trial)."""

from __future__ import annotations

from swingstrike.msgs import ExperimentCommand
from swingstrike.runtime.trial import TrialGate


def test_before_any_trial_everything_is_admitted() -> None:
    gate = TrialGate()
    assert gate.admits(0) and gate.admits(123) and gate.trial is None


def test_a_reset_admits_only_data_from_its_start_on() -> None:
    gate = TrialGate()
    assert gate.reset(ExperimentCommand(action="reset", trial=3, t_ns=1_000, start_ns=5_000))
    assert gate.trial == 3 and gate.start_ns == 5_000
    assert not gate.admits(4_999) and gate.admits(5_000) and gate.admits(9_000)


def test_a_reset_without_a_start_time_starts_when_it_was_sent() -> None:
    gate = TrialGate()
    assert gate.reset(ExperimentCommand(action="reset", trial=1, t_ns=7_000))
    assert not gate.admits(6_999) and gate.admits(7_000)


def test_other_actions_leave_the_gate_as_it_is() -> None:
    gate = TrialGate()
    gate.reset(ExperimentCommand(action="reset", trial=1, t_ns=7_000, start_ns=8_000))
    assert not gate.reset(ExperimentCommand(action="abort", trial=2, t_ns=9_000, start_ns=20_000))
    assert gate.start_ns == 8_000 and gate.trial == 1
