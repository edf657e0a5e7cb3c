"""The strike line in joint space: IK along the straight line P0 -> P1 as a C2 path q(s)."""

from __future__ import annotations

import math

import numpy as np

from swingstrike.arm.puma560 import FloatArray, IkFailure, Puma560, angle_between
from swingstrike.arm.puma560_config import N_JOINTS
from swingstrike.arm.spline import NotAKnotSpline
from swingstrike.refusal import Refusal, RefusalReason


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


def _avoidance_gradient(q: FloatArray, q_min: FloatArray, q_max: FloatArray,
                        limit_zone: float, wrist_zone_rad: float) -> FloatArray:
    """Gradient of H(q) = sum_j b(x_lo_j) + b(x_hi_j) + b_5(|q5|): cubic barriers
    b(x) = ((d - x) / d)^3 for x < d (else 0) on the normalised distances
    x = (q - q_min) / range and (q_max - q) / range to the limits (d = ``limit_zone``),
    and on |q5| against the straight wrist (d = ``wrist_zone_rad``). C2, zero away from
    limits and the straight wrist, so it changes nothing there."""
    rng = q_max - q_min
    d = limit_zone
    g = np.zeros(N_JOINTS)
    x_lo = (q - q_min) / rng
    x_hi = (q_max - q) / rng
    lo = x_lo < d
    hi = x_hi < d
    g[lo] -= 3.0 * ((d - x_lo[lo]) / d) ** 2 / (d * rng[lo])
    g[hi] += 3.0 * ((d - x_hi[hi]) / d) ** 2 / (d * rng[hi])
    dw = wrist_zone_rad
    a5 = abs(float(q[4]))
    if a5 < dw:
        g[4] -= 3.0 * ((dw - a5) / dw) ** 2 / dw * (1.0 if q[4] >= 0.0 else -1.0)
    return g


def follow_line(arm: Puma560, q_start: FloatArray, p0_m: FloatArray, direction: FloatArray,
                normal: FloatArray, length_m: float, *, spacing_m: float,
                max_joint_step_rad: float, null_space_gain: float, limit_zone: float,
                wrist_zone_rad: float) -> StrikePath | Refusal:
    """Sample the strike line p(s) = p0 + s d, s in [0, length], every ``spacing_m``,
    solving IK (pinocchio damped least squares, warm-started from the previous sample, so
    the roll about the fixed normal changes minimally) and return the joint path q(s);
    refused when the joints jump more than ``max_joint_step_rad`` between samples.

    The roll about the normal is redundant for the strike; it is used to keep away from
    the joint limits and the straight wrist: before each sample the seed moves by
    -gain ds N grad H (N = I - J^+ J the task null-space projector, H the barrier of
    ``_avoidance_gradient`` with ``limit_zone`` and ``wrist_zone_rad``), which leaves the
    racket where it is to first order and changes the joints smoothly with s
    (resolved-rate redundancy resolution with a secondary objective, Liegeois 1977;
    ``null_space_gain`` 0 turns it off). The settings are StrikeTrajectoryConfig's."""
    n_seg = max(2, int(math.ceil(length_m / spacing_m)))
    s = np.linspace(0.0, length_m, n_seg + 1)
    qs = np.empty((n_seg + 1, N_JOINTS))
    qs[0] = q_start
    q = q_start
    ds = length_m / n_seg
    eye5 = np.eye(5) * arm.config.ik.dls_damping ** 2
    for k in range(1, n_seg + 1):
        seed = q
        if null_space_gain > 0.0:
            grad = _avoidance_gradient(q, arm.limits.q_min, arm.limits.q_max, limit_zone,
                                       wrist_zone_rad)
            if np.any(grad != 0.0):
                jt = arm.task_jacobian(q)
                proj = np.eye(N_JOINTS) - jt.T @ np.linalg.solve(jt @ jt.T + eye5, jt)
                seed = q - null_space_gain * ds * (proj @ grad)
        sol = arm.ik_dls(p0_m + s[k] * direction, normal, seed, frame="stand")
        if isinstance(sol, IkFailure):
            return sol.refusal(f"strike line at s = {s[k]:.3f} m", RefusalReason.LINE_UNREACHABLE)
        step = float(np.max(np.abs(sol.q - q)))
        if step > max_joint_step_rad:
            return Refusal(RefusalReason.LINE_UNREACHABLE,
                           f"strike line at s = {s[k]:.3f} m: joints jump {step:.3f} rad "
                           f"between samples (no continuous solution)")
        qs[k] = sol.q
        q = sol.q
    return StrikePath(s, qs)


def line_deviation(arm: Puma560, path: StrikePath, p0: FloatArray, direction: FloatArray,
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
