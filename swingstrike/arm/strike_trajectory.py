"""Strike motions (paper section 6): to P0, hold, straight P0 -> P1 through the impact at t_s.

The parts: the settings (strike_config), joint moves (joint_motion), the strike line and
its joint path, walked or carried by the plan (strike_line, strike_path) and its time law
(time_law); this module checks a plan's configurations and puts them together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import ruckig
from numpy.typing import ArrayLike

from swingstrike.arm.joint_motion import JointState, JointTrajectory, approach_trajectory
from swingstrike.arm.puma560 import FloatArray, IkFailure, Puma560
from swingstrike.arm.puma560_config import N_JOINTS
from swingstrike.arm.strike_config import StrikeTrajectoryConfig
from swingstrike.arm.strike_line import (CarriedPath, carried_strike_path, strike_line,
                                         walk_strike_line)
from swingstrike.arm.strike_path import StrikePath, line_deviation
from swingstrike.arm.time_law import plan_time_law
from swingstrike.refusal import Refusal, RefusalReason

__all__ = ["CarriedPath", "StrikeMotion", "StrikeTrajectoryConfig", "plan_strike_motion",
           "strike_configurations"]


@dataclass(frozen=True, eq=False)
class StrikeMotion:
    """A planned strike, in arm time (when the arm should be there).

    Phases: wait at the start (t_begin..t_depart, tau2 with the paper's order), go to P0
    (t_depart..t_arrive_p0), hold at P0 (..t_strike_start), strike along the line from P0
    through the impact point (reached at t_strike = t_s with the planned speed) to rest at
    P1 (t_end). ``tau1_s`` = time to go to P0 and strike up to the impact (approach +
    minimum hold + ``tau3_s``), ``tau2_s`` = t_s - t_begin - tau1 >= 0 the slack waited,
    ``tau3_s`` = strike start to impact. ``line_deviation_m``/``normal_deviation_rad`` are the
    worst racket deviations from the strike line and its normal over the strike (checked by
    forward kinematics between the IK samples). ``q_p0``/``q_impact``/``q_p1`` are the
    configurations of the joint path followed (the plan's carried one or the one walked
    here: same racket poses as the planner's);
    ``p0_m``, ``p1_m``, ``impact_m``, ``normal``, ``direction`` the line in the stand frame;
    ``approach`` the start -> P0 trajectory, ``path`` q(s), ``s_to_impact``/``s_to_rest``
    the two halves of the time law s(t).
    """

    t_now_s: float
    t_begin_s: float
    t_depart_s: float
    t_arrive_p0_s: float
    t_strike_start_s: float
    t_strike_s: float
    t_end_s: float
    tau1_s: float
    tau2_s: float
    tau3_s: float
    command_lead_s: float
    speed_m_s: float
    q_start: FloatArray
    q_p0: FloatArray
    q_impact: FloatArray
    q_p1: FloatArray
    p0_m: FloatArray
    p1_m: FloatArray
    impact_m: FloatArray
    normal: FloatArray
    direction: FloatArray
    s_impact_m: float
    line_deviation_m: float
    normal_deviation_rad: float
    approach: JointTrajectory
    path: StrikePath
    s_to_impact: ruckig.Trajectory
    s_to_rest: ruckig.Trajectory

    def phase(self, t_s: float) -> str:
        """Name of the phase at arm time t_s: wait, to_p0, hold, strike, done."""
        if t_s < self.t_depart_s:
            return "wait"
        if t_s < self.t_arrive_p0_s:
            return "to_p0"
        if t_s < self.t_strike_start_s:
            return "hold"
        if t_s < self.t_end_s:
            return "strike"
        return "done"

    def path_parameter(self, t_s: float) -> tuple[float, float, float]:
        """(s, ds, dds) of the strike time law at arm time t_s (m, m/s, m/s^2)."""
        if t_s <= self.t_strike_start_s:
            return 0.0, 0.0, 0.0
        if t_s < self.t_strike_s:
            p, v, a = self.s_to_impact.at_time(t_s - self.t_strike_start_s)
            return p[0], v[0], a[0]
        if t_s < self.t_end_s:
            p, v, a = self.s_to_rest.at_time(t_s - self.t_strike_s)
            return p[0], v[0], a[0]
        return self.path.length_m, 0.0, 0.0

    def sample(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q, dq, ddq) the arm should have at arm time t_s (rad, rad/s, rad/s^2)."""
        if t_s < self.t_depart_s:
            return self.approach.sample(self.approach.t0_s)
        if t_s < self.t_arrive_p0_s:
            return self.approach.sample(t_s)
        if t_s < self.t_strike_start_s:
            return self.q_p0.copy(), np.zeros(N_JOINTS), np.zeros(N_JOINTS)
        if t_s >= self.t_end_s:
            return self.q_p1.copy(), np.zeros(N_JOINTS), np.zeros(N_JOINTS)
        s, ds, dds = self.path_parameter(t_s)
        d1 = self.path.q(s, 1)
        return (self.path.q(s), d1 * ds, self.path.q(s, 2) * ds * ds + d1 * dds)

    def setpoint(self, t_send_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """What to send at time t_send_s: the state wanted at t_send_s + command lead."""
        return self.sample(t_send_s + self.command_lead_s)


def _check_vector(v: ArrayLike, name: str) -> FloatArray | Refusal:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (N_JOINTS,) or not np.all(np.isfinite(a)):
        return Refusal(RefusalReason.INVALID_INPUT, f"{name} must be 6 finite numbers")
    return a


def plan_strike_motion(arm: Puma560, config: StrikeTrajectoryConfig, *, t_now_s: float,
                       start: JointState, q_p0: ArrayLike, q_impact: ArrayLike,
                       q_p1: ArrayLike, t_strike_s: float, speed_m_s: float,
                       path: CarriedPath | None = None) -> StrikeMotion | Refusal:
    """Plan the strike of paper section 6, or refuse with the reason.

    The racket line is the one through FK(q_p0) and FK(q_p1) (the planner's P0 and P1,
    |P0P1| = 40 cm in the paper) with FK(q_p0)'s normal held fixed; the impact point is
    FK(q_impact), which must lie on it (``strike_line``). The joint path along the line is
    the one the committed plan carries (``path``: walked once by the planner from q_p0,
    checked here by ``carried_strike_path``, also for its racket's deviation from the line
    and the normal), or, for a plan without one (an old log), walked here from q_p0
    (``follow_line``), so the racket stays on it; q_impact and q_p1 are only checked for
    their racket poses.

    Timing (all in arm time; setpoints are sent ``command_lead_s`` earlier):
    t_begin = max(start.t_s, t_now + lead), the first moment new setpoints can act;
    tau1 = T(start -> P0, ruckig time-optimal) + min_hold + tau3, tau3 = T(P0 -> impact);
    feasible iff t_s - t_now >= tau1 + lead (i.e. t_s - t_begin >= tau1);
    tau2 = t_s - t_begin - tau1 is waited at the start (paper) or at P0. The strike segment
    starts at t_s - tau3, so the racket passes the impact point at t_s with speed v.
    ``start`` is the arm state at start.t_s; when it is moving it must be the state at
    t_now + lead (the sequencer knows what it already sent), or the plan is refused.
    """
    lim = arm.limits
    frac = config.limit_fraction
    scalars = (t_now_s, t_strike_s, speed_m_s, start.t_s)
    if not all(isinstance(x, (int, float)) and math.isfinite(x) for x in scalars):
        return Refusal(RefusalReason.INVALID_INPUT, "times and speed must be finite numbers")
    if speed_m_s <= 0.0:
        return Refusal(RefusalReason.INVALID_INPUT, f"racket speed must be > 0, got {speed_m_s}")
    vecs = {}
    for name, v in (("q_p0", q_p0), ("q_impact", q_impact), ("q_p1", q_p1),
                    ("start.q", start.q), ("start.dq", start.dq), ("start.ddq", start.ddq)):
        checked = _check_vector(v, name)
        if isinstance(checked, Refusal):
            return checked
        vecs[name] = checked
    for name in ("q_p0", "q_impact", "q_p1", "start.q"):
        qv = vecs[name]
        if np.any(qv < lim.q_min) or np.any(qv > lim.q_max):
            return Refusal(RefusalReason.JOINT_LIMIT, f"{name} is outside the joint limits")
    if np.any(np.abs(vecs["start.dq"]) > lim.dq_max) or np.any(
            np.abs(vecs["start.ddq"]) > lim.ddq_max):
        return Refusal(RefusalReason.INVALID_INPUT, "start state exceeds the velocity or "
                                                    "acceleration limits")
    start = JointState(start.t_s, vecs["start.q"], vecs["start.dq"], vecs["start.ddq"])
    lead = config.command_lead_s
    at_rest = bool(np.all(np.abs(start.dq) <= config.rest_tolerance)
                   and np.all(np.abs(start.ddq) <= config.rest_tolerance))
    t_act = t_now_s + lead
    if not at_rest and start.t_s < t_act - 1e-9:
        return Refusal(RefusalReason.STALE_STATE,
                       f"start state at {start.t_s:.4f} s is moving and older than the first "
                       f"time new setpoints can act ({t_act:.4f} s)")
    t_begin = max(start.t_s, t_act)
    if t_strike_s <= t_begin:
        return Refusal(RefusalReason.TOO_LATE, f"t_s - t_now = {t_strike_s - t_now_s:.3f} s is "
                                               f"not more than the command lead {lead:.3f} s")
    # --- the strike line and its joint path: the plan's, checked, or walked here
    line = strike_line(arm, config, vecs["q_p0"], vecs["q_impact"], vecs["q_p1"])
    if isinstance(line, Refusal):
        return line
    p0, direction, normal, s_imp = line.p0_m, line.direction, line.normal, line.s_impact_m
    deviation: tuple[float, float] | None = None     # (m, rad), known for a carried path
    strike: StrikePath | Refusal
    if path is None:
        strike = walk_strike_line(arm, config, line, vecs["q_p0"])
    else:
        checked = carried_strike_path(arm, config, line, vecs["q_p0"], path)
        if isinstance(checked, Refusal):
            return checked
        strike = checked.path
        deviation = (checked.line_deviation_m, checked.normal_deviation_rad)
    if isinstance(strike, Refusal):
        return strike
    law = plan_time_law(strike, s_imp, float(speed_m_s), lim, frac,
                        max_duration_s=config.max_strike_duration_s)
    if isinstance(law, Refusal):
        return law
    seg_a, seg_b = law
    tau3 = float(seg_a.duration)
    approach = approach_trajectory(start, strike.q_samples[0], lim, frac)
    if isinstance(approach, Refusal):
        return approach
    t_app = float(approach.duration)
    tau1 = t_app + config.min_hold_s + tau3
    slack = t_strike_s - t_begin - tau1
    if slack < 0.0:
        return Refusal(RefusalReason.TOO_LATE,
                       f"t_s - t_now = {t_strike_s - t_now_s:.3f} s < tau1 + lead = "
                       f"{tau1 + lead:.3f} s (approach {t_app:.3f} s, hold "
                       f"{config.min_hold_s:.3f} s, P0 to impact {tau3:.3f} s)")
    if config.wait_at_start and at_rest:
        t_depart = t_begin + slack
    else:
        t_depart = t_begin
    t_arrive = t_depart + t_app
    t_strike_start = t_strike_s - tau3
    if deviation is None:
        deviation = line_deviation(arm, strike, p0, direction, normal)
    dev, ndev = deviation
    if dev > config.line_tolerance_m:
        return Refusal(RefusalReason.LINE_UNREACHABLE, f"racket leaves the strike line by "
                                                       f"{dev * 1e3:.3f} mm between IK samples")
    return StrikeMotion(
        t_now_s=float(t_now_s), t_begin_s=t_begin, t_depart_s=t_depart, t_arrive_p0_s=t_arrive,
        t_strike_start_s=t_strike_start, t_strike_s=float(t_strike_s),
        t_end_s=float(t_strike_s) + float(seg_b.duration), tau1_s=tau1, tau2_s=slack,
        tau3_s=tau3, command_lead_s=lead, speed_m_s=float(speed_m_s), q_start=start.q.copy(),
        q_p0=strike.q_samples[0].copy(), q_impact=strike.q(s_imp),
        q_p1=strike.q_samples[-1].copy(),
        p0_m=p0, p1_m=line.p1_m, impact_m=p0 + s_imp * direction, normal=normal,
        direction=direction,
        s_impact_m=s_imp, line_deviation_m=dev, normal_deviation_rad=ndev,
        approach=JointTrajectory(t_depart, approach), path=strike, s_to_impact=seg_a,
        s_to_rest=seg_b)


def strike_configurations(arm: Puma560, *, impact_m: ArrayLike, normal: ArrayLike,
                          direction: ArrayLike | None = None, half_length_m: float = 0.20,
                          q_near: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray] | Refusal:
    """(q_p0, q_impact, q_p1) for a racket contact point ``impact_m`` (stand frame), plate
    ``normal``, strike ``direction`` (default: the normal) and P0/P1 at -+``half_length_m``
    along it: the arm's closed-form IK (``Puma560.ik``) at these three points only, P0
    nearest ``q_near``, then the impact and P1 nearest the previous one. A helper for the
    benchmarks (tools/bench/arm.py) and tests, not a walk of the line: the planner's
    configurations come from ``swingstrike.planning.kinematics.StrokeKinematics`` and the
    joint path between them from ``strike_line.strike_path``."""
    c = np.asarray(impact_m, dtype=float).reshape(-1)
    n = np.asarray(normal, dtype=float).reshape(-1)
    if c.shape != (3,) or n.shape != (3,) or not (np.all(np.isfinite(c))
                                                   and np.all(np.isfinite(n))):
        return Refusal(RefusalReason.INVALID_INPUT, "impact and normal must be finite 3-vectors")
    nn = float(np.linalg.norm(n))
    if nn < 1e-9:
        return Refusal(RefusalReason.INVALID_INPUT, "normal must be non-zero")
    n = n / nn
    d = n if direction is None else np.asarray(direction, dtype=float).reshape(-1)
    dn = float(np.linalg.norm(d)) if d.shape == (3,) and np.all(np.isfinite(d)) else 0.0
    if dn < 1e-9 or not (math.isfinite(half_length_m) and half_length_m > 0.0):
        return Refusal(RefusalReason.INVALID_INPUT, "direction and half length must be valid")
    d = d / dn
    out = []
    q = np.asarray(q_near, dtype=float)
    for where, point in (("P0", c - half_length_m * d), ("impact", c),
                         ("P1", c + half_length_m * d)):
        sol = arm.ik(point, n, q)
        if isinstance(sol, IkFailure):
            return sol.refusal(where, RefusalReason.LINE_UNREACHABLE)
        out.append(sol.q)
        q = sol.q
    return out[0], out[1], out[2]
