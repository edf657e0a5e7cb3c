"""The experiment never counts a trial whose world differed from the stand's: a setpoint
that reached it after its moment, or an output a field period late."""

from __future__ import annotations

import pytest

from swingstrike.evaluation.summary import SIM_BEHIND_S
from swingstrike.evaluation.trials import SUCCESS, Trial, TrialJudge, failure
from swingstrike.msgs import ExperimentOutcome, SimTruth
from swingstrike.procs.experiment import Experiment
from swingstrike.sim import WORLD_VOID_S
from swingstrike.runtime.config import BusConfig, ProcessConfig
from swingstrike.runtime.node import Node

from conftest import free_port


@pytest.fixture
def experiment():
    node = Node(ProcessConfig(name="experiment", module="x"),
                BusConfig(hub=f"tcp/127.0.0.1:{free_port()}"), install_signal_handlers=False,
                evaluation=True)
    try:
        yield Experiment(node, {"operation": "target", "trials": 3, "seed": 5})
    finally:
        node.close()


def _begin(exp: Experiment, index: int) -> Trial:
    """A trial begun as _start_trial does, without sending its reset."""
    trial = Trial(index=index, seed=5 + index, operation="target")
    exp.campaign.trials.append(trial)
    exp.campaign.judge = TrialJudge(trial, t_reset_s=0.0,
                                    ball_radius_m=exp.campaign.ball_radius_m)
    exp.campaign.t_done = None
    return trial


def _run_trial(exp: Experiment, index: int, lag_s: float, success: bool,
               setpoints_late: int = 0) -> Trial:
    trial = _begin(exp, index)
    last = exp.campaign.last_truth
    before = last.setpoints_late if last is not None else 0
    for late in (before, before + setpoints_late):
        exp.on_truth(SimTruth(t_ns=1, trial=index, target_standing=True, world_lag_max_s=lag_s,
                              setpoints_late=late))
    exp._finish(SUCCESS if success else failure("target missed"))
    return trial


def test_a_world_that_differed_voids_a_success(experiment) -> None:
    experiment.campaign.n_trials = 5
    ok = _run_trial(experiment, 1, 0.5 * SIM_BEHIND_S, True)
    late = _run_trial(experiment, 2, 3 * SIM_BEHIND_S, True)      # late, not a field late
    void = _run_trial(experiment, 3, 2 * WORLD_VOID_S, True)
    miss = _run_trial(experiment, 4, 2 * WORLD_VOID_S, False)
    moved = _run_trial(experiment, 5, 0.5 * SIM_BEHIND_S, True, setpoints_late=2)
    assert ok.success and ok.failure_mode == ""
    assert late.success and late.failure_mode == ""
    assert not void.success and void.failure_mode.startswith("void: world behind real time")
    assert "else a success" in void.failure_mode
    assert not miss.success and "else target missed" in miss.failure_mode
    assert not moved.success and moved.setpoints_late == 2
    assert moved.failure_mode.startswith("void: setpoint after its moment (2)")
    s = experiment.campaign.summary()
    assert s["successes"] == 2 and s["trials"] == 5
    assert s["trials_world_late"] == 3 and s["trials_void"] == 3 and s["setpoints_late"] == 2
    assert s["world_lag_max_s"] == pytest.approx(2 * WORLD_VOID_S)
    assert set(s["failures_by_mode"]) == {"void: world behind real time",
                                          "void: setpoint after its moment"}


def test_lag_is_the_worst_the_stand_reported_during_the_trial(experiment) -> None:
    trial = _begin(experiment, 1)
    for lag in (0.001, 0.004, 0.002):
        experiment.on_truth(SimTruth(t_ns=1, trial=1, target_standing=True, world_lag_max_s=lag))
    # a truth message of another trial (the stand has not taken the reset yet) is not this one's
    experiment.on_truth(SimTruth(t_ns=1, trial=0, target_standing=True, world_lag_max_s=1.0))
    assert trial.sim_lag_max_s == pytest.approx(0.004)


def test_a_concluded_trial_is_published_once_and_takes_no_more_truth(experiment) -> None:
    sent: list[ExperimentOutcome] = []
    experiment.out_pub.put = lambda msg, *a: sent.append(msg)  # type: ignore[method-assign]
    trial = _begin(experiment, 1)
    # the target knocked over with no strike: a failure the truth decides
    experiment.on_truth(SimTruth(t_ns=1, trial=1, target_standing=False))
    assert experiment.campaign.t_done is not None and not trial.success
    assert trial.failure_mode == "target knocked by the wrong ball"
    experiment.on_truth(SimTruth(t_ns=2, trial=1, target_standing=True, world_lag_max_s=1.0))
    experiment._finish(SUCCESS)
    assert trial.sim_lag_max_s == 0.0 and not trial.success
    assert len(sent) == 1 and sent[0].trial == 1 and sent[0].failure_mode == trial.failure_mode
