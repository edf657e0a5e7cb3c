"""Jerk-limited joint moves (ruckig): joint states, timed trajectories, approaches and stops."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import ruckig
from numpy.typing import ArrayLike

from swingstrike.arm.puma560 import FloatArray
from swingstrike.arm.puma560_config import N_JOINTS, JointLimits
from swingstrike.refusal import Refusal, RefusalReason

#: the ruckig results that are a trajectory
OK_RESULTS = (ruckig.Result.Working, ruckig.Result.Finished)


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


def approach_trajectory(start: JointState, q_target: FloatArray, limits: JointLimits,
                        fraction: float) -> ruckig.Trajectory | Refusal:
    """Time-optimal jerk-limited joint move from ``start`` to rest at ``q_target``, using
    ``fraction`` of each limit (the approach to P0, or a return to the ready pose)."""
    otg = ruckig.Ruckig(N_JOINTS)
    inp = _to_rest_input(start.q, start.dq, start.ddq, limits, fraction)
    inp.target_position = q_target.tolist()
    traj = ruckig.Trajectory(N_JOINTS)
    result = otg.calculate(inp, traj)
    if result not in OK_RESULTS:
        return Refusal(RefusalReason.TRAJECTORY, f"ruckig could not reach P0 ({result})")
    # ruckig's community version does not enforce position limits: check the extrema
    for j, ext in enumerate(traj.position_extrema):
        if ext.min < limits.q_min[j] - 1e-9 or ext.max > limits.q_max[j] + 1e-9:
            return Refusal(RefusalReason.JOINT_LIMIT,
                           f"the way to P0 from the current motion passes joint {j + 1}'s "
                           f"limit ({math.degrees(ext.min):.1f}..{math.degrees(ext.max):.1f} "
                           f"deg)")
    return traj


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
    if result not in OK_RESULTS:
        return Refusal(RefusalReason.TRAJECTORY, f"ruckig could not plan the stop ({result})")
    return JointTrajectory(state.t_s, traj)
