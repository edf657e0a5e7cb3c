"""The arm sequencer's logic: a committed strike plan turned into checked joint setpoints.

``StrikeSequencer`` is the state machine the sequencer process (procs/sequencer.py) runs
100 times a second, with the clock passed in (monotonic s) so that a test can drive it
field by field. It streams a setpoint at every step, always (holding when idle, so the
controller's watchdog stays quiet). A committed plan becomes a ruckig motion
(swingstrike.arm.strike_trajectory): wait tau2, go to P0, hold, strike along the line
through the impact point at the planned speed exactly at the strike time, stop at P1; the
controller's command latency is compensated by sending each setpoint ``command_lead_s``
early. Afterwards it returns to the ready pose. The joint path along the strike line is the
plan's own (walked once by the planner when it committed the plan), checked here; only a
plan without one (an old log) has its line walked here.

Safety (``LimitGuard``): every setpoint is checked against the position, velocity,
acceleration and jerk limits before it is sent; one that is not (or NaN) is never sent, and
the arm is brought to rest within limits instead. The motion is also stopped when the plan
is withdrawn (an experiment reset or abort), when a different plan arrives while one is
executing, and when the motion estimate goes stale before the strike has begun. A plan with
NaN or outside the limits is refused, not moved. The first valid arm state says where the
arm starts: it then holds there and returns to the ready pose; from then on the sequencer
knows what it sent.

Phases: idle (holding), wait / to_p0 / hold / strike (executing a plan), stopping (an abort's
stop motion), return (to the ready pose).

Cost: the step works on plain floats (``Joints``: the limit check, the setpoint) rather than
6-element numpy arrays.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from swingstrike.arm.joint_motion import (JointState, JointTrajectory, approach_trajectory,
                                          stop_motion)
from swingstrike.arm.puma560 import Puma560
from swingstrike.arm.stand_arm import ready_configuration
from swingstrike.msgs import StrikePlan
from swingstrike.arm.strike_trajectory import (CarriedPath, StrikeMotion,
                                               StrikeTrajectoryConfig, plan_strike_motion)
from swingstrike.refusal import Refusal

EXECUTING = ("wait", "to_p0", "hold", "strike")
"""The phases of a plan being executed (a withdrawal or a stale estimate stops them)."""
BEFORE_STRIKE = ("wait", "to_p0", "hold")
"""The phases in which a stale motion estimate stops the motion (the strike itself goes on)."""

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



@dataclass(frozen=True)
class CommittedPlan:
    """What the sequencer executes of a committed, feasible strike plan: the configurations,
    the strike time and speed, and the joint path of the strike line the planner walked
    when it committed the plan (``path``; None for a plan without one, e.g. from an old
    log: the sequencer then walks the line itself)."""

    trial: int
    plan_id: int
    q_p0: Sequence[float]            # joint angles at P0, the start of the strike line (rad)
    q_impact: Sequence[float]        # at the impact (rad)
    q_p1: Sequence[float]            # at P1, where the racket stops (rad)
    strike_time_s: float             # the strike time (monotonic s)
    racket_speed_m_s: float          # the racket's speed along the line at impact (m/s)
    path: CarriedPath | None = None  # the strike line's joint path, checked before it is used

    @classmethod
    def of_msg(cls, msg: StrikePlan) -> CommittedPlan:
        """What the sequencer executes of a committed StrikePlan message (not yet checked);
        its path is None when the message carries none (an older log)."""
        path = (CarriedPath(tuple(msg.path_s_m), tuple(msg.path_q_rad))
                if len(msg.path_s_m) or len(msg.path_q_rad) else None)
        return cls(trial=msg.trial, plan_id=msg.plan_id, q_p0=tuple(msg.q_p0),
                   q_impact=tuple(msg.q_impact), q_p1=tuple(msg.q_p1),
                   strike_time_s=msg.strike_time_s, racket_speed_m_s=msg.racket_speed_m_s,
                   path=path)


def _no_log(level: str, text: str) -> None:
    pass


class StrikeSequencer:
    """The sequencer's state machine (see the module docstring); every input says when it
    happened (``now_s``, ``received_s``: monotonic s).

    ``log(level, text)`` receives what a person should see ("info", "warning", "error").
    """

    def __init__(self, arm: Puma560, *, stale_estimate_s: float = 0.5,
                 limit_margin: float = 1e-6, cfg: StrikeTrajectoryConfig | None = None,
                 log: Callable[[str, str], None] = _no_log) -> None:
        self.arm = arm
        self.cfg = cfg or StrikeTrajectoryConfig()
        self.lead_s = self.cfg.command_lead_s
        self.stale_s = stale_estimate_s
        self.guard = LimitGuard(arm, limit_margin)
        self.home = ready_configuration(arm)
        self.log = log
        self.phase = "idle"
        self.motion: StrikeMotion | None = None
        self.trajectory: JointTrajectory | None = None     # return or stop
        self._hold: np.ndarray | None = None                # what idle streams (rad)
        self._hold_joints: Joints = []                       # the same as plain floats
        self.last_sent: tuple[Joints, Joints, Joints] | None = None
        self.plan_id = 0
        self.executed: set[tuple[int, int]] = set()
        self.last_estimate_s = -math.inf
        self.plans_rejected = 0
        self.event = "started"

    @property
    def hold(self) -> np.ndarray | None:
        """The joint angles (rad) streamed while idle, None before the first arm state."""
        return self._hold

    @hold.setter
    def hold(self, q: np.ndarray | None) -> None:
        self._hold = q
        self._hold_joints = [] if q is None else q.tolist()

    # -- inputs ------------------------------------------------------------------------------
    def arm_state(self, q: Sequence[float], received_s: float) -> None:
        """The arm's joint angles (rad), received at ``received_s``: the first valid state
        sets where the arm holds and starts the return to the ready pose; later ones change
        nothing. ValueError when ``q`` is not 6 finite numbers."""
        q_rad = np.asarray(q, dtype=float)
        if q_rad.shape != (6,) or not np.all(np.isfinite(q_rad)):
            raise ValueError("arm state is not 6 finite joint angles")
        if self.hold is None:
            self.hold = np.clip(q_rad, self.arm.limits.q_min, self.arm.limits.q_max)
            self._go_to(self.home, "return to the ready pose", received_s)

    def estimate(self, received_s: float) -> None:
        """A motion estimate arrived at ``received_s``: the estimator is alive."""
        self.last_estimate_s = received_s

    def withdraw(self, action: str, now_s: float) -> None:
        """An experiment "reset" or "abort": a plan being executed is stopped."""
        if action in ("reset", "abort") and self.phase in EXECUTING:
            self.abort(f"plan withdrawn ({action})", now_s)

    def plan(self, plan: CommittedPlan, now_s: float) -> str:
        """Execute a committed plan if the arm is free; '' when taken or ignored (already
        seen, or busy), else why it was refused (counted in ``plans_rejected``)."""
        key = (plan.trial, plan.plan_id)
        if key in self.executed:
            return ""
        if self.phase not in ("idle", "return") or self.hold is None:
            if self.phase in EXECUTING and plan.plan_id != self.plan_id:
                self.abort("a different plan arrived while executing", now_s)
            return ""
        self.executed.add(key)
        qs = [np.asarray(v, dtype=float) for v in (plan.q_p0, plan.q_impact, plan.q_p1)]
        scalars = (plan.strike_time_s, plan.racket_speed_m_s)
        if any(q.shape != (6,) or not np.all(np.isfinite(q)) for q in qs) or not all(
                math.isfinite(x) for x in scalars):
            return self._refuse("NaN or malformed joint configurations in the plan")
        if any(not self.arm.within_limits(q) for q in qs):
            return self._refuse("a plan configuration is outside the joint limits")
        start = self._start_state(now_s)
        if start is None:
            return self._refuse("the arm is still moving back; too late for this plan")
        result = plan_strike_motion(self.arm, self.cfg, t_now_s=now_s, start=start,
                                    q_p0=qs[0], q_impact=qs[1], q_p1=qs[2],
                                    t_strike_s=plan.strike_time_s,
                                    speed_m_s=plan.racket_speed_m_s, path=plan.path)
        if isinstance(result, Refusal):
            return self._refuse(f"{result.reason.value}: {result.detail}")
        self.motion = result
        self.trajectory = None
        self.plan_id = plan.plan_id
        self.phase = "wait"
        self.event = (f"executing plan {plan.plan_id}: tau1 {result.tau1_s:.3f} s, "
                      f"tau2 {result.tau2_s:.3f} s, line deviation "
                      f"{result.line_deviation_m * 1e3:.2f} mm")
        self.log("info", self.event)
        return ""

    def _refuse(self, why: str) -> str:
        self.plans_rejected += 1
        self.event = f"plan refused: {why}"
        return why

    def _start_state(self, now_s: float) -> JointState | None:
        """Where the arm will be when new setpoints act (it must be at rest)."""
        if self.phase == "return" and self.trajectory is not None:
            q, dq, ddq = self.trajectory.sample(now_s + self.lead_s)
            if np.linalg.norm(dq) > 1e-6:
                return None
            return JointState.at_rest(now_s + self.lead_s, q)
        return JointState.at_rest(now_s + self.lead_s, self.hold)

    # -- motion ------------------------------------------------------------------------------
    def _go_to(self, q_target: np.ndarray, why: str, now_s: float) -> None:
        """Move from the hold to rest at q_target, starting at now_s + the command lead."""
        start = JointState.at_rest(now_s + self.lead_s, self.hold)
        traj = approach_trajectory(start, q_target, self.arm.limits, 0.5)
        if isinstance(traj, Refusal):
            self.log("warning", f"cannot {why}: {traj.detail}")
            return
        self.trajectory = JointTrajectory(start.t_s, traj)
        self.phase = "return"
        self.event = why

    def abort(self, why: str, now_s: float) -> None:
        """Bring the arm to rest within limits from where it is being sent."""
        if self.last_sent is None:
            self.phase = "idle"
            return
        q, dq, ddq = (np.array(v, dtype=float) for v in self.last_sent)
        traj = stop_motion(JointState(t_s=now_s + self.lead_s, q=q, dq=dq, ddq=ddq),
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
        self.log("warning", self.event)

    def _wanted(self, now_s: float) -> tuple[Joints, Joints, Joints] | None:
        """The setpoint (q, dq, ddq) to send at ``now_s``, as plain floats."""
        t_arm = now_s + self.lead_s
        if self.motion is not None:
            phase = self.motion.phase(t_arm)
            if phase == "done":
                self.hold = self.motion.q_p1.copy()
                self.motion = None
                self.event = "strike done"
                self._go_to(self.home, "return to the ready pose", now_s)
                return self._wanted(now_s)
            self.phase = phase
            q, dq, ddq = self.motion.setpoint(now_s)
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

    def step(self, now_s: float) -> tuple[Joints, Joints, Joints] | None:
        """The setpoint (q rad, dq rad/s, ddq rad/s^2) to send at ``now_s``, checked against
        every limit; None when there is none to send (no arm state yet, or this one was
        withheld: the arm is then being stopped). The caller sends it."""
        if (self.motion is not None and self.phase in BEFORE_STRIKE
                and now_s - self.last_estimate_s > self.stale_s):
            self.abort(f"motion estimate stale for {now_s - self.last_estimate_s:.2f} s", now_s)
        wanted = self._wanted(now_s)
        if wanted is None:
            return None
        q, dq, ddq = wanted
        problem = self.guard.check(now_s, q, dq, ddq)
        if problem:
            self.guard.violations += 1
            self.log("error", f"setpoint withheld: {problem}")
            if self.phase != "stopping":
                self.abort(problem, now_s)
            else:                       # even the stop is bad: hold the last good setpoint
                self.trajectory, self.phase = None, "idle"
                if self.last_sent is not None:
                    self.hold = np.array(self.last_sent[0], dtype=float)
            return None
        self.guard.accept(now_s, ddq)
        self.last_sent = (list(q), list(dq), list(ddq))
        return q, dq, ddq
