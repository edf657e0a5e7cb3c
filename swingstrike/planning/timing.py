"""Time budget of a strike (paper section 6, tau1): a fast estimate on the arm's real limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import ruckig

from swingstrike.arm.puma560 import FloatArray, Puma560
from swingstrike.arm.puma560_config import N_JOINTS
from swingstrike.arm.strike_trajectory import StrikeTrajectoryConfig

_OK = (ruckig.Result.Working, ruckig.Result.Finished)


SPEED_HEADROOM = 0.8   # share of the three-point speed cap a plan may use


@dataclass(frozen=True, eq=False)
class RunUp:
    """The strike segment from P0 (at rest) to the impact at racket speed V.

    ``tau3_s``: its duration (the paper's tau3 is half of P0 -> P1; ours is P0 -> impact
    of a jerk-limited law that is fastest at the impact). ``speed_cap_m_s``: the largest
    racket speed the joint velocity limits allow on this path. ``law``: the 1-D ruckig
    time law s(t) (m) of the run-up, for the racket-in-the-ball's-path check.
    """

    tau3_s: float
    speed_cap_m_s: float
    path_accel_m_s2: float
    path_jerk_m_s3: float
    law: ruckig.Trajectory

    def s_at(self, t_from_start_s: float) -> float:
        """Racket distance from P0 along the strike line (m) at time t after the run-up starts."""
        t = min(max(t_from_start_s, 0.0), self.tau3_s)
        return float(self.law.at_time(t)[0][0])


def path_derivative_bounds(q_p0: FloatArray, q_impact: FloatArray, q_p1: FloatArray,
                           half_length_m: float) -> tuple[FloatArray, FloatArray]:
    """(max |dq/ds|, max |d2q/ds2|) per joint of the parabola through the three stroke
    configurations at s = 0, L, 2L (what the sequencer's not-a-knot cubic spline is on three
    samples): q(s) = q_i + b (s - L) + c (s - L)^2, b = (q1 - q0) / 2L,
    c = (q1 - 2 q_i + q0) / 2L^2, so max |q'| = |b| + 2 |c| L and |q''| = 2 |c|."""
    ln = half_length_m
    b = (np.asarray(q_p1) - np.asarray(q_p0)) / (2.0 * ln)
    c = (np.asarray(q_p1) - 2.0 * np.asarray(q_impact) + np.asarray(q_p0)) / (2.0 * ln * ln)
    return np.maximum(np.abs(b) + 2.0 * np.abs(c) * ln, 1e-9), 2.0 * np.abs(c)


