"""Experiment control: drives trials on the simulated stand and judges them by its truth.

For each trial: an ss/experiment/command "reset" (operation, seed) makes the stand draw new
initial conditions and every pipeline process start afresh; the pipeline observes, plans
and strikes on its own; this process (an evaluation process: it reads ss/sim/truth) judges
the outcome from the simulator's impact events (swingstrike.evaluation.trials: the
timeline, the verdict, void trials), prints the trial's timeline and publishes an
ss/experiment/outcome. After the last trial it writes the summary
(swingstrike.evaluation.summary) and exits, which ends the run. When to start, conclude
and end is swingstrike.evaluation.campaign.Campaign's.

params: operation ("target" | "ball" | "combo"), trials (10), seed (1), trial_timeout_s
(15), verdict_after_strike_s (4: a strike that has not succeeded by then has failed),
settle_s (1.5), hang_delay_s (0.1: the command's start_ns, when the stand hangs the
balls, is this long after it is sent; the timeline counts from then), start_delay_s (3),
summary (path of the JSON summary, optional), stand (the simulated world's stand TOML:
the run's, default the packaged one); declared with their ranges in ``PARAMS``
(docs/params.md).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from swingstrike.evaluation.campaign import Action, Campaign
from swingstrike.evaluation.summary import summary_line, write_summary
from swingstrike.evaluation.trials import TrialJudge, Verdict, outcome_msg, timeline_line
from swingstrike.msgs import (BallObservations, ExperimentCommand, ExperimentOutcome,
                              MotionEstimate, SequencerState, SimTruth, StrikePlan)
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main
from swingstrike.sim.config import load_stand_config
from swingstrike.wire import OPERATION_CODES

PARAMS = ParamSpec(
    "experiment",
    Param("operation", str, "target", "the trials' operation", choices=tuple(OPERATION_CODES)),
    Param("trials", int, 10, "how many trials", ge=1, le=100_000),
    Param("seed", int, 1, "seed of the first trial (trial k: seed + k)", ge=0, le=2**32 - 1),
    Param("trial_timeout_s", float, 15.0, "a trial without an outcome by then has failed, s",
          gt=0.0, le=3600.0),
    Param("settle_s", float, 1.5, "pause between trials, s", ge=0.0, le=600.0),
    Param("hang_delay_s", float, 0.1, "a reset's start_ns (the balls hang) is this long after "
          "it is sent, s", ge=0.0, le=10.0),
    Param("verdict_after_strike_s", float, 4.0, "a strike that has not succeeded by then has "
          "failed, s", gt=0.0, le=600.0),
    Param("start_delay_s", float, 3.0, "the first trial starts this long after the start, s",
          ge=0.0, le=3600.0),
    Param("summary", str, None, "write the JSON summary here (unset: none)"),
    Param("stand", str, None, "stand TOML of the simulated world it judges (unset: the "
          "packaged one)"),
)

M = TypeVar("M")


class Experiment:
    """Runs the trials (see module docstring): a Campaign, one TrialJudge per trial."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        self.summary_path = Path(params["summary"]) if params["summary"] else None
        self.campaign = Campaign(
            operation=params["operation"], n_trials=params["trials"], seed=params["seed"],
            timeout_s=params["trial_timeout_s"], settle_s=params["settle_s"],
            hang_delay_s=params["hang_delay_s"],
            verdict_after_strike_s=params["verdict_after_strike_s"],
            # evaluation may read the simulated world's description (the ball's true radius)
            ball_radius_m=load_stand_config(params["stand"]).balls[0].radius_m,
            start_after_s=time.monotonic() + params["start_delay_s"])
        self.cmd_pub = node.publisher(topics.COMMAND, ExperimentCommand)
        self.out_pub = node.publisher(topics.OUTCOME, ExperimentOutcome)
        node.subscribe(topics.TRUTH, SimTruth, self.on_truth)
        node.subscribe(topics.OBSERVATIONS, BallObservations,
                       self._to_judge(TrialJudge.on_observations))
        node.subscribe(topics.MOTION, MotionEstimate, self._to_judge(TrialJudge.on_motion),
                       keep="latest")
        node.subscribe(topics.PLAN, StrikePlan, self._to_judge(TrialJudge.on_plan))
        node.subscribe(topics.SEQUENCER, SequencerState, self.campaign.on_sequencer,
                       keep="latest")
        node.every(0.05, self.tick)

    def _start_trial(self) -> None:
        cmd = self.campaign.start_trial(time.monotonic_ns())
        self.cmd_pub.put(cmd)
        c = self.campaign
        self.node.log("info", f"trial {cmd.trial}/{c.n_trials}: {c.operation}, seed {cmd.seed}")

    def _finish(self, verdict: Verdict) -> None:
        trial = self.campaign.conclude(verdict, time.monotonic())
        if trial is not None:
            self.node.log("info", timeline_line(trial))
            self.out_pub.put(outcome_msg(trial, time.monotonic_ns()))

    def tick(self) -> None:
        step = self.campaign.next_step(time.monotonic())
        if step.action is Action.START:
            self._start_trial()
        elif step.action is Action.CONCLUDE:
            assert step.verdict is not None
            self._finish(step.verdict)
        elif step.action is Action.END:
            self.write_summary()
            self.node.stop()

    def _to_judge(self, handler: Callable[[TrialJudge, M], None]) -> Callable[[M], None]:
        """A subscription handler giving the message to the current trial's judge, if any."""
        def on_message(msg: M) -> None:
            if self.campaign.judge is not None:
                handler(self.campaign.judge, msg)
        return on_message

    def on_truth(self, truth: SimTruth) -> None:
        verdict = self.campaign.on_truth(truth)
        if verdict is not None:
            self._finish(verdict)

    def write_summary(self) -> None:
        s = self.campaign.summary()
        line = summary_line(s)
        self.node.log(line.level, line.text)
        if self.summary_path is not None:
            write_summary(self.summary_path, s)
            self.node.log("info", f"summary written to {self.summary_path}")


EVALUATION = True   # reads the simulator's truth: evaluation, not pipeline


def setup(node: Node, params: dict[str, Any]) -> Experiment:
    return Experiment(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup, evaluation=True))
