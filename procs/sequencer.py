"""Arm sequencer process: streams the checked setpoints of swingstrike.arm.sequencing.

The logic (the state machine, the limit guard, what is refused and when the arm is stopped)
is ``StrikeSequencer`` in swingstrike/arm/sequencing.py; this process wires it to the bus.
Every ``1/rate_hz`` s it hands the sequencer what arrived and publishes the setpoint it
gives on ss/arm/setpoint (a stream: a setpoint a congested reader cannot take is dropped for
that reader, never held up for the arm); its phase and last event go on ss/sequencer/state
ten times a second. A plan it refuses is a counted rejection. The joint path along the
strike line comes with the committed plan (the planner walked it); it is checked, not
walked again here (only a plan without one, from an older log, is).

Cost: the setpoint path runs 100 times a second, so it refills one reused message and does
not listen to the 100 Hz arm state once it has the first valid one; motion estimates are
noted on arrival (zenoh's thread) and handed over by the next tick instead of waking the
main loop for each.

params: rate_hz (100), stale_estimate_s (0.5), limit_margin (1e-6 relative), stand; declared
with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import sys
import time
from typing import Any

import zenoh

from swingstrike.arm.sequencing import CommittedPlan, StrikeSequencer
from swingstrike.arm.stand_arm import load_arm
from swingstrike.msgs import (ArmSetpoint, ArmState, ExperimentCommand, MotionEstimate,
                              SequencerState, StrikePlan)
from swingstrike.msgs import arm_pb2
from swingstrike.runtime import topics
from swingstrike.runtime.bus import decode
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main

PARAMS = ParamSpec(
    "sequencer",
    Param("rate_hz", float, 100.0, "setpoints per second (the controller's rate), Hz",
          gt=0.0, le=1000.0),
    Param("stale_estimate_s", float, 0.5, "a motion estimate older than this before the "
          "strike has begun stops the motion, s", gt=0.0, le=60.0),
    Param("limit_margin", float, 1e-6, "relative tolerance on the velocity, acceleration "
          "and jerk limits of a setpoint", ge=0.0, le=0.01),
    Param("stand", str, None, "stand TOML (unset: the packaged one)"),
)

PHASES = {"idle": arm_pb2.SEQUENCER_PHASE_IDLE, "wait": arm_pb2.SEQUENCER_PHASE_WAIT,
          "to_p0": arm_pb2.SEQUENCER_PHASE_TO_P0, "hold": arm_pb2.SEQUENCER_PHASE_HOLD,
          "strike": arm_pb2.SEQUENCER_PHASE_STRIKE, "stopping": arm_pb2.SEQUENCER_PHASE_STOPPING,
          "return": arm_pb2.SEQUENCER_PHASE_RETURN, "done": arm_pb2.SEQUENCER_PHASE_STRIKE}



class Sequencer:
    """The sequencer process: a StrikeSequencer (``logic``) on the bus."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        self.logic = StrikeSequencer(load_arm(params["stand"]),
                                     stale_estimate_s=params["stale_estimate_s"],
                                     limit_margin=params["limit_margin"], log=node.log)
        self.period_s = 1.0 / params["rate_hz"]
        self.seq = 0
        # A stream: a setpoint a congested reader (the recorder, say, on a busy core) cannot
        # take is dropped for that reader, 4 ms before the next one; with blocking puts that
        # reader would hold up every setpoint to the arm (measured: 10-40 ms stalls).
        self.sp_pub = node.publisher(topics.SETPOINT, ArmSetpoint,
                                     priority=zenoh.Priority.REAL_TIME, express=True,
                                     drop_when_congested=True)
        self._sp_msg = ArmSetpoint()    # refilled for every setpoint (cheaper than a new one)
        self.state_pub = node.publisher(topics.SEQUENCER, SequencerState)
        # The arm state (100 Hz) is needed once, for where the arm starts: a subscription
        # of this process's own that ends with the first valid state (through the Node it
        # would wake and decode 100 times a second for nothing; see _take_first_arm_state).
        self._first_arm: tuple[float, zenoh.Sample] | None = None
        self._arm_sub: zenoh.Subscriber | None = node.session.declare_subscriber(
            topics.ARM_STATE, self._on_arm_sample)
        node.subscribe(topics.PLAN, StrikePlan, self.on_plan)
        # Motion estimates (25 Hz) only say "the estimator is alive": noted when they
        # arrive, checked at the next tick, without waking the main loop for each.
        self._new_estimate: tuple[float, zenoh.Sample] | None = None
        self._estimate_sub: zenoh.Subscriber | None = node.session.declare_subscriber(
            topics.MOTION, self._on_estimate_sample)
        node.subscribe(topics.COMMAND, ExperimentCommand, self.on_command)
        node.every(self.period_s, self.tick)
        node.every(0.1, self.publish_state)

    # -- inputs ------------------------------------------------------------------------------
    def _on_arm_sample(self, sample: zenoh.Sample) -> None:
        """zenoh's thread: keep the newest arm state and when it came (monotonic s)."""
        self._first_arm = (time.monotonic(), sample)   # the 100 Hz tick takes it

    def _on_estimate_sample(self, sample: zenoh.Sample) -> None:
        """zenoh's thread: keep the newest motion estimate and when it came (monotonic s)."""
        self._new_estimate = (time.monotonic(), sample)

    def _decoded(self, pending: tuple[float, zenoh.Sample] | None, cls: type,
                 key: str) -> tuple[float, Any] | None:
        """Main loop: a sample kept by zenoh's thread, decoded, with its arrival time; a
        malformed one is rejected (None)."""
        if pending is None:
            return None
        received_s, sample = pending
        try:
            return received_s, decode(sample, cls)
        except ValueError as exc:         # MalformedMessage is a ValueError too
            self.node.reject(key, str(exc))
            return None

    def _take_first_arm_state(self) -> None:
        """Main loop: hand the newest arm state over; stop listening once one was valid."""
        pending, self._first_arm = self._first_arm, None
        got = self._decoded(pending, ArmState, topics.ARM_STATE)
        if got is None:
            return
        try:
            self.logic.arm_state(got[1].q, got[0])
        except ValueError as exc:
            self.node.reject(topics.ARM_STATE, str(exc))
            return
        if self.logic.hold is not None and self._arm_sub is not None:
            self._arm_sub.undeclare()
            self._arm_sub = None

    def _take_estimate(self) -> None:
        """Main loop: a valid estimate that arrived since the last tick says when the
        estimator was last heard of (its arrival); a malformed one is rejected."""
        pending, self._new_estimate = self._new_estimate, None
        got = self._decoded(pending, MotionEstimate, topics.MOTION)
        if got is not None:
            self.logic.estimate(got[0])

    def on_command(self, cmd: ExperimentCommand) -> None:
        self.logic.withdraw(cmd.action, time.monotonic())

    def on_plan(self, plan: StrikePlan) -> None:
        if not (plan.feasible and plan.committed):
            return
        why = self.logic.plan(CommittedPlan.of_msg(plan), time.monotonic())
        if why:
            self.node.reject("plan", why)

    # -- output ------------------------------------------------------------------------------
    def tick(self) -> None:
        if self.logic.hold is None:
            self._take_first_arm_state()
        self._take_estimate()
        setpoint = self.logic.step(time.monotonic())
        if setpoint is None:
            return
        t0 = time.monotonic_ns()
        sp = self._sp_msg
        sp.t_ns, sp.seq, sp.plan_id = t0, self.seq, self.logic.plan_id
        sp.q[:], sp.dq[:], sp.ddq[:] = setpoint
        self.sp_pub.put_bytes(sp.SerializeToString(), t0)
        self.seq += 1
        self.node.note_processing(time.monotonic_ns() - t0)

    def publish_state(self) -> None:
        s = self.logic
        self.state_pub.put(SequencerState(t_ns=time.monotonic_ns(), phase=PHASES[s.phase],
                                          plan_id=s.plan_id, last_event=s.event,
                                          plans_rejected=s.plans_rejected))
        self.node.status = s.phase if not s.guard.violations else (
            f"{s.phase}; {s.guard.violations} setpoints withheld")

    def close(self) -> None:
        """Undeclare this process's own subscriptions (before the Node closes its session)."""
        for sub in (self._arm_sub, self._estimate_sub):
            if sub is not None:
                sub.undeclare()
        self._arm_sub = self._estimate_sub = None


def setup(node: Node, params: dict[str, Any]) -> Sequencer:
    return Sequencer(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup))
