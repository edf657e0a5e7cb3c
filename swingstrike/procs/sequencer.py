"""Arm sequencer: turns a committed strike plan into jerk-limited setpoints, safely.

It streams joint setpoints on ss/arm/setpoint at the controller's rate, always (holding
when idle, so the controller's watchdog stays quiet). A committed feasible plan becomes a
ruckig motion (swingstrike.arm.strike_trajectory): wait tau2, go to P0, hold, strike along
the line through the impact point at the planned speed exactly at t_s, stop at P1; the
controller's command latency is compensated by sending each setpoint ``command_lead_s``
early. Afterwards it returns to the ready pose.

Safety: every setpoint is checked against the position, velocity, acceleration and jerk
limits before it is sent; one that is not (or NaN) is never sent, and the arm is brought to
rest within limits instead. The motion is also stopped when the plan is withdrawn (an
experiment reset) or when the motion estimate goes stale before the strike has begun. A
plan with NaN or outside the limits is refused, not moved. The arm state is read until the
first valid one (where the arm starts: it then holds there and returns to the ready pose);
invalid ones before it are rejected. From then on the sequencer knows what it sent.

Cost: the setpoint path runs 100 times a second, so it works on plain floats (the limit
check, the message) rather than 6-element numpy arrays, refills one reused message, and
does not listen to the 100 Hz arm state it no longer needs; motion estimates are noted on
arrival and checked by the next tick instead of waking the main loop for each.

params: rate_hz (100), stale_estimate_s (0.5), limit_margin (1e-6 relative), stand; declared
with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import zenoh

from swingstrike.arm.puma560 import Puma560
from swingstrike.arm.stand_arm import load_arm
from swingstrike.arm.strike_trajectory import (JointState, JointTrajectory, Refusal,
                                               StrikeMotion, StrikeTrajectoryConfig,
                                               approach_trajectory,
                                               plan_strike_motion, stop_motion)
from swingstrike.arm.stand_arm import ready_configuration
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


Joints = list[float]
"""Six joint values as plain floats (rad, rad/s or rad/s^2): what the 100 Hz tick works on.

