"""The trial gate: which data belong to the trial in progress.

An ss/experiment/command "reset" starts a trial at its ``start_ns`` (when the balls are hung;
``swingstrike.wire.trial_start_ns``). Data timed before it (a field exposed, an estimate
made) belong to the previous trial and are dropped by every process that reads them: the
tracker, the estimator and the planner each hold one gate.
"""

from __future__ import annotations

from swingstrike.msgs import ExperimentCommand
from swingstrike.wire import trial_start_ns


class TrialGate:
    """Admits data timed at or after the current trial's start (monotonic ns)."""

    def __init__(self) -> None:
        self.start_ns = 0          # no trial yet: everything is admitted
        self.trial: int | None = None

    def reset(self, cmd: ExperimentCommand) -> bool:
        """Take a "reset" command: a new trial starts at its start time. True when ``cmd``
        was one (the caller then forgets what it knew of the balls); other actions leave
        the gate as it is."""
        if cmd.action != "reset":
            return False
        self.start_ns = trial_start_ns(cmd)
        self.trial = cmd.trial
        return True

    def admits(self, t_ns: int) -> bool:
        """Whether data timed at ``t_ns`` (monotonic ns) belong to the current trial."""
        return t_ns >= self.start_ns
