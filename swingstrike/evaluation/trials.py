"""A trial judged by the simulator's truth: its timeline, the evidence, and the verdict.

The experiment process starts each trial with a reset; a :class:`TrialJudge` then takes the
pipeline's outputs (observations, motion estimates, strike plans, the sequencer's state) for
the trial's timeline and the simulator's truth (its impact events) for the verdict. A
verdict is a success or a failure mode; :func:`conclude` makes it final: a trial is void
(never a success) if a setpoint reached the world after its moment, since the world's
physics then differed from the stand's (failure mode "void: setpoint after its moment"), or
if an output went out more than ``WORLD_VOID_S`` (one field period) late (failure mode
"void: world behind real time"), since the pipeline then saw a slower camera than the
stand's. Times are s on the stand's monotonic clock; a trial's timeline counts from its
reset (when the balls hang).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swingstrike.estimation.model import position_sigma_at
from swingstrike.msgs import (BallObservations, ExperimentOutcome, MotionEstimate,
                              SequencerState, SimTruth, StrikePlan)
from swingstrike.msgs.sim_pb2 import ImpactEvent
from swingstrike.sim import WORLD_VOID_S
from swingstrike.wire import OPERATION_CODES, model_from_msg

RELIABLE_SIGMA_M = 0.003   # "reliable prediction": 1-sigma at +5 s under 3 mm


@dataclass
class Trial:
    """One trial's timeline (s from its reset) and outcome."""

    index: int
    seed: int
    operation: str
    success: bool = False
    failure_mode: str = ""
    first_detection_s: float | None = None
    first_prediction_s: float | None = None
    plan_committed_s: float | None = None
    strike_s: float | None = None
    outcome_s: float | None = None
    planned_strike_s: float | None = None
    strike_time_error_s: float | None = None
    strike_position_error_m: float | None = None
    last_refusal: str = ""
    sim_lag_max_s: float = 0.0      # worst lag of the simulated world behind real time (s)
    setpoints_late: int = 0         # setpoints that reached the world after their moment
    events: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Verdict:
    """A trial's outcome: a success, or a failure with its mode (one line)."""

    success: bool
    failure_mode: str = ""


SUCCESS = Verdict(True)


def failure(mode: str) -> Verdict:
    return Verdict(False, mode)


def conclude(trial: Trial, verdict: Verdict) -> Verdict:
    """Make a verdict final (a void trial is never a success; see module docstring) and
    write it into the trial."""
    success, mode = verdict.success, verdict.failure_mode
    void = ""
    if trial.setpoints_late:
        void = f"void: setpoint after its moment ({trial.setpoints_late})"
    elif trial.sim_lag_max_s > WORLD_VOID_S:
        void = f"void: world behind real time ({trial.sim_lag_max_s * 1e3:.0f} ms)"
    if void:
        success = False
        mode = void + (f", else {mode}" if mode else ", else a success")
    trial.success = success
    trial.failure_mode = "" if success else mode
    return Verdict(success, trial.failure_mode)


def timeline_line(trial: Trial) -> str:
    """The concluded trial's log line: verdict, timeline (s from its reset), strike error."""
    fmt = lambda v: "-" if v is None else f"{v:5.2f}"  # noqa: E731
    err = ""
    if trial.strike_time_error_s is not None:
        err = (f", strike error {trial.strike_time_error_s * 1e3:+.1f} ms"
               f" {1e3 * (trial.strike_position_error_m or 0):.1f} mm")
    verdict = "SUCCESS" if trial.success else "FAILURE " + trial.failure_mode
    return (f"trial {trial.index}: {verdict}"
            f" | detect {fmt(trial.first_detection_s)} predict "
            f"{fmt(trial.first_prediction_s)} commit {fmt(trial.plan_committed_s)} "
            f"strike {fmt(trial.strike_s)} outcome {fmt(trial.outcome_s)} s{err}")


def outcome_msg(trial: Trial, t_ns: int) -> ExperimentOutcome:
    """The concluded trial as published on ss/experiment/outcome (unset times as 0)."""
    return ExperimentOutcome(
        t_ns=t_ns, trial=trial.index, operation=OPERATION_CODES[trial.operation],
        success=trial.success, failure_mode=trial.failure_mode,
        first_detection_s=trial.first_detection_s or 0.0,
        first_prediction_s=trial.first_prediction_s or 0.0,
        plan_committed_s=trial.plan_committed_s or 0.0, strike_s=trial.strike_s or 0.0,
        outcome_s=trial.outcome_s, strike_time_error_s=trial.strike_time_error_s or 0.0,
        strike_position_error_m=trial.strike_position_error_m or 0.0)