Six-element numpy arrays cost more per operation than the arithmetic they do (each
comparison, reduction or copy is a few microseconds); the tick checks and sends plain
floats, which are the same IEEE doubles, so every setpoint and every check is unchanged."""

ZERO_JOINTS: Joints = [0.0] * 6


def _joints(v: np.ndarray | Sequence[float]) -> Joints | None:
    """``v`` as six plain floats (a list is taken as it is, not copied), or None when it
    is not six numbers."""
    if isinstance(v, np.ndarray):
        return v.tolist() if v.shape == (6,) else None
    if len(v) != 6:
        return None
    return v if isinstance(v, list) else [float(x) for x in v]


class LimitGuard:
    """Checks every setpoint against the arm's limits (jerk from consecutive setpoints).

    The check runs on plain floats (see ``Joints``); the limits are kept as arrays too
    (``q_min``, ``q_max``, ``v``, ``a``, ``j``) for whoever reads them.
    """

    def __init__(self, arm: Puma560, margin: float = 1e-6) -> None:
        lim = arm.limits
        k = 1.0 + margin
        self.q_min, self.q_max = lim.q_min, lim.q_max
        self.v, self.a, self.j = lim.dq_max * k, lim.ddq_max * k, lim.dddq_max * k
        self._q_lo_rad: Joints = (self.q_min - 1e-9).tolist()
        self._q_hi_rad: Joints = (self.q_max + 1e-9).tolist()
        self._v_rad_s: Joints = self.v.tolist()
        self._a_rad_s2: Joints = self.a.tolist()
        # 1.5: the finite difference of a jerk-limited profile sampled at the streaming
        # period overestimates the jerk across segment switches.
        self._j_fd_rad_s3: Joints = (self.j * 1.5).tolist()
        self._prev: tuple[float, Joints] | None = None
        self._passed: tuple[Joints, Joints, Joints] | None = None     # last check that passed
        self._accepted: tuple[Joints, Joints, Joints] | None = None   # last setpoint sent
        self.violations = 0

    def check(self, t_s: float, q: np.ndarray | Sequence[float],
              dq: np.ndarray | Sequence[float], ddq: np.ndarray | Sequence[float]) -> str:
        """'' when the setpoint (at time t_s, s) is within every limit, else what is wrong."""
        checked: list[Joints] = []
        for name, v in (("q", q), ("dq", dq), ("ddq", ddq)):
            values = _joints(v)
            if values is None or not all(map(math.isfinite, values)):
                return f"{name} is not 6 finite numbers"
            checked.append(values)
        q_rad, dq_rad_s, ddq_rad_s2 = checked
        if self._accepted is not None and (q_rad, dq_rad_s, ddq_rad_s2) == self._accepted:
            # the very setpoint sent last (holding): it passed every check then, and its
            # jerk against it is 0; a NaN never compares equal, so it cannot slip through
            self._passed = self._accepted
            return ""
        if any(x < lo or x > hi for x, lo, hi in zip(q_rad, self._q_lo_rad, self._q_hi_rad)):
            return "position outside the joint limits"
        if any(abs(x) > m for x, m in zip(dq_rad_s, self._v_rad_s)):
            return "velocity beyond the limit"
        if any(abs(x) > m for x, m in zip(ddq_rad_s2, self._a_rad_s2)):
            return "acceleration beyond the limit"
        if self._prev is not None:
            t_prev_s, ddq_prev = self._prev
            dt_s = t_s - t_prev_s
            if dt_s > 1e-4 and any(abs(x - p) / dt_s > m for x, p, m in
                                   zip(ddq_rad_s2, ddq_prev, self._j_fd_rad_s3)):
                return "jerk beyond the limit"
        self._passed = (q_rad, dq_rad_s, ddq_rad_s2)
        return ""

    def accept(self, t_s: float, ddq: np.ndarray | Sequence[float]) -> None:
        """Remember the accelerations sent at t_s (s) for the next jerk check (and the
        setpoint that passed the last check as the one sent)."""
        values = _joints(ddq)
        if values is None:
            raise ValueError("accept: ddq is not 6 numbers")
        self._prev = (t_s, list(values))
        passed = self._passed
        self._accepted = (None if passed is None or passed[2] != values else
                          (list(passed[0]), list(passed[1]), list(passed[2])))


class Sequencer:
    """The sequencer's state machine (see module docstring)."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        self.arm = load_arm(params["stand"])
        self.cfg = StrikeTrajectoryConfig()
        self.lead_s = self.cfg.command_lead_s
        self.period_s = 1.0 / params["rate_hz"]
        self.stale_s = params["stale_estimate_s"]
        self.guard = LimitGuard(self.arm, params["limit_margin"])
        self.home = ready_configuration(self.arm)
        self.phase = "idle"
        self.motion: StrikeMotion | None = None
        self.trajectory: JointTrajectory | None = None     # return or stop
        self._hold: np.ndarray | None = None                # what idle streams (rad)
        self._hold_joints: Joints = []                       # the same as plain floats
        self.last_sent: tuple[Joints, Joints, Joints] | None = None
        self.plan_id = 0
        self.executed: set[tuple[int, int]] = set()
        self.trial = 0
        self.last_estimate_s = -math.inf
        self.plans_rejected = 0
        self.event = "started"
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

    @property
    def hold(self) -> np.ndarray | None:
        """The joint angles (rad) streamed while idle, None before the first arm state."""
        return self._hold

    @hold.setter
    def hold(self, q: np.ndarray | None) -> None:
        self._hold = q
        self._hold_joints = [] if q is None else q.tolist()

    # -- inputs ------------------------------------------------------------------------------
    def _on_arm_sample(self, sample: zenoh.Sample) -> None:
        """zenoh's thread: keep the newest arm state and when it came (monotonic s)."""
        self._first_arm = (time.monotonic(), sample)   # the 100 Hz tick takes it

    def _handle_pending(self, pending: tuple[float, zenoh.Sample] | None, cls: type,
                        handler: Any, key: str) -> bool:
        """Main loop: decode a sample kept by zenoh's thread (with its arrival time) and hand
        it to ``handler``; a malformed or invalid one is rejected. True when handled."""
        if pending is None:
            return False
        received_s, sample = pending
        try:
            handler(decode(sample, cls), received_s)
        except ValueError as exc:         # MalformedMessage is a ValueError too
            self.node.reject(key, str(exc))
            return False
        return True

    def _take_first_arm_state(self) -> None:
        """Main loop: hand the newest arm state to on_arm; stop listening once one was valid."""
        pending, self._first_arm = self._first_arm, None
        if not self._handle_pending(pending, ArmState, self.on_arm, topics.ARM_STATE):
            return
        if self.hold is not None and self._arm_sub is not None:
            self._arm_sub.undeclare()
            self._arm_sub = None

    def on_arm(self, state: ArmState, received_s: float | None = None) -> None:
        """The arm's state (received at ``received_s``, monotonic s): the first valid one
        sets where the arm holds and starts the return to the ready pose."""
        q = np.asarray(state.q, dtype=float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError("arm state is not 6 finite joint angles")
        if self.hold is None:
            self.hold = np.clip(q, self.arm.limits.q_min, self.arm.limits.q_max)
            self._go_to(self.home, "return to the ready pose", received_s)

    def _on_estimate_sample(self, sample: zenoh.Sample) -> None:
        """zenoh's thread: keep the newest motion estimate and when it came (monotonic s)."""
        self._new_estimate = (time.monotonic(), sample)

    def _take_estimate(self) -> None:
        """Main loop: a valid estimate that arrived since the last tick refreshes the time
        of the last estimate (its arrival); a malformed one is rejected."""
        pending, self._new_estimate = self._new_estimate, None
        self._handle_pending(pending, MotionEstimate, self.on_motion, topics.MOTION)

    def on_motion(self, est: MotionEstimate, received_s: float | None = None) -> None:
        """A motion estimate received at ``received_s`` (monotonic s; default now)."""
        self.last_estimate_s = time.monotonic() if received_s is None else received_s

    def on_command(self, cmd: ExperimentCommand) -> None:
        if cmd.action in ("reset", "abort"):
            self.trial = cmd.trial
            if self.phase in ("wait", "to_p0", "hold", "strike"):
                self.abort(f"plan withdrawn ({cmd.action})")

    def refuse(self, why: str) -> None:
        self.plans_rejected += 1
        self.event = f"plan refused: {why}"
        self.node.reject("plan", why)

    def on_plan(self, plan: StrikePlan) -> None:
        if not (plan.feasible and plan.committed):
            return
        key = (plan.trial, plan.plan_id)
        if key in self.executed:
            return
        if self.phase not in ("idle", "return") or self.hold is None:
            if self.phase in ("wait", "to_p0", "hold", "strike") and plan.plan_id != self.plan_id:
                self.abort("a different plan arrived while executing")
            return
        self.executed.add(key)
        qs = [np.asarray(v, dtype=float) for v in (plan.q_p0, plan.q_impact, plan.q_p1)]
        scalars = (plan.strike_time_s, plan.racket_speed_m_s)
        if any(q.shape != (6,) or not np.all(np.isfinite(q)) for q in qs) or not all(
                math.isfinite(x) for x in scalars):
            self.refuse("NaN or malformed joint configurations in the plan")
            return
        if any(not self.arm.within_limits(q) for q in qs):
            self.refuse("a plan configuration is outside the joint limits")
            return
        now = time.monotonic()
        start = self._start_state(now)
        if start is None:
            self.refuse("the arm is still moving back; too late for this plan")
            return
        result = plan_strike_motion(self.arm, self.cfg, t_now_s=now, start=start,
                                    q_p0=qs[0], q_impact=qs[1], q_p1=qs[2],
                                    t_strike_s=plan.strike_time_s, speed_m_s=plan.racket_speed_m_s)
        if isinstance(result, Refusal):
            self.refuse(f"{result.reason.value}: {result.detail}")
            return
        self.motion = result
        self.trajectory = None
        self.plan_id = plan.plan_id
        self.phase = "wait"
        self.event = (f"executing plan {plan.plan_id}: tau1 {result.tau1_s:.3f} s, "
                      f"tau2 {result.tau2_s:.3f} s, line deviation {result.line_deviation_m * 1e3:.2f} mm")
        self.node.log("info", self.event)

    def _start_state(self, now: float) -> JointState | None:
        """Where the arm will be when new setpoints act (it must be at rest)."""
        if self.phase == "return" and self.trajectory is not None:
            q, dq, ddq = self.trajectory.sample(now + self.lead_s)
            if np.linalg.norm(dq) > 1e-6:
                return None
            return JointState.at_rest(now + self.lead_s, q)
        return JointState.at_rest(now + self.lead_s, self.hold)

    # -- motion ------------------------------------------------------------------------------
    def _go_to(self, q_target: np.ndarray, why: str, t_now_s: float | None = None) -> None:
        """Move from the hold to rest at q_target, starting at t_now_s (default now) + lead."""
        now = time.monotonic() if t_now_s is None else t_now_s
        start = JointState.at_rest(now + self.lead_s, self.hold)
        traj = approach_trajectory(start, q_target, self.arm.limits, 0.5)
        if isinstance(traj, Refusal):
            self.node.log("warning", f"cannot {why}: {traj.detail}")
            return
        self.trajectory = JointTrajectory(start.t_s, traj)
        self.phase = "return"
        self.event = why

    def abort(self, why: str) -> None:
        """Bring the arm to rest within limits from where it is being sent."""
        now = time.monotonic()
        if self.last_sent is None:
            self.phase = "idle"
            return
        q, dq, ddq = (np.array(v, dtype=float) for v in self.last_sent)
        traj = stop_motion(JointState(t_s=now + self.lead_s, q=q, dq=dq, ddq=ddq),
                           self.arm.limits, 0.9)
        self.motion = None
        if isinstance(traj, Refusal):
            self.trajectory = None
            self.phase = "idle"
            self.hold = q
        else:
            self.trajectory = traj
            self.phase = "stopping"
        self.event = f"stopped: {why}"
        self.node.log("warning", self.event)

    def _wanted(self, now: float) -> tuple[Joints, Joints, Joints] | None:
        """The setpoint (q, dq, ddq) to send at ``now`` (s), as plain floats."""
        t_arm = now + self.lead_s
        if self.motion is not None:
            phase = self.motion.phase(t_arm)
            if phase == "done":
                self.hold = self.motion.q_p1.copy()
                self.motion = None
                self.event = "strike done"
                self._go_to(self.home, "return to the ready pose")
                return self._wanted(now)
            self.phase = phase
            q, dq, ddq = self.motion.setpoint(now)
            return q.tolist(), dq.tolist(), ddq.tolist()
        if self.trajectory is not None:
            q_rad, dq_rad_s, ddq_rad_s2 = self.trajectory.sample_joints(t_arm)
            if t_arm >= self.trajectory.t_end_s:
                self.hold = np.array(q_rad, dtype=float)
                self.trajectory = None
                self.phase = "idle"
                return q_rad, ZERO_JOINTS, ZERO_JOINTS
            return q_rad, dq_rad_s, ddq_rad_s2
        if self.hold is None:
            return None
        return self._hold_joints, ZERO_JOINTS, ZERO_JOINTS

    def tick(self) -> None:
        if self.hold is None:
            self._take_first_arm_state()
        self._take_estimate()
        now = time.monotonic()
        if (self.motion is not None and self.phase in ("wait", "to_p0", "hold")
                and now - self.last_estimate_s > self.stale_s):
            self.abort(f"motion estimate stale for {now - self.last_estimate_s:.2f} s")
        wanted = self._wanted(now)
        if wanted is None:
            return
        q, dq, ddq = wanted
        problem = self.guard.check(now, q, dq, ddq)
        if problem:
            self.guard.violations += 1
            self.node.log("error", f"setpoint withheld: {problem}")
            if self.phase != "stopping":
                self.abort(problem)
            else:                       # even the stop is bad: hold the last good setpoint
                self.trajectory, self.phase = None, "idle"
                if self.last_sent is not None:
                    self.hold = np.array(self.last_sent[0], dtype=float)
            return
        self.guard.accept(now, ddq)
        t0 = time.monotonic_ns()
        sp = self._sp_msg
        sp.t_ns, sp.seq, sp.plan_id = t0, self.seq, self.plan_id
        sp.q[:], sp.dq[:], sp.ddq[:] = q, dq, ddq
        self.sp_pub.put_bytes(sp.SerializeToString(), t0)
        self.seq += 1
        self.last_sent = (list(q), list(dq), list(ddq))
        self.node.note_processing(time.monotonic_ns() - t0)

    def publish_state(self) -> None:
        self.state_pub.put(SequencerState(t_ns=time.monotonic_ns(), phase=PHASES[self.phase],
                                          plan_id=self.plan_id, last_event=self.event,
                                          plans_rejected=self.plans_rejected))
        self.node.status = self.phase if not self.guard.violations else (
            f"{self.phase}; {self.guard.violations} setpoints withheld")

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
