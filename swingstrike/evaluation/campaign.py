"""The trials' sequence: when each trial starts, when it is judged overdue, when the run ends.

A campaign runs ``n_trials`` trials of one operation, trial k (from 0) with seed ``seed + k``:
the first starts ``start_after_s``; each is concluded by its TrialJudge (from the truth, or
overdue: ``verdict_after_strike_s`` after a strike, ``timeout_s`` after its start); the
next starts ``settle_s`` after, and after the last the campaign ends (the summary). The
experiment process asks :meth:`Campaign.next_step` on its timer and does what it says.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

from swingstrike.evaluation.summary import summarize
from swingstrike.evaluation.trials import Trial, TrialJudge, Verdict, conclude
from swingstrike.msgs import ExperimentCommand, SequencerState, SimTruth
from swingstrike.wire import OPERATION_CODES


class Action(enum.Enum):
    """What the experiment process does now."""

    WAIT = "wait"            # nothing: a trial runs, or the pause before the next
    START = "start"          # start the next trial (Campaign.start_trial)
    CONCLUDE = "conclude"    # conclude the current trial with Step.verdict (overdue)
    END = "end"              # every trial is done: write the summary and stop


@dataclass(frozen=True)
class Step:
    """What :meth:`Campaign.next_step` says to do; ``verdict`` for Action.CONCLUDE."""

    action: Action
    verdict: Verdict | None = None


WAIT = Step(Action.WAIT)


class Campaign:
    """The trials of one run (see module docstring): times in monotonic s (ns where said).

    ``trials``: every trial begun; ``judge``: the current trial's; ``t_done``: when it was
    concluded (None while it runs); ``last_truth``: the newest truth message.
    """

    def __init__(self, *, operation: str, n_trials: int, seed: int, timeout_s: float,
                 settle_s: float, hang_delay_s: float, verdict_after_strike_s: float,
                 ball_radius_m: float, start_after_s: float) -> None:
        self.operation = operation               # one of OPERATION_CODES
        self.n_trials = n_trials
        self.seed = seed
        self.timeout_s = timeout_s
        self.settle_s = settle_s
        self.hang_delay_s = hang_delay_s
        self.verdict_s = verdict_after_strike_s
        self.ball_radius_m = ball_radius_m
        self.start_after_s = start_after_s
        self.trials: list[Trial] = []
        self.judge: TrialJudge | None = None
        self.t_done: float | None = None
        self.last_truth: SimTruth | None = None
        self._seq_event = ""

    def start_trial(self, sent_ns: int) -> ExperimentCommand:
        """Begin the next trial; the reset command to send at ``sent_ns`` (monotonic ns)."""
        k = len(self.trials)
        seed = self.seed + k
        trial = Trial(index=k + 1, seed=seed, operation=self.operation)
        self.trials.append(trial)
        # the balls hang hang_delay_s after the command: every process then knows exactly
        # which fields belong to the new trial; its timeline counts from then
        start_ns = sent_ns + int(self.hang_delay_s * 1e9)
        self.judge = TrialJudge(trial, t_reset_s=start_ns * 1e-9,
                                ball_radius_m=self.ball_radius_m,
                                seq_event_at_reset=self._seq_event)
        self.t_done = None
        return ExperimentCommand(t_ns=sent_ns, trial=k + 1,
                                 operation=OPERATION_CODES[self.operation], seed=seed,
                                 action="reset", start_ns=start_ns)

    def conclude(self, verdict: Verdict, now_s: float) -> Trial | None:
        """Conclude the current trial with ``verdict`` at ``now_s``; the trial, or None when
        there is none running (none begun, or already concluded)."""
        judge = self.judge
        if judge is None or self.t_done is not None:
            return None
        tr = judge.trial
        conclude(tr, verdict)
        tr.outcome_s = now_s - judge.t_reset_s
        self.t_done = now_s
        return tr

    def next_step(self, now_s: float) -> Step:
        """What to do at ``now_s``: start a trial, conclude an overdue one, end, or wait."""
        if self.judge is None:
            return Step(Action.START) if now_s >= self.start_after_s else WAIT
        if self.t_done is None:
            verdict = self.judge.overdue(now_s, verdict_after_strike_s=self.verdict_s,
                                         timeout_s=self.timeout_s)
            return WAIT if verdict is None else Step(Action.CONCLUDE, verdict)
        if now_s - self.t_done >= self.settle_s:
            return Step(Action.END) if len(self.trials) >= self.n_trials else Step(Action.START)
        return WAIT

    # -- evidence ----------------------------------------------------------------------------
    def on_sequencer(self, st: SequencerState) -> None:
        """The sequencer's state: its last event (a new trial's judge starts from it)."""
        self._seq_event = st.last_event
        if self.judge is not None:
            self.judge.on_sequencer(st)

    def on_truth(self, truth: SimTruth) -> Verdict | None:
        """The simulator's truth, to the running trial's judge; its verdict when it has one."""
        self.last_truth = truth
        if self.judge is None or self.t_done is not None:
            return None
        return self.judge.on_truth(truth)

    def summary(self) -> dict[str, Any]:
        """The campaign's summary (swingstrike.evaluation.summary.summarize)."""
        return summarize(self.trials, self.operation, self.seed)