class ArmTiming:
    """tau1 = command lead + T(q_now -> P0) + minimum hold at P0 + tau3 (P0 -> impact).

    This mirrors ``swingstrike.arm.strike_trajectory.plan_strike_motion`` (the sequencer's
    authoritative plan) at a fraction of its cost, so the planner can afford it for every
    candidate root and every re-plan:

    - T(q_now -> P0): the same ruckig rest-to-rest joint move with the limits times
      ``limit_fraction`` (exact, assuming the arm is at rest at q_now);
    - tau3: the same 1-D jerk-limited time law from rest at P0 to speed V at the impact,
      with path limits a_p = min_j A_j / m1_j and j_p = min_j J_j / m1_j, where m1 = max |dq/ds|
      of the parabola through the three IK solutions (P0, impact, P1,
      :func:`path_derivative_bounds`) instead of the sequencer's dense IK samples. The
      sequencer may lower a_p, j_p further when the curvature terms of the joint motion
      exceed a limit, so its tau3 can be somewhat longer (measured: up to ~60 ms): the
      planner's time margin covers that.
    """

    def __init__(self, arm: Puma560, trajectory: StrikeTrajectoryConfig) -> None:
        self.arm = arm
        self.trajectory = trajectory
        frac = trajectory.limit_fraction
        lim = arm.limits
        self._v = (lim.dq_max * frac).tolist()
        self._a = (lim.ddq_max * frac).tolist()
        self._j = (lim.dddq_max * frac).tolist()
        self._dq = lim.dq_max * frac
        self._ddq = lim.ddq_max * frac
        self._dddq = lim.dddq_max * frac
        self._qmin = lim.q_min.tolist()
        self._qmax = lim.q_max.tolist()
        self._otg6 = ruckig.Ruckig(N_JOINTS)
        self._otg1 = ruckig.Ruckig(1)

    def approach_s(self, q_from: FloatArray, q_to: FloatArray) -> float | None:
        """Time-optimal jerk-limited rest-to-rest joint move (s); None if ruckig finds none."""
        inp = ruckig.InputParameter(N_JOINTS)
        inp.current_position = np.asarray(q_from, dtype=float).tolist()
        inp.current_velocity = [0.0] * N_JOINTS
        inp.current_acceleration = [0.0] * N_JOINTS
        inp.target_position = np.asarray(q_to, dtype=float).tolist()
        inp.target_velocity = [0.0] * N_JOINTS
        inp.target_acceleration = [0.0] * N_JOINTS
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = self._v, self._a, self._j
        inp.min_position, inp.max_position = self._qmin, self._qmax
        traj = ruckig.Trajectory(N_JOINTS)
        if self._otg6.calculate(inp, traj) not in _OK:
            return None
        return float(traj.duration)

    def run_up(self, q_p0: FloatArray, q_impact: FloatArray, q_p1: FloatArray,
               half_length_m: float, speed_m_s: float) -> RunUp | str:
        """The run-up P0 -> impact at racket speed ``speed_m_s``, or a sentence why not."""
        m1, m2 = path_derivative_bounds(q_p0, q_impact, q_p1, half_length_m)
        # The bounds come from three configurations; the sequencer checks the dense joint
        # path along the line, whose derivatives run up to ~20% higher: keep that headroom
        # so a committed plan is not refused there (measured in the "ball" campaign).
        cap = SPEED_HEADROOM * float(np.min(self._dq / m1))
        v = speed_m_s
        if v > cap:
            return (f"racket speed {v:.3f} m/s > {cap:.3f} m/s allowed by the joint velocity "
                    f"limits on this strike line")
        if np.any(m2 * v * v >= self._ddq):
            return (f"racket speed {v:.3f} m/s: the path curvature alone uses the joint "
                    f"accelerations")
        a_p = float(np.min(self._ddq / m1))
        j_p = float(np.min(self._dddq / m1))
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
        inp.target_position, inp.target_velocity = [half_length_m], [v]
        inp.target_acceleration = [0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a_p], [j_p]
        inp.min_position, inp.max_position = [-1e-9], [half_length_m + 1e-9]
        traj = ruckig.Trajectory(1)
        if self._otg1.calculate(inp, traj) not in _OK:
            return (f"racket speed {v:.3f} m/s cannot be reached within the "
                    f"{half_length_m:.2f} m run-up")
        return RunUp(tau3_s=float(traj.duration), speed_cap_m_s=cap, path_accel_m_s2=a_p,
                     path_jerk_m_s3=j_p, law=traj)

    @property
    def lead_s(self) -> float:
        """Command lead (s): setpoints act this long after they are sent (controller latency)."""
        return float(self.trajectory.command_lead_s)

    @property
    def hold_s(self) -> float:
        """Minimum hold at P0 before the run-up (s)."""
        return float(self.trajectory.min_hold_s)


def reach_radius_m(arm: Puma560) -> float:
    """Generous bound on the racket face centre's distance from the shoulder (m):
    a2 + sqrt(a3^2 + d4^2) + d3 + tool offset (beyond it no IK is tried)."""
    from swingstrike.arm.puma560 import P560_A_M, P560_D_M
    return (P560_A_M[1] + math.hypot(P560_A_M[2], P560_D_M[3]) + P560_D_M[2]
            + arm.config.racket.tool_offset_m)
