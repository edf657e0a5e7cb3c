"""Strike motions (paper section 6): to P0, hold, straight P0 -> P1 through the impact at t_s."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import Enum

import numpy as np
import ruckig
from numpy.typing import ArrayLike

from swingstrike.arm.puma560 import (
    FloatArray,
    IkFailure,
    IkFailureReason,
    Puma560,
    angle_between,
)
from swingstrike.arm.puma560_config import N_JOINTS, JointLimits
from swingstrike.arm.spline import NotAKnotSpline

_OK_RESULTS = (ruckig.Result.Working, ruckig.Result.Finished)


@dataclass(frozen=True)
class StrikeTrajectoryConfig:
    """Settings of the strike sequencer's trajectory logic.

    ``command_lead_s``: how much earlier than the arm must be somewhere its setpoint is
    sent (the controller's latency plus its servo lag, ``ControllerConfig.effective_delay_s``
    plus half the streaming period); the motion is planned in arm time and
    ``StrikeMotion.setpoint(t_send)`` samples it at t_send + lead. Default 0.272 s = the
    default controller's 0.23 s latency + 0.04 s servo lag + 2 ms (half a 250 Hz period).
    ``min_hold_s``: shortest hold at P0 before the strike starts.
    ``wait_at_start``: True = the paper's order (wait tau2 where the arm is, then go to P0
    and strike at once); False = go to P0 at once and wait there.
    ``limit_fraction``: share of each velocity/acceleration/jerk limit planned motions may
    use (headroom for the servo).
    ``path_spacing_m``: spacing of the IK samples along the strike line.
    ``max_joint_step_rad``: largest joint change allowed between neighbouring samples
    (larger = the IK jumped branch: the line is not continuously reachable).
    ``pose_tolerance_m``/``normal_tolerance_rad``: how far the given q_impact and q_p1 may put
    the racket off the line through P0, and their normals off P0's.
    ``line_tolerance_m``: largest allowed racket deviation from the line between samples.
    ``end_margin_m``: the impact point must be this far inside P0P1.
    ``rest_tolerance``: |dq|, |ddq| below this count as at rest.
    ``max_strike_duration_s``: slower strikes (P0 to P1) are refused (TOO_SLOW).
    ``null_space_gain`` (rad/m per unit gradient), ``limit_zone`` (share of each joint's
    range) and ``wrist_zone_rad``: the use of the free roll along the strike line to stay
    clear of joint limits and the straight wrist (``follow_line``); gain 0 turns it off.
    """

    command_lead_s: float = 0.272
    min_hold_s: float = 0.05
    wait_at_start: bool = True
    limit_fraction: float = 0.98
    path_spacing_m: float = 0.01
    max_joint_step_rad: float = 0.1
    pose_tolerance_m: float = 1e-3
    normal_tolerance_rad: float = 2e-3
    line_tolerance_m: float = 1e-4
    end_margin_m: float = 0.02
    rest_tolerance: float = 1e-6
    max_strike_duration_s: float = 5.0
    null_space_gain: float = 1.0
    limit_zone: float = 0.15
    wrist_zone_rad: float = 0.4

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "wait_at_start":
                object.__setattr__(self, f.name, bool(v))
                continue
            v = float(v)
            if not math.isfinite(v) or v < 0.0:
                raise ValueError(f"StrikeTrajectoryConfig.{f.name} must be finite and >= 0")
            object.__setattr__(self, f.name, v)
        if not 0.0 < self.limit_fraction <= 1.0:
            raise ValueError("StrikeTrajectoryConfig.limit_fraction must be in (0, 1]")
        if self.path_spacing_m <= 0.0 or self.max_joint_step_rad <= 0.0:
            raise ValueError("StrikeTrajectoryConfig: path_spacing_m and max_joint_step_rad "
                             "must be > 0")


@dataclass(frozen=True, eq=False)
class JointState:
    """Joint positions (rad), velocities (rad/s), accelerations (rad/s^2) at time ``t_s``."""

    t_s: float
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray

    @staticmethod
    def at_rest(t_s: float, q: ArrayLike) -> JointState:
        """A state at rest at q."""
        qv = np.asarray(q, dtype=float).reshape(N_JOINTS)
        return JointState(t_s=float(t_s), q=qv.copy(), dq=np.zeros(N_JOINTS),
                          ddq=np.zeros(N_JOINTS))


class RefusalReason(Enum):
    """Why no strike motion was produced."""

    INVALID_INPUT = "invalid input"
    TOO_LATE = "too late"
    TOO_FAST = "racket speed beyond the arm's limits"
    TOO_SLOW = "racket speed so low the strike takes too long"
    UNREACHABLE = "strike line unreachable"
    JOINT_LIMIT = "joint limit"
    SINGULAR = "singular"
    INCONSISTENT = "inconsistent configurations"
    STALE_STATE = "stale start state"
    TRAJECTORY = "trajectory generation failed"


@dataclass(frozen=True)
class Refusal:
    """No motion: ``reason`` and a sentence saying what was wrong."""

    reason: RefusalReason
    detail: str

    def __bool__(self) -> bool:
        return False


def _ruckig_limits(inp: ruckig.InputParameter, limits: JointLimits, frac: float) -> None:
    inp.max_velocity = (limits.dq_max * frac).tolist()
    inp.max_acceleration = (limits.ddq_max * frac).tolist()
    inp.max_jerk = (limits.dddq_max * frac).tolist()


def _to_rest_input(q: FloatArray, dq: FloatArray, ddq: FloatArray, limits: JointLimits,
                   frac: float) -> ruckig.InputParameter:
    """A ruckig input from the state (q, dq, ddq) to rest (zero velocity and acceleration)
    within ``frac`` of the limits; the caller sets the target position or the interface."""
    inp = ruckig.InputParameter(N_JOINTS)
    inp.current_position = np.asarray(q, dtype=float).tolist()
    inp.current_velocity = np.asarray(dq, dtype=float).tolist()
    inp.current_acceleration = np.asarray(ddq, dtype=float).tolist()
    inp.target_velocity = [0.0] * N_JOINTS
    inp.target_acceleration = [0.0] * N_JOINTS
    _ruckig_limits(inp, limits, frac)
    return inp


class JointTrajectory:
    """A ruckig trajectory placed at absolute time ``t0_s``; sampled in [t0, t0 + duration]
    (clamped outside)."""

    def __init__(self, t0_s: float, trajectory: ruckig.Trajectory) -> None:
        self.t0_s = float(t0_s)
        self._traj = trajectory
        self.duration_s = float(trajectory.duration)

    @property
    def t_end_s(self) -> float:
        """Absolute end time (s)."""
        return self.t0_s + self.duration_s

    def sample(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q, dq, ddq) at absolute time t_s."""
        tau = min(max(t_s - self.t0_s, 0.0), self.duration_s)
        p, v, a = self._traj.at_time(tau)
        return np.array(p), np.array(v), np.array(a)

    def sample_joints(self, t_s: float) -> tuple[list[float], list[float], list[float]]:
        """(q, dq, ddq) at absolute time t_s as plain float lists (rad, rad/s, rad/s^2):
        the same values as :meth:`sample` without building arrays (for 100 Hz streaming)."""
        tau = min(max(t_s - self.t0_s, 0.0), self.duration_s)
        p, v, a = self._traj.at_time(tau)
        return list(p), list(v), list(a)

    def position_extrema(self) -> tuple[FloatArray, FloatArray]:
        """(min, max) joint positions reached over the trajectory (rad)."""
        ext = self._traj.position_extrema
        return np.array([e.min for e in ext]), np.array([e.max for e in ext])


