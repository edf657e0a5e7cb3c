"""The strike's time law s(t) (paper section 6): rest at P0, speed V at the impact, rest at P1."""

from __future__ import annotations

import math

import numpy as np
import ruckig

from swingstrike.arm.joint_motion import OK_RESULTS
from swingstrike.arm.puma560 import FloatArray
from swingstrike.arm.puma560_config import JointLimits
from swingstrike.arm.strike_path import StrikePath
from swingstrike.refusal import Refusal, RefusalReason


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
    if otg.calculate(inp, traj) not in OK_RESULTS:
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
