"""Experiment control: drives trials on the simulated stand and judges them by its truth.

For each trial: an ss/experiment/command "reset" (operation, seed) makes the stand draw new
initial conditions and every pipeline process start afresh; the pipeline observes, plans
and strikes on its own; this process (an evaluation process: it reads ss/sim/truth) judges
the outcome from the simulator's impact events, prints the trial's timeline and publishes
an ss/experiment/outcome. After the last trial it writes the summary and exits, which ends
the run. The stand reports in every truth message how late its world's outputs went out
(``world_lag_max_s``) and how many setpoints reached it after their moment
(``setpoints_late``). A trial is void (it never counts as a success) if a setpoint came
after its moment, since the world's physics then differed from the stand's (failure mode
"void: setpoint after its moment"), or if an output went out more than ``WORLD_VOID_S``
(one field period) late (failure mode "void: world behind real time"), since the pipeline
then saw a slower camera than the stand's. The summary counts the trials with any output
later than ``WORLD_LATE_S`` (5 ms, "trials_world_late"), the void ones ("trials_void") and
gives the worst lag of the campaign.

params: operation ("target" | "ball" | "combo"), trials (10), seed (1), trial_timeout_s
(15), verdict_after_strike_s (4: a strike that has not succeeded by then has failed),
settle_s (1.5), hang_delay_s (0.1: the command's start_ns, when the stand hangs the
balls, is this long after it is sent; the timeline counts from then), start_delay_s (3),
summary (path of the JSON summary, optional); declared with their ranges in ``PARAMS``
(docs/params.md).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from swingstrike.estimation.model import position_sigma_at
from swingstrike.msgs import (BallObservations, ExperimentCommand, ExperimentOutcome,
                              MotionEstimate, SequencerState, SimTruth, StrikePlan)
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main
from swingstrike.sim import WORLD_LATE_S, WORLD_VOID_S
from swingstrike.sim.config import load_stand_config
from swingstrike.wire import OPERATION_CODES, model_from_msg

RELIABLE_SIGMA_M = 0.003   # "reliable prediction": 1-sigma at +5 s under 3 mm
#: A trial during which the simulated world sent an output this much after its due time (s)
#: did not run in real time: it is void (never a success) and counted in the summary.
SIM_BEHIND_S = WORLD_LATE_S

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
)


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


class Experiment:
    """Runs the trials (see module docstring)."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        op = params["operation"]
        if op not in OPERATION_CODES:
            raise ValueError(f"operation must be one of {', '.join(OPERATION_CODES)}, got {op!r}")
        self.operation = op
        self.n_trials = params["trials"]
        if self.n_trials < 1:
            raise ValueError("trials must be at least 1")
        self.seed = params["seed"]
        self.timeout_s = params["trial_timeout_s"]
        self.settle_s = params["settle_s"]
        self.hang_delay_s = params["hang_delay_s"]
        self.verdict_s = params["verdict_after_strike_s"]
        self.summary_path = Path(params["summary"]) if params["summary"] else None
        # evaluation may read the simulated world's description (the ball's true radius)
        self.ball_radius_m = load_stand_config(None).balls[0].radius_m
        self.cmd_pub = node.publisher(topics.COMMAND, ExperimentCommand)
        self.out_pub = node.publisher(topics.OUTCOME, ExperimentOutcome)
        node.subscribe(topics.TRUTH, SimTruth, self.on_truth)
        node.subscribe(topics.OBSERVATIONS, BallObservations, self.on_observations)
        node.subscribe(topics.MOTION, MotionEstimate, self.on_motion, keep="latest")
        node.subscribe(topics.PLAN, StrikePlan, self.on_plan)
        node.subscribe(topics.SEQUENCER, SequencerState, self.on_sequencer, keep="latest")
        self.trials: list[Trial] = []
        self._seq_event = ""
        self._seq_event_at_reset = ""
        self._setpoints_late_at_start: int | None = None   # the stand's count as a trial began
        self.current: Trial | None = None
        self.t_reset = 0.0
        self.t_done: float | None = None
        self.plan: StrikePlan | None = None
        self.strike_event: Any = None
        self.racket_hit_t: float | None = None
        self.ball_ball = False
        self.wrong = ""
        self.last_truth: SimTruth | None = None
        self.start_after = time.monotonic() + params["start_delay_s"]
        node.every(0.05, self.tick)

    # -- trial control -----------------------------------------------------------------------
    def _start_trial(self) -> None:
        k = len(self.trials)
        seed = self.seed + k
        self.current = Trial(index=k + 1, seed=seed, operation=self.operation)
        self.trials.append(self.current)
        # the balls hang hang_delay_s after the command: every process then knows exactly
        # which fields belong to the new trial; its timeline counts from then
        sent_ns = time.monotonic_ns()
        start_ns = sent_ns + int(self.hang_delay_s * 1e9)
        self.t_reset = start_ns * 1e-9
        self._seq_event_at_reset = self._seq_event
        self._setpoints_late_at_start = None
        self.t_done = None
        self.plan = None
        self.racket_hit_t = None
        self.ball_ball = False
        self.wrong = ""
        self.cmd_pub.put(ExperimentCommand(t_ns=sent_ns, trial=k + 1,
                                           operation=OPERATION_CODES[self.operation], seed=seed,
                                           action="reset", start_ns=start_ns))
        self.node.log("info", f"trial {k + 1}/{self.n_trials}: {self.operation}, seed {seed}")

    def _finish(self, success: bool, mode: str) -> None:
        tr = self.current
        if tr is None or self.t_done is not None:
            return
        void = ""
        if tr.setpoints_late:
            void = f"void: setpoint after its moment ({tr.setpoints_late})"
        elif tr.sim_lag_max_s > WORLD_VOID_S:
            void = f"void: world behind real time ({tr.sim_lag_max_s * 1e3:.0f} ms)"
        if void:
            success = False
            mode = void + (f", else {mode}" if mode else ", else a success")
        tr.success = success
        tr.failure_mode = "" if success else mode
        tr.outcome_s = time.monotonic() - self.t_reset
        self.t_done = time.monotonic()
        fmt = lambda v: "-" if v is None else f"{v:5.2f}"  # noqa: E731
        err = ""
        if tr.strike_time_error_s is not None:
            err = (f", strike error {tr.strike_time_error_s * 1e3:+.1f} ms"
                   f" {1e3 * (tr.strike_position_error_m or 0):.1f} mm")
        self.node.log("info", f"trial {tr.index}: {'SUCCESS' if success else 'FAILURE ' + mode}"
                              f" | detect {fmt(tr.first_detection_s)} predict "
                              f"{fmt(tr.first_prediction_s)} commit {fmt(tr.plan_committed_s)} "
                              f"strike {fmt(tr.strike_s)} outcome {fmt(tr.outcome_s)} s{err}")
        self.out_pub.put(ExperimentOutcome(
            t_ns=time.monotonic_ns(), trial=tr.index, operation=OPERATION_CODES[self.operation],
            success=success, failure_mode=tr.failure_mode,
            first_detection_s=tr.first_detection_s or 0.0,
            first_prediction_s=tr.first_prediction_s or 0.0,
            plan_committed_s=tr.plan_committed_s or 0.0, strike_s=tr.strike_s or 0.0,
            outcome_s=tr.outcome_s, strike_time_error_s=tr.strike_time_error_s or 0.0,
            strike_position_error_m=tr.strike_position_error_m or 0.0))

    def tick(self) -> None:
        now = time.monotonic()
        if self.current is None:
            if now >= self.start_after:
                self._start_trial()
            return
        if self.t_done is None:
            after_strike = self.racket_hit_t is not None and now - self.racket_hit_t > self.verdict_s
            if after_strike or now - self.t_reset > self.timeout_s:
                tr = self.current
                if self.racket_hit_t is None:
                    why = tr.last_refusal or ("committed plan not executed" if tr.plan_committed_s
                                              else "")
                    self._finish(False, "no strike" + (f" ({why})" if why else ""))
                elif self.operation == "target":
                    self._finish(False, "target missed")
                elif not self.ball_ball:
                    self._finish(False, "ball missed")
                else:
                    self._finish(False, "target missed")
            return
        if now - self.t_done >= self.settle_s:
            if len(self.trials) >= self.n_trials:
                self.write_summary()
                self.node.stop()
                return
            self._start_trial()

    # -- evidence ----------------------------------------------------------------------------
    def _since_reset(self, t_ns: int) -> float:
        return t_ns * 1e-9 - self.t_reset

    def on_observations(self, obs: BallObservations) -> None:
        tr = self.current
        if tr is None or tr.first_detection_s is not None or obs.exposure_ns * 1e-9 < self.t_reset:
            return
        if any(b.found and b.ball == 0 for b in obs.balls):
            tr.first_detection_s = self._since_reset(obs.exposure_ns)

    def on_motion(self, est: MotionEstimate) -> None:
        tr = self.current
        if tr is None or tr.first_prediction_s is not None or est.t_ns * 1e-9 < self.t_reset:
            return
        for m in est.models:
            if m.ball == 0:
                model = model_from_msg(m)
                if position_sigma_at(model, est.t_ns * 1e-9 + 5.0) < RELIABLE_SIGMA_M:
                    tr.first_prediction_s = self._since_reset(est.t_ns)

    def on_plan(self, plan: StrikePlan) -> None:
        tr = self.current
        if tr is None or plan.t_ns * 1e-9 < self.t_reset:
            return
        if not plan.feasible:
            tr.last_refusal = plan.refusal
            return
        if plan.committed and tr.plan_committed_s is None:
            tr.plan_committed_s = self._since_reset(plan.t_ns)
            tr.planned_strike_s = plan.strike_time_s - self.t_reset
            self.plan = plan

    def on_sequencer(self, st: SequencerState) -> None:
        tr = self.current
        new = st.last_event != self._seq_event_at_reset
        self._seq_event = st.last_event
        if tr is not None and new and st.last_event.startswith(("plan refused", "stopped")):
            tr.last_refusal = f"sequencer: {st.last_event}"

    def on_truth(self, truth: SimTruth) -> None:
        self.last_truth = truth
        tr = self.current
        if tr is None or self.t_done is not None or truth.trial != tr.index:
            return                      # the stand has not taken this trial's reset yet
        tr.sim_lag_max_s = max(tr.sim_lag_max_s, truth.world_lag_max_s)
        if self._setpoints_late_at_start is None:
            self._setpoints_late_at_start = truth.setpoints_late
        tr.setpoints_late = truth.setpoints_late - self._setpoints_late_at_start
        for ev in truth.events:
            tr.events.append(f"{ev.t_s - self.t_reset:.3f} {ev.kind} {ev.bodies}")
            bodies = ev.bodies.split("-")
            if ev.kind == "racket-ball":
                if "ball1" not in bodies:
                    self._finish(False, "racket hit ball 2")
                    return
                if self.plan is None:
                    self._finish(False, "unplanned racket contact")
                    return
                if self.racket_hit_t is None:
                    self.racket_hit_t = ev.t_s
                    tr.strike_s = ev.t_s - self.t_reset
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
            elif ev.kind == "ball-ball" and self.racket_hit_t is not None:
                self.ball_ball = True
                if self.operation == "ball":
                    self._finish(True, "")
                    return
            elif ev.kind == "ball-string" and self.racket_hit_t is not None:
                self.wrong = self.wrong or "hit the other ball's string"
            elif ev.kind == "ball-target":
                if self.operation == "target" and "ball1" in bodies and self.racket_hit_t:
                    if not truth.target_standing:
                        self._finish(True, "")
                        return
                elif self.operation == "combo" and "ball2" in bodies and self.ball_ball:
                    if not truth.target_standing:
                        self._finish(True, "")
                        return
        if not truth.target_standing and self.operation in ("target", "combo") and self.t_done is None:
            self._finish(self.racket_hit_t is not None and (self.operation == "target" or self.ball_ball),
                         "target knocked by the wrong ball")

    # -- summary -------------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        done = [t for t in self.trials if t.outcome_s is not None]
        succ = [t for t in done if t.success]
        modes: dict[str, int] = {}
        for t in done:
            if not t.success:
                key = t.failure_mode.split(" (")[0]
                modes[key] = modes.get(key, 0) + 1
        te = [t.strike_time_error_s for t in done if t.strike_time_error_s is not None]
        pe = [t.strike_position_error_m for t in done if t.strike_position_error_m is not None]

        def stats(v: list[float]) -> dict[str, float] | None:
            if not v:
                return None
            a = np.asarray(v)
            return {"n": len(a), "mean": float(a.mean()), "std": float(a.std()),
                    "p50": float(np.median(a)), "max_abs": float(np.abs(a).max())}

        lags = [t.sim_lag_max_s for t in done]
        return {"operation": self.operation, "trials": len(done), "successes": len(succ),
                "success_rate": len(succ) / len(done) if done else 0.0,
                "failures_by_mode": modes, "seed": self.seed,
                "trials_world_late": sum(lag > SIM_BEHIND_S for lag in lags),
                "trials_void": sum(t.failure_mode.startswith("void:") for t in done),
                "setpoints_late": sum(t.setpoints_late for t in done),
                "world_lag_max_s": max(lags, default=0.0),
                "strike_time_error_s": stats(te), "strike_position_error_m": stats(pe),
                "per_trial": [asdict(t) for t in done]}

    def write_summary(self) -> None:
        s = self.summary()
        late, void = s["trials_world_late"], s["trials_void"]
        self.node.log("error" if void else "info",
                      f"{s['operation']}: {s['successes']}/{s['trials']} succeeded "
                      f"({100 * s['success_rate']:.0f}%); failures {s['failures_by_mode']}; "
                      f"simulated world at worst {s['world_lag_max_s'] * 1e3:.1f} ms behind real "
                      f"time, {late} trial(s) with an output more than "
                      f"{SIM_BEHIND_S * 1e3:.0f} ms late"
                      + (f", {void} trial(s) VOID (world behind by more than "
                         f"{WORLD_VOID_S * 1e3:.0f} ms or a setpoint after its moment)"
                         if void else ""))
        if self.summary_path is not None:
            self.summary_path.parent.mkdir(parents=True, exist_ok=True)
            self.summary_path.write_text(json.dumps(s, indent=2))
            self.node.log("info", f"summary written to {self.summary_path}")


EVALUATION = True   # reads the simulator's truth: evaluation, not pipeline


def setup(node: Node, params: dict[str, Any]) -> Experiment:
    return Experiment(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup, evaluation=True))
