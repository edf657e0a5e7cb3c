"""The strike line of a plan's configurations and its joint path: walked once, or carried and checked.

The planner walks the line (``strike_path``) when it commits a plan and the plan carries
the path (StrikePlan.path_s_m, path_q_rad); the sequencer checks what it was given
(``carried_strike_path``) instead of walking again in its 100 Hz real-time process. Both
sides build the line from the same configurations with the same arithmetic
(``strike_line``), so the carried path is the one the sequencer's own walk would give,
bit for bit (tests/arm/test_strike_line.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from swingstrike.arm.puma560 import FloatArray, Puma560, angle_between
from swingstrike.arm.puma560_config import N_JOINTS
from swingstrike.arm.strike_config import StrikeTrajectoryConfig
from swingstrike.arm.strike_path import StrikePath, follow_line, line_deviation
from swingstrike.refusal import Refusal, RefusalReason


@dataclass(frozen=True, eq=False)
class StrikeLine:
    """The racket's straight line of a strike, in the stand frame: from ``p0_m`` =
    FK(q_p0) to ``p1_m`` = FK(q_p1) (``length_m`` apart along the unit ``direction``) with
    FK(q_p0)'s racket ``normal`` held fixed; the impact point FK(q_impact) projected on it
    is ``s_impact_m`` from P0."""

    p0_m: FloatArray
    p1_m: FloatArray
    normal: FloatArray
    direction: FloatArray
    length_m: float
    s_impact_m: float


@dataclass(frozen=True)
class CarriedPath:
    """A strike path as a committed plan carries it (StrikePlan.path_s_m, path_q_rad):
    the arc lengths of the samples from P0 (m) and the joint angles there (rad), row-major
    samples x 6. Not yet checked: see ``carried_strike_path``."""

    s_m: Sequence[float]
    q_rad: Sequence[float]


@dataclass(frozen=True, eq=False)
class CheckedPath:
    """A carried path that passed ``carried_strike_path``'s checks, with the racket's worst
    deviation from the line (m) and from the normal (rad) between its samples."""

    path: StrikePath
    line_deviation_m: float
    normal_deviation_rad: float


def strike_line(arm: Puma560, config: StrikeTrajectoryConfig, q_p0: FloatArray,
                q_impact: FloatArray, q_p1: FloatArray) -> StrikeLine | Refusal:
    """The line through the racket poses of (finite, 6-vector) q_p0 and q_p1, or why the
    three configurations do not make one: |P0P1| under four end margins, the impact point
    off the line by more than ``pose_tolerance_m`` or not ``end_margin_m`` inside P0P1, or
    the impact's or P1's racket normal more than ``normal_tolerance_rad`` off P0's."""
    pose0 = arm.fk(q_p0)
    pose1 = arm.fk(q_p1)
    posei = arm.fk(q_impact)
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
    return StrikeLine(p0_m=p0, p1_m=p1, normal=normal, direction=direction, length_m=length,
                      s_impact_m=s_imp)


def walk_strike_line(arm: Puma560, config: StrikeTrajectoryConfig, line: StrikeLine,
                     q_p0: FloatArray) -> StrikePath | Refusal:
    """The joint path along ``line`` from q_p0: ``follow_line`` with the config's spacing,
    joint-step bound and limit avoidance."""
    return follow_line(arm, q_p0, line.p0_m, line.direction, line.normal, line.length_m,
                       spacing_m=config.path_spacing_m,
                       max_joint_step_rad=config.max_joint_step_rad,
                       null_space_gain=config.null_space_gain, limit_zone=config.limit_zone,
                       wrist_zone_rad=config.wrist_zone_rad)