class StrikePath:
    """The joint path of the straight strike segment: q(s), s = arc length from P0 (m).

    q(s) is a C2 cubic spline through IK solutions at the samples s_k; its derivatives
    q'(s), q''(s), q'''(s) give the joint motion for any time law s(t):
    dq = q' ds, ddq = q'' ds^2 + q' dds, dddq = q''' ds^3 + 3 q'' ds dds + q' ddds.
    """

    def __init__(self, s_m: FloatArray, q: FloatArray) -> None:
        self.s_m = s_m
        self.q_samples = q
        self.length_m = float(s_m[-1])
        self._spline = NotAKnotSpline(s_m, q)

    def q(self, s: float | FloatArray, nu: int = 0) -> FloatArray:
        """d^nu q / ds^nu at s (rad/m^nu)."""
        return np.asarray(self._spline(np.clip(s, 0.0, self.length_m), nu))

    def derivative_bounds(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per joint max |q'|, max |q''|, max |q'''| over the path (q''' is piecewise
        constant for a cubic spline: exact; q', q'' from 8 points per interval plus knots)."""
        s = np.linspace(0.0, self.length_m, 8 * (len(self.s_m) - 1) + 1)
        m1 = np.max(np.abs(self.q(s, 1)), axis=0)
        m2 = np.max(np.abs(self.q(s, 2)), axis=0)
        m3 = np.max(np.abs(6.0 * self._spline.c[0]), axis=0)
        return m1, m2, m3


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
    configurations of the recomputed joint path (same racket poses as the planner's);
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


def _refusal_from_ik(f: IkFailure, where: str) -> Refusal:
    mapping = {IkFailureReason.UNREACHABLE: RefusalReason.UNREACHABLE,
               IkFailureReason.JOINT_LIMIT: RefusalReason.JOINT_LIMIT,
               IkFailureReason.SINGULAR: RefusalReason.SINGULAR,
               IkFailureReason.INVALID_INPUT: RefusalReason.INVALID_INPUT,
               IkFailureReason.NOT_CONVERGED: RefusalReason.UNREACHABLE}
    return Refusal(mapping[f.reason], f"{where}: {f.detail}")


def _avoidance_gradient(q: FloatArray, q_min: FloatArray, q_max: FloatArray,
                        config: StrikeTrajectoryConfig) -> FloatArray:
    """Gradient of H(q) = sum_j b(x_lo_j) + b(x_hi_j) + b_5(|q5|): cubic barriers
    b(x) = ((d - x) / d)^3 for x < d (else 0) on the normalised distances
    x = (q - q_min) / range and (q_max - q) / range to the limits (d = ``limit_zone``),
    and on |q5| against the straight wrist (d = ``wrist_zone_rad``). C2, zero away from
    limits and the straight wrist, so it changes nothing there."""
    rng = q_max - q_min
    d = config.limit_zone
    g = np.zeros(N_JOINTS)
    x_lo = (q - q_min) / rng
    x_hi = (q_max - q) / rng
    lo = x_lo < d
    hi = x_hi < d
    g[lo] -= 3.0 * ((d - x_lo[lo]) / d) ** 2 / (d * rng[lo])
    g[hi] += 3.0 * ((d - x_hi[hi]) / d) ** 2 / (d * rng[hi])
    dw = config.wrist_zone_rad
    a5 = abs(float(q[4]))
    if a5 < dw:
        g[4] -= 3.0 * ((dw - a5) / dw) ** 2 / dw * (1.0 if q[4] >= 0.0 else -1.0)
    return g


def follow_line(arm: Puma560, q_start: FloatArray, p0_m: FloatArray, direction: FloatArray,
                normal: FloatArray, length_m: float,
                config: StrikeTrajectoryConfig) -> StrikePath | Refusal:
    """Sample the strike line p(s) = p0 + s d, s in [0, length], every ``path_spacing_m``,
    solving IK (pinocchio damped least squares, warm-started from the previous sample, so
    the roll about the fixed normal changes minimally) and return the joint path q(s).

    The roll about the normal is redundant for the strike; it is used to keep away from
    the joint limits and the straight wrist: before each sample the seed moves by
    -gain ds N grad H (N = I - J^+ J the task null-space projector, H the barrier of
    ``_avoidance_gradient``), which leaves the racket where it is to first order and
    changes the joints smoothly with s (resolved-rate redundancy resolution with a
    secondary objective, Liegeois 1977)."""
    n_seg = max(2, int(math.ceil(length_m / config.path_spacing_m)))
    s = np.linspace(0.0, length_m, n_seg + 1)
    qs = np.empty((n_seg + 1, N_JOINTS))
    qs[0] = q_start
    q = q_start
    ds = length_m / n_seg
    eye5 = np.eye(5) * arm.config.ik.dls_damping ** 2
    for k in range(1, n_seg + 1):
        seed = q
        if config.null_space_gain > 0.0:
            grad = _avoidance_gradient(q, arm.limits.q_min, arm.limits.q_max, config)
            if np.any(grad != 0.0):
                jt = arm.task_jacobian(q)
                proj = np.eye(N_JOINTS) - jt.T @ np.linalg.solve(jt @ jt.T + eye5, jt)
                seed = q - config.null_space_gain * ds * (proj @ grad)
        sol = arm.ik_dls(p0_m + s[k] * direction, normal, seed, frame="stand")
        if isinstance(sol, IkFailure):
            return _refusal_from_ik(sol, f"strike line at s = {s[k]:.3f} m")
        step = float(np.max(np.abs(sol.q - q)))
        if step > config.max_joint_step_rad:
            return Refusal(RefusalReason.UNREACHABLE,
                           f"strike line at s = {s[k]:.3f} m: joints jump {step:.3f} rad "
                           f"between samples (no continuous solution)")
        qs[k] = sol.q
        q = sol.q
    return StrikePath(s, qs)


def _s_trajectory(s0: float, v0: float, s1: float, v1: float, v_max: float, a_max: float,
                  j_max: float, s_lo: float, s_hi: float) -> ruckig.Trajectory | None:
    """1-D jerk-limited time law from (s0, v0, 0) to (s1, v1, 0) with |ds| <= v_max, staying
    in [s_lo, s_hi] (None when ruckig finds no such law, e.g. too short a run-up)."""
    otg = ruckig.Ruckig(1)
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [s0], [v0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [s1], [v1], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v_max], [a_max], [j_max]
    traj = ruckig.Trajectory(1)
    if otg.calculate(inp, traj) not in _OK_RESULTS:
        return None
    ext = traj.position_extrema[0]  # (ruckig's community version does not enforce them)
    if ext.min < s_lo - 1e-9 or ext.max > s_hi + 1e-9:
        return None
    return traj


def _law_samples(traj: ruckig.Trajectory, dt: float) -> tuple[FloatArray, FloatArray,
                                                                FloatArray, FloatArray]:
    """(s, ds, dds, ddds) of a 1-D time law sampled every <= dt; the jerk by central
    differences of the (continuous, piecewise linear) acceleration."""
    n = min(max(2, int(math.ceil(traj.duration / dt)) + 1), 5000)
    ts = np.linspace(0.0, traj.duration, n)
    h = 1e-6
    out = np.empty((n, 4))
    for k, t in enumerate(ts):
        p, v, a = traj.at_time(t)
        t_lo, t_hi = max(t - h, 0.0), min(t + h, traj.duration)
        a_lo = traj.at_time(t_lo)[2][0]
        a_hi = traj.at_time(t_hi)[2][0]
        out[k] = (p[0], v[0], a[0], (a_hi - a_lo) / (t_hi - t_lo))
    return out[:, 0], out[:, 1], out[:, 2], out[:, 3]


def _joint_peaks(path: StrikePath, laws: tuple[ruckig.Trajectory, ...], dt: float,
                 limits: JointLimits) -> tuple[float, float, float]:
    """Largest |dq|/V, |ddq|/A, |dddq|/J along the strike for the given time laws."""
    rv = ra = rj = 0.0
    for law in laws:
        s, ds, dds, ddds = _law_samples(law, dt)
        d1, d2, d3 = path.q(s, 1), path.q(s, 2), path.q(s, 3)
        dq = d1 * ds[:, None]
        ddq = d2 * ds[:, None] ** 2 + d1 * dds[:, None]
        dddq = d3 * ds[:, None] ** 3 + 3.0 * d2 * (ds * dds)[:, None] + d1 * ddds[:, None]
        rv = max(rv, float(np.max(np.abs(dq) / limits.dq_max)))
        ra = max(ra, float(np.max(np.abs(ddq) / limits.ddq_max)))
        rj = max(rj, float(np.max(np.abs(dddq) / limits.dddq_max)))
    return rv, ra, rj


def plan_time_law(path: StrikePath, s_impact_m: float, speed_m_s: float, limits: JointLimits,
                  fraction: float, check_dt_s: float = 0.002, max_duration_s: float = 5.0,
                  ) -> tuple[ruckig.Trajectory, ruckig.Trajectory] | Refusal:
    """Time law s(t) of the strike: rest at s = 0; s = s_impact with ds = speed and
    dds = 0; rest at s = L; 0 <= s <= L and ds <= speed throughout (the racket is at its
    fastest at the impact). Each half is a 1-D ruckig profile with path acceleration and
    jerk bounds (a_p, j_p).

    Joint motion: dq = q' ds, ddq = q'' ds^2 + q' dds,
    dddq = q''' ds^3 + 3 q'' ds dds + q' ddds. With m_k = max |d^k q / ds^k| per joint the
    speed must satisfy v <= min V / m1. Starting from a_p = min A / m1,
    j_p = min J / m1, the joint derivatives are checked every ``check_dt_s`` and a_p, j_p
    are scaled down until every |dq| <= V, |ddq| <= A, |dddq| <= J (limits times
    ``fraction``; a strike longer than ``max_duration_s`` is refused); if that does not
    converge, the guaranteed bounds
    a_p = min (A - m2 v^2) / m1 / 2, j_p = min (J - m3 v^3 - 3 m2 v a_p) / m1 are used.
    """
    m1, m2, m3 = path.derivative_bounds()
    m1 = np.maximum(m1, 1e-9)
    lim = JointLimits(q_min_rad=limits.q_min_rad, q_max_rad=limits.q_max_rad,
                      dq_max_rad_s=tuple(limits.dq_max * fraction),
                      ddq_max_rad_s2=tuple(limits.ddq_max * fraction),
                      dddq_max_rad_s3=tuple(limits.dddq_max * fraction))
    v = speed_m_s
    v_cap = float(np.min(lim.dq_max / m1))
    if v > v_cap:
        return Refusal(RefusalReason.TOO_FAST, f"racket speed {v:.3f} m/s > {v_cap:.3f} m/s "
                                               f"allowed by the joint velocity limits here")
    length = path.length_m

    def laws(a_p: float, j_p: float) -> tuple[ruckig.Trajectory, ruckig.Trajectory] | None:
        seg_a = _s_trajectory(0.0, 0.0, s_impact_m, v, v, a_p, j_p, 0.0, s_impact_m)
        seg_b = _s_trajectory(s_impact_m, v, length, 0.0, v, a_p, j_p, s_impact_m, length)
        return None if seg_a is None or seg_b is None else (seg_a, seg_b)

    a_p = float(np.min(lim.ddq_max / m1))
    j_p = float(np.min(lim.dddq_max / m1))
    if length / v > max_duration_s:  # ds <= v: the strike takes at least L / v
        return Refusal(RefusalReason.TOO_SLOW, f"racket speed {v:.3f} m/s: the strike would "
                                               f"take over {max_duration_s:.1f} s")
    for _ in range(25):
        pair = laws(a_p, j_p)
        if pair is None or pair[0].duration + pair[1].duration > max_duration_s:
            break
        _, ra, rj = _joint_peaks(path, pair, check_dt_s, lim)
        if ra <= 1.0 and rj <= 1.0:
            return pair
        if ra > 1.0:
            a_p /= 1.0 + 1.2 * (ra - 1.0) + 0.01
        if rj > 1.0:
            j_p /= 1.0 + 1.2 * (rj - 1.0) + 0.01
    a_safe = 0.5 * float(np.min((lim.ddq_max - m2 * v * v) / m1))
    j_safe = float(np.min((lim.dddq_max - m3 * v ** 3 - 3.0 * m2 * v * a_safe) / m1))
    if j_safe > 0.0:
        pair = laws(a_safe, j_safe)
        if pair is not None and pair[0].duration + pair[1].duration <= max_duration_s:
            return pair
    return Refusal(RefusalReason.TOO_FAST,
                   f"racket speed {v:.3f} m/s cannot be reached within the "
                   f"{s_impact_m:.3f} m run-up (or stopped within {length - s_impact_m:.3f} m) "
                   f"inside the joint limits")


def approach_trajectory(start: JointState, q_target: FloatArray, limits: JointLimits,
                        fraction: float) -> ruckig.Trajectory | Refusal:
    """Time-optimal jerk-limited joint move from ``start`` to rest at ``q_target``, using
    ``fraction`` of each limit (the approach to P0, or a return to the ready pose)."""
    otg = ruckig.Ruckig(N_JOINTS)
    inp = _to_rest_input(start.q, start.dq, start.ddq, limits, fraction)
    inp.target_position = q_target.tolist()
    traj = ruckig.Trajectory(N_JOINTS)
    result = otg.calculate(inp, traj)
    if result not in _OK_RESULTS:
        return Refusal(RefusalReason.TRAJECTORY, f"ruckig could not reach P0 ({result})")
    # ruckig's community version does not enforce position limits: check the extrema
    for j, ext in enumerate(traj.position_extrema):
        if ext.min < limits.q_min[j] - 1e-9 or ext.max > limits.q_max[j] + 1e-9:
            return Refusal(RefusalReason.JOINT_LIMIT,
                           f"the way to P0 from the current motion passes joint {j + 1}'s "
                           f"limit ({math.degrees(ext.min):.1f}..{math.degrees(ext.max):.1f} "
                           f"deg)")
    return traj


def plan_strike_motion(arm: Puma560, config: StrikeTrajectoryConfig, *, t_now_s: float,
                       start: JointState, q_p0: ArrayLike, q_impact: ArrayLike,
                       q_p1: ArrayLike, t_strike_s: float,
                       speed_m_s: float) -> StrikeMotion | Refusal:
    """Plan the strike of paper section 6, or refuse with the reason.

    The racket line is the one through FK(q_p0) and FK(q_p1) (the planner's P0 and P1,
    |P0P1| = 40 cm in the paper) with FK(q_p0)'s normal held fixed; the impact point is
    FK(q_impact), which must lie on it. The joint path along the line is recomputed from
    q_p0 (``follow_line``) so the racket stays on it; q_impact and q_p1 are only checked
    for their racket poses.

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
    # --- the strike line
    pose0 = arm.fk(vecs["q_p0"])
    pose1 = arm.fk(vecs["q_p1"])
    posei = arm.fk(vecs["q_impact"])
    p0, p1, pi_ = pose0.position_m, pose1.position_m, posei.position_m
    normal = pose0.normal
    length = float(np.linalg.norm(p1 - p0))
    if length < 4.0 * config.end_margin_m:
        return Refusal(RefusalReason.INVALID_INPUT, f"|P0P1| = {length:.4f} m is too short")
    direction = (p1 - p0) / length
    s_imp = float(np.dot(pi_ - p0, direction))
    off_line = float(np.linalg.norm(pi_ - p0 - s_imp * direction))
    if off_line > config.pose_tolerance_m:
        return Refusal(RefusalReason.INCONSISTENT,
                       f"impact point is {off_line * 1e3:.2f} mm off the line P0P1")
    if not config.end_margin_m <= s_imp <= length - config.end_margin_m:
        return Refusal(RefusalReason.INCONSISTENT,
                       f"impact point at s = {s_imp:.3f} m is not inside P0P1 (0..{length:.3f})")
    for name, pose in (("q_impact", posei), ("q_p1", pose1)):
        ang = angle_between(pose.normal, normal)
        if ang > config.normal_tolerance_rad:
            return Refusal(RefusalReason.INCONSISTENT,
                           f"{name}'s racket normal is {math.degrees(ang):.3f} deg off P0's")
    path = follow_line(arm, vecs["q_p0"], p0, direction, normal, length, config)
    if isinstance(path, Refusal):
        return path
    law = plan_time_law(path, s_imp, float(speed_m_s), lim, frac,
                        max_duration_s=config.max_strike_duration_s)
    if isinstance(law, Refusal):
        return law
    seg_a, seg_b = law
    tau3 = float(seg_a.duration)
    approach = approach_trajectory(start, path.q_samples[0], lim, frac)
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
    dev, ndev = _line_deviation(arm, path, p0, direction, normal)
    if dev > config.line_tolerance_m:
        return Refusal(RefusalReason.UNREACHABLE, f"racket leaves the strike line by "
                                                  f"{dev * 1e3:.3f} mm between IK samples")
    return StrikeMotion(
        t_now_s=float(t_now_s), t_begin_s=t_begin, t_depart_s=t_depart, t_arrive_p0_s=t_arrive,
        t_strike_start_s=t_strike_start, t_strike_s=float(t_strike_s),
        t_end_s=float(t_strike_s) + float(seg_b.duration), tau1_s=tau1, tau2_s=slack,
        tau3_s=tau3, command_lead_s=lead, speed_m_s=float(speed_m_s), q_start=start.q.copy(),
        q_p0=path.q_samples[0].copy(), q_impact=path.q(s_imp), q_p1=path.q_samples[-1].copy(),
        p0_m=p0, p1_m=p1, impact_m=p0 + s_imp * direction, normal=normal, direction=direction,
        s_impact_m=s_imp, line_deviation_m=dev, normal_deviation_rad=ndev,
        approach=JointTrajectory(t_depart, approach), path=path, s_to_impact=seg_a,
        s_to_rest=seg_b)


def _line_deviation(arm: Puma560, path: StrikePath, p0: FloatArray, direction: FloatArray,
                    normal: FloatArray, per_interval: int = 4) -> tuple[float, float]:
    """Worst distance of the racket from the strike line (m) and of its normal from the
    fixed normal (rad), by forward kinematics of q(s) at sample midpoints and quarter
    points (where the spline interpolates, not where IK was solved)."""
    s = np.linspace(0.0, path.length_m, per_interval * (len(path.s_m) - 1) + 1)
    q = path.q(s)
    worst_p = 0.0
    worst_n = 0.0
    for qk in q:
        pose = arm.fk(qk)
        r = pose.position_m - p0
        worst_p = max(worst_p, float(np.linalg.norm(r - np.dot(r, direction) * direction)))
        worst_n = max(worst_n, angle_between(pose.normal, normal))
    return worst_p, worst_n


def strike_configurations(arm: Puma560, *, impact_m: ArrayLike, normal: ArrayLike,
                          direction: ArrayLike | None = None, half_length_m: float = 0.20,
                          q_near: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray] | Refusal:
    """(q_p0, q_impact, q_p1) for a racket contact point ``impact_m`` (stand frame), plate
    ``normal``, strike ``direction`` (default: the normal) and P0/P1 at -+``half_length_m``
    along it: P0 by IK nearest ``q_near``, then the impact and P1 by IK nearest the
    previous one (a helper for the planner and tests; the motion planner re-follows the
    line itself)."""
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
            return _refusal_from_ik(sol, where)
        out.append(sol.q)
        q = sol.q
    return out[0], out[1], out[2]


def stop_motion(state: JointState, limits: JointLimits,
                fraction: float = 1.0) -> JointTrajectory | Refusal:
    """Jerk-limited trajectory bringing the joints from ``state`` to rest as fast as the
    limits allow (ruckig velocity interface, target dq = ddq = 0), for aborts. Position
    limits are not part of a velocity-interface plan: check ``position_extrema()``
    (the controller's own braking keeps the arm inside them regardless)."""
    vecs = [np.asarray(v, dtype=float).reshape(-1) for v in (state.q, state.dq, state.ddq)]
    if any(v.shape != (N_JOINTS,) or not np.all(np.isfinite(v)) for v in vecs) or not (
            math.isfinite(state.t_s)):
        return Refusal(RefusalReason.INVALID_INPUT, "state must be finite")
    otg = ruckig.Ruckig(N_JOINTS)
    inp = _to_rest_input(vecs[0], vecs[1], vecs[2], limits, fraction)
    inp.control_interface = ruckig.ControlInterface.Velocity
    traj = ruckig.Trajectory(N_JOINTS)
    result = otg.calculate(inp, traj)
    if result not in _OK_RESULTS:
        return Refusal(RefusalReason.TRAJECTORY, f"ruckig could not plan the stop ({result})")
    return JointTrajectory(state.t_s, traj)
