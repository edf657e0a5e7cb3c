"""Planner: strike plans for the commanded operation from the balls' motion models.

On every motion estimate it plans the earliest feasible strike (paper sections 5 and 6,
swingstrike.planning) and publishes it on ss/planner/plan with everything needed to check
it, or a refusal with its reason. It re-plans as the estimate improves until the plan's
commit time (when the arm must leave for P0); from then on the plan is ``committed`` and
does not change, and carries the joint path of its strike line (walked once, here, so the
sequencer does not walk it again). One strike per trial: a new ss/experiment/command
"reset" starts the next.

Clock: with ``clock = "live"`` (the default) it plans from max(the estimate's time, now),
since an estimate may have waited in the queue, and withdraws a plan that its own planning
made too late (the arm would leave for P0 after t_s - tau1 - margin/2): the root is
remembered as too late and the next call plans the next one. With ``clock = "data"`` (what
``swingstrike replay --replace`` uses) it plans from the estimate's own time only, so a
replayed log plans the same as the run.

Arm state: the planner times the approach from where the arm rests, so it looks at every
arm state (100 Hz) for the newest one at rest. Those states wait in a zenoh ring buffer
(``ARM_STATE_BUFFER`` of them, the newest kept) and are read in a batch before each plan
and every ``arm_state_poll_s``; through the Node each of them would wake the main loop and
be decoded on its own, which cost most of the planner's CPU while it only observed.

params: operation ("" = wait for an experiment command; or "target" | "ball" | "combo"),
stand (stand TOML, default the packaged one), margin_s, horizon_s, target_arrival_speed_m_s
(the speed the struck ball should still have at the target, m/s), clock ("live" | "data"),
arm_state_poll_s (0.1: how often buffered arm states are read when no estimate comes);
declared with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace
from typing import Any

import numpy as np
import zenoh

from swingstrike.arm.stand_arm import arm_of
from swingstrike.msgs import ArmState, ExperimentCommand, MotionEstimate, StrikePlan
from swingstrike.planning.config import PlannerConfig
from swingstrike.planning.geometry import StandGeometry
from swingstrike.planning.plan import Plan
from swingstrike.planning.plan_message import plan_msg
from swingstrike.planning.planner import StrikePlanner
from swingstrike.refusal import Refusal, RefusalReason
from swingstrike.runtime import topics
from swingstrike.runtime.bus import decode
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec, field_default
from swingstrike.runtime.process import process_main
from swingstrike.stand import load_stand
from swingstrike.runtime.trial import TrialGate
from swingstrike.wire import OPERATION_CODES, OPERATION_NAMES, model_from_msg


ARM_STATE_BUFFER = 64      # arm states kept between reads: 0.64 s at the arm's 100 Hz
ARM_STATE_POLL_S = 0.1     # read them at least this often (s), planning or not
AT_REST_RAD_S = 1e-3       # |dq| below this counts as at rest (rad/s)

#: PlannerConfig fields a param overrides (their defaults are the config's).
CONFIG_KEYS = ("margin_s", "horizon_s", "target_arrival_speed_m_s")

PARAMS = ParamSpec(
    "planner",
    Param("operation", str, "", "\"\": wait for an experiment command; or the operation to "
          "plan from the start", choices=("", *OPERATION_CODES)),
    Param("stand", str, None, "stand TOML (unset: the packaged one)"),
    Param("margin_s", float, field_default(PlannerConfig, "margin_s"),
          "time margin in the strike's budget, s", ge=0.0, le=5.0),
    Param("horizon_s", float, field_default(PlannerConfig, "horizon_s"),
          "strike times are looked for this far ahead, s", gt=0.0, le=60.0),
    Param("target_arrival_speed_m_s", float,
          field_default(PlannerConfig, "target_arrival_speed_m_s"),
          "the speed the struck ball should still have at the target, m/s", ge=0.0, le=10.0),
    Param("clock", str, "live", "\"live\": plan from max(estimate time, now); \"data\": from "
          "the estimate's time only (replay --replace)", choices=("live", "data")),
    Param("arm_state_poll_s", float, ARM_STATE_POLL_S, "read the buffered arm states at least "
          "this often, s", gt=0.0, le=10.0),
)


class PlannerProcess:
    """Wires swingstrike.planning.StrikePlanner to the bus."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        stand = load_stand(params["stand"])
        cfg = replace(PlannerConfig(impact=stand.impacts),
                      **{key: params[key] for key in CONFIG_KEYS})
        self.arm = arm_of(stand)
        self.planner = StrikePlanner(cfg, self.arm, StandGeometry.from_description(stand))
        op = params["operation"]
        self.operation = op or None
        self.gate = TrialGate()
        self.live_clock = params["clock"] == "live"
        self.q_current: np.ndarray | None = None
        self.committed: Plan | None = None
        self.done = False
        self._last_refusal = ""
        self.pub = node.publisher(topics.PLAN, StrikePlan,
                                  priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)
        node.subscribe(topics.COMMAND, ExperimentCommand, self.on_command)
        self._arm_states: zenoh.Subscriber | None = node.session.declare_subscriber(
            topics.ARM_STATE, zenoh.handlers.RingChannel(ARM_STATE_BUFFER))
        node.every(params["arm_state_poll_s"], self.read_arm_states)
        node.subscribe(topics.MOTION, MotionEstimate, self.on_motion, keep="latest",
                       time_of=lambda m: m.t_ns)
        node.status = "waiting for an operation" if self.operation is None else "ok"

    def on_command(self, cmd: ExperimentCommand) -> None:
        if cmd.action != "reset":
            return
        op = OPERATION_NAMES.get(cmd.operation)
        if op is None:
            raise ValueError(f"experiment command with no operation ({cmd.operation})")
        self.operation = op
        self.planner.reset()
        self.committed, self.done, self._last_refusal = None, False, ""
        self.gate.reset(cmd)
        self.node.status = f"trial {cmd.trial}: {op}"

    def read_arm_states(self) -> None:
        """Hand every arm state buffered since the last read to on_arm, oldest first."""
        if self._arm_states is None:
            return
        while (sample := self._arm_states.try_recv()) is not None:
            try:
                self.on_arm(decode(sample, ArmState))
            except ValueError as exc:       # MalformedMessage is a ValueError too
                self.node.reject(topics.ARM_STATE, str(exc))

    def on_arm(self, state: ArmState) -> None:
        # checked on the message's floats, without arrays: this runs for every arm state
        q, dq = state.q, state.dq
        if len(q) != 6 or not all(map(math.isfinite, q)):
            raise ValueError("arm state is not 6 finite joint angles")
        # the planner times the approach from rest: take the pose the arm rests in
        if self.q_current is None or (len(dq) == 6 and math.hypot(*dq) < AT_REST_RAD_S):
            self.q_current = np.array(q, dtype=float)

    def close(self) -> None:
        if self._arm_states is not None:
            self._arm_states.undeclare()
            self._arm_states = None

    def on_motion(self, est: MotionEstimate) -> None:
        if self.operation is None or self.done:
            return
        self.read_arm_states()              # plan from the newest pose at rest
        if self.q_current is None:
            return
        if not self.gate.admits(est.t_ns):
            return
        t_now = est.t_ns * 1e-9
        if self.live_clock:
            # plan from now, not from the estimate's time: the estimate waited in the queue
            t_now = max(t_now, time.monotonic())
        if self.committed is not None:
            if t_now > self.committed.t_s:
                self.done = True          # struck (or missed): one strike per trial
            return
        models: list[Any] = [None, None]
        for m in est.models:
            if m.ball < 2:
                models[m.ball] = model_from_msg(m)
        t0 = time.perf_counter_ns()
        result = self.planner.plan(models, self.operation, t_now, self.q_current)
        planning_us = (time.perf_counter_ns() - t0) / 1e3
        self.node.note_processing(int(planning_us * 1e3))
        if isinstance(result, Plan) and self.live_clock:
            late = time.monotonic() - (result.t_s - result.tau1_s - 0.5 * self.planner.config.margin_s)
            if late > 0.0:
                # planning itself took the time the arm needed (a loaded machine): this
                # root is lost; the next call plans the next one
                why = (f"too late: planning took {planning_us / 1e3:.0f} ms, the arm would "
                       f"leave {late * 1e3:.0f} ms late")
                self.planner.withdraw(result, why)
                result = Refusal(RefusalReason.TOO_LATE, why)
        if isinstance(result, Plan):
            committed = t_now >= self.planner.commit_time_s(result)
            if committed:
                result = self.planner.commit(result)    # walks the strike line once
                self.committed = result
                self.node.log("info", f"plan {result.plan_id} committed: strike at "
                                      f"t_s = {result.t_s:.3f} ({result.t_s - t_now:.2f} s ahead), "
                                      f"{result.racket_speed_m_s:.2f} m/s")
            self.pub.put(plan_msg(result, est.t_ns, committed, planning_us, self.gate.trial or 0), est.t_ns)
        else:
            reason = f"{result.reason.value}: {result.detail}" if result.detail else str(result.reason.value)
            if reason != self._last_refusal:
                self.node.log("info", f"no plan: {reason}")
                self._last_refusal = reason
            self.pub.put(StrikePlan(t_ns=est.t_ns, feasible=False, refusal=reason,
                                    operation=OPERATION_CODES[self.operation], planning_us=planning_us,
                                    trial=self.gate.trial or 0), est.t_ns)


def setup(node: Node, params: dict[str, Any]) -> PlannerProcess:
    return PlannerProcess(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup))