class TrialJudge:
    """The evidence of one trial, from its reset at ``t_reset_s`` on (see module docstring).

    The ``on_*`` handlers take the pipeline's outputs into the trial's timeline;
    :meth:`on_truth` and :meth:`overdue` return the verdict once the evidence decides it
    (not yet final: see :func:`conclude`), else None. ``ball_radius_m`` is the simulated
    ball's true radius (for the strike's position error); ``seq_event_at_reset`` is the
    sequencer's last event when the trial began, which is not this trial's.
    """

    def __init__(self, trial: Trial, *, t_reset_s: float, ball_radius_m: float,
                 seq_event_at_reset: str = "") -> None:
        self.trial = trial
        self.operation = trial.operation
        self.t_reset_s = t_reset_s
        self.ball_radius_m = ball_radius_m
        self.seq_event_at_reset = seq_event_at_reset
        self.plan: StrikePlan | None = None        # the committed plan
        self.racket_hit_t_s: float | None = None   # the first racket contact (truth)
        self.ball_ball = False                     # ball 1 hit ball 2 after the strike
        self.wrong = ""
        self._setpoints_late_at_start: int | None = None   # the stand's count as it began

    def _since_reset(self, t_ns: int) -> float:
        return t_ns * 1e-9 - self.t_reset_s

    # -- the pipeline's outputs: the timeline ----------------------------------------------
    def on_observations(self, obs: BallObservations) -> None:
        tr = self.trial
        if tr.first_detection_s is not None or obs.exposure_ns * 1e-9 < self.t_reset_s:
            return
        if any(b.found and b.ball == 0 for b in obs.balls):
            tr.first_detection_s = self._since_reset(obs.exposure_ns)

    def on_motion(self, est: MotionEstimate) -> None:
        tr = self.trial
        if tr.first_prediction_s is not None or est.t_ns * 1e-9 < self.t_reset_s:
            return
        for m in est.models:
            if m.ball == 0:
                model = model_from_msg(m)
                if position_sigma_at(model, est.t_ns * 1e-9 + 5.0) < RELIABLE_SIGMA_M:
                    tr.first_prediction_s = self._since_reset(est.t_ns)

    def on_plan(self, plan: StrikePlan) -> None:
        tr = self.trial
        if plan.t_ns * 1e-9 < self.t_reset_s:
            return
        if not plan.feasible:
            tr.last_refusal = plan.refusal
            return
        if plan.committed and tr.plan_committed_s is None:
            tr.plan_committed_s = self._since_reset(plan.t_ns)
            tr.planned_strike_s = plan.strike_time_s - self.t_reset_s
            self.plan = plan

    def on_sequencer(self, st: SequencerState) -> None:
        new = st.last_event != self.seq_event_at_reset
        if new and st.last_event.startswith(("plan refused", "stopped")):
            self.trial.last_refusal = f"sequencer: {st.last_event}"

    # -- the simulator's truth: the verdict --------------------------------------------------
    def on_truth(self, truth: SimTruth) -> Verdict | None:
        """The world's lag and late setpoints, and the verdict its impact events decide."""
        tr = self.trial
        if truth.trial != tr.index:
            return None                 # the stand has not taken this trial's reset yet
        tr.sim_lag_max_s = max(tr.sim_lag_max_s, truth.world_lag_max_s)
        if self._setpoints_late_at_start is None:
            self._setpoints_late_at_start = truth.setpoints_late
        tr.setpoints_late = truth.setpoints_late - self._setpoints_late_at_start
        op = self.operation
        for ev in truth.events:
            tr.events.append(f"{ev.t_s - self.t_reset_s:.3f} {ev.kind} {ev.bodies}")
            bodies = ev.bodies.split("-")
            if ev.kind == "racket-ball":
                if "ball1" not in bodies:
                    return failure("racket hit ball 2")
                if self.plan is None:
                    return failure("unplanned racket contact")
                if self.racket_hit_t_s is None:
                    self._strike(ev)
            elif ev.kind == "ball-ball" and self.racket_hit_t_s is not None:
                self.ball_ball = True
                if op == "ball":
                    return SUCCESS
            elif ev.kind == "ball-string" and self.racket_hit_t_s is not None:
                self.wrong = self.wrong or "hit the other ball's string"
            elif ev.kind == "ball-target":
                if op == "target" and "ball1" in bodies and self.racket_hit_t_s:
                    if not truth.target_standing:
                        return SUCCESS
                elif op == "combo" and "ball2" in bodies and self.ball_ball:
                    if not truth.target_standing:
                        return SUCCESS
        if not truth.target_standing and op in ("target", "combo"):
            # a success keeps the mode too: a void trial reports it after "else"
            return Verdict(self.racket_hit_t_s is not None and (op == "target" or self.ball_ball),
                           "target knocked by the wrong ball")
        return None

    def _strike(self, ev: ImpactEvent) -> None:
        """The first racket contact with ball 1: the strike's time and position errors."""
        tr = self.trial
        self.racket_hit_t_s = ev.t_s
        tr.strike_s = ev.t_s - self.t_reset_s
        if self.plan is not None:
            tr.strike_time_error_s = ev.t_s - self.plan.strike_time_s
            ip = self.plan.impact_point
            # ball 1's centre at the contact: the contact point on the racket
            # plus one radius along the contact normal (racket -> ball)
            r = self.ball_radius_m
            b = (ev.point.x + r * ev.normal.x, ev.point.y + r * ev.normal.y,
                 ev.point.z + r * ev.normal.z)
            tr.strike_position_error_m = float(np.linalg.norm(
                [b[0] - ip.x, b[1] - ip.y, b[2] - ip.z]))

    def overdue(self, now_s: float, *, verdict_after_strike_s: float,
                timeout_s: float) -> Verdict | None:
        """The failure of a trial without a verdict by now: no strike within ``timeout_s``
        of the reset, or a strike that has not succeeded ``verdict_after_strike_s`` after it."""
        after_strike = (self.racket_hit_t_s is not None
                        and now_s - self.racket_hit_t_s > verdict_after_strike_s)
        if not (after_strike or now_s - self.t_reset_s > timeout_s):
            return None
        tr = self.trial
        if self.racket_hit_t_s is None:
            why = tr.last_refusal or ("committed plan not executed" if tr.plan_committed_s
                                      else "")
            return failure("no strike" + (f" ({why})" if why else ""))
        if self.operation == "target":
            return failure("target missed")
        if not self.ball_ball:
            return failure("ball missed")
        return failure("target missed")