def strike_path(arm: Puma560, config: StrikeTrajectoryConfig, q_p0: ArrayLike,
                q_impact: ArrayLike, q_p1: ArrayLike) -> StrikePath | Refusal:
    """The joint path of the strike line of a plan's configurations, walked as the
    sequencer's ``plan_strike_motion`` would walk it (what a committed plan carries), or why
    there is none. The configurations must be 6 finite joint angles each (a Plan's are)."""
    qs = [np.asarray(q, dtype=float).reshape(-1) for q in (q_p0, q_impact, q_p1)]
    line = strike_line(arm, config, qs[0], qs[1], qs[2])
    if isinstance(line, Refusal):
        return line
    return walk_strike_line(arm, config, line, qs[0])


def _bad(detail: str) -> Refusal:
    return Refusal(RefusalReason.INVALID_INPUT, f"the plan's strike path: {detail}")


def carried_strike_path(arm: Puma560, config: StrikeTrajectoryConfig, line: StrikeLine,
                        q_p0: FloatArray, carried: CarriedPath) -> CheckedPath | Refusal:
    """The carried path as a StrikePath, or why it cannot be followed along ``line`` from
    q_p0: not finite, not samples x 6, fewer than 3 samples, s not strictly increasing
    from 0 to |P0P1| (within 1 um) in steps of at most ``path_spacing_m`` (INVALID_INPUT);
    its first sample not q_p0 (INCONSISTENT); a sample outside the joint limits
    (JOINT_LIMIT); the joints jumping more than ``max_joint_step_rad`` between samples (as
    ``follow_line`` refuses), or the racket leaving the line by more than
    ``line_tolerance_m`` or turning its normal more than ``normal_tolerance_rad`` between
    the samples (``line_deviation``, forward kinematics) (LINE_UNREACHABLE)."""
    s = np.asarray(carried.s_m, dtype=float).reshape(-1)
    q = np.asarray(carried.q_rad, dtype=float).reshape(-1)
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(q))):
        return _bad("NaN or infinite values")
    if s.size < 3 or q.size != s.size * N_JOINTS:
        return _bad(f"{s.size} arc lengths and {q.size} joint values are not 3 or more "
                    f"samples of {N_JOINTS} joints")
    q = q.reshape(s.size, N_JOINTS)
    steps = np.diff(s)
    if s[0] != 0.0 or not np.all(steps > 0.0) or abs(s[-1] - line.length_m) > 1e-6:
        return _bad(f"s does not increase from 0 to |P0P1| = {line.length_m:.4f} m "
                    f"(from {s[0]:.4f} to {s[-1]:.4f} m)")
    if float(np.max(steps)) > config.path_spacing_m * (1.0 + 1e-9):
        return _bad(f"samples {float(np.max(steps)) * 1e3:.1f} mm apart (at most "
                    f"{config.path_spacing_m * 1e3:.1f} mm)")
    if not np.array_equal(q[0], q_p0):
        return Refusal(RefusalReason.INCONSISTENT,
                       "the plan's strike path does not start at q_p0")
    lim = arm.limits
    if np.any(q < lim.q_min) or np.any(q > lim.q_max):
        return Refusal(RefusalReason.JOINT_LIMIT,
                       "the plan's strike path leaves the joint limits")
    jump = float(np.max(np.abs(np.diff(q, axis=0))))
    if jump > config.max_joint_step_rad:
        return Refusal(RefusalReason.LINE_UNREACHABLE,
                       f"the plan's strike path: joints jump {jump:.3f} rad between samples")
    path = StrikePath(s, q)
    dev, ndev = line_deviation(arm, path, line.p0_m, line.direction, line.normal)
    if dev > config.line_tolerance_m:
        return Refusal(RefusalReason.LINE_UNREACHABLE, f"the plan's strike path leaves the "
                                                       f"strike line by {dev * 1e3:.3f} mm")
    if ndev > config.normal_tolerance_rad:
        return Refusal(RefusalReason.LINE_UNREACHABLE,
                       f"the plan's strike path turns the racket normal "
                       f"{math.degrees(ndev):.3f} deg off P0's")
    return CheckedPath(path, dev, ndev)
