"""The planner's results: the aimed candidate of one root and the checked Plan built from it."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swingstrike.arm.puma560 import Puma560
from swingstrike.arm.strike_path import StrikePath
from swingstrike.estimation.model import MotionModel
from swingstrike.planning.geometry import StandGeometry, Vec, to_base_frame
from swingstrike.planning.kinematics import StrokeConfigurations
from swingstrike.planning.strike_time import Root
from swingstrike.planning.timing import RunUp


def nan3() -> Vec:
    """A 3-vector of NaN (a point that does not apply)."""
    return np.full(3, math.nan)


@dataclass(frozen=True)
class ModelRef:
    """Which motion model a plan used: ball index, kind, epoch, measurement count, last time."""

    ball: int
    kind: str
    epoch_s: float
    n_measurements: int
    last_time_s: float

    @classmethod
    def of(cls, m: MotionModel) -> ModelRef:
        """The reference of a model."""
        return cls(int(m.ball), str(m.kind), float(m.epoch_s), int(m.n_measurements),
                   float(m.last_time_s))


@dataclass(frozen=True)
class ExpectedErrors:
    """What the planner predicts about the strike it plans (its own consistency check).

    ``sigma_ball1_m``/``sigma_ball2_m``: 1-sigma position uncertainty of ball 1 at t_s and of
    ball 2 at the collision (the models' covariance; NaN when unused). The rest predicts
    the motion after the impact with the nominal impact law (:func:`ball_after_racket`,
    ball 1's spin taken as 0) and the same motion model kind:
    ``miss_m``: closest approach of ball 1 to its object (target surface for "target", ball
    2's surface otherwise) minus zero, i.e. <= 0 means contact; ``miss_spread_m``: the worst
    of that with the racket restitution at (1 +- scatter) x nominal; ``contact_time_s``:
    predicted first contact (NaN if none); ``plane_distance_m`` ("ball"): the contact
    point's horizontal distance from the bisecting plane; ``target_miss_m``: ball 2's
    closest approach to the target surface ("combo"; "target": = miss_m);
    ``racket_clearance_m``: smallest gap between ball 1 and the waiting / accelerating
    plate before the impact, and between ball 2 and the plate running on to P1.
    """

    sigma_ball1_m: float
    sigma_ball2_m: float
    miss_m: float
    miss_spread_m: float
    contact_time_s: float
    plane_distance_m: float
    target_miss_m: float
    racket_clearance_m: float


@dataclass(frozen=True, eq=False)
class Plan:
    """A checked strike plan: everything the sequencer needs and everything to check it.

    Times in float seconds of the monotonic clock; points and vectors in the stand frame
    unless ``_base``. ``t_s``: strike time; ``tau_s``/``t_collision_s``: the flight-time
    lead and the expected collision (operations "ball"/"combo"). ``impact_point_m``: ball
    1's centre at t_s; ``contact_point_m``: the racket face centre at the impact
    (impact point - R n); ``p0_m``/``p1_m``: the stroke ends, 0.2 m either side of the
    contact point along ``normal`` (the racket moves along its normal). ``strike_direction``:
    the horizontal unit aiming direction of the operation (the normal's horizontal part is
    along it with the paper's aiming). ``q_p0``, ``q_impact``, ``q_p1``: joint angles.
    ``racket_speed_m_s``: racket speed along the normal at the impact. ``approach_s``:
    T(q_now -> P0); ``tau3_s``: P0 -> impact; ``tau1_s`` = lead + approach + hold + tau3;
    ``slack_s`` = t_s - t_plan - tau1 - margin (> 0); ``commit_time_s`` = t_s - tau1 - margin:
    the latest moment the arm may still wait; after it the plan does not change.
    ``root_index``/``root_group``/``root_kind``: which root (:class:`Root`). ``plan_id``: the
    same while re-planning keeps the same root. ``path``: the joint path of the strike
    line from q_p0, walked once when the plan is committed (:meth:`StrikePlanner.commit`)
    and carried to the sequencer; None before (re-plans do not pay for it) and when the
    walk is refused (the sequencer's own walk then refuses the plan).
    """

    plan_id: int
    operation: str
    t_plan_s: float
    t_s: float
    tau_s: float
    t_collision_s: float
    root_index: int
    root_group: str
    root_kind: str
    aiming: str
    impact_point_m: Vec
    ball2_point_m: Vec
    target_point_m: Vec
    strike_direction: Vec
    normal: Vec
    contact_point_m: Vec
    p0_m: Vec
    p1_m: Vec
    contact_point_base_m: Vec
    normal_base: Vec
    p0_base_m: Vec
    p1_base_m: Vec
    q_p0: Vec
    q_impact: Vec
    q_p1: Vec
    racket_speed_m_s: float
    ball_velocity_before_m_s: Vec
    ball_velocity_after_m_s: Vec
    approach_s: float
    tau3_s: float
    tau1_s: float
    slack_s: float
    commit_time_s: float
    models: tuple[ModelRef, ...]
    errors: ExpectedErrors
    path: StrikePath | None = None


@dataclass
class Candidate:
    """One root aimed (:func:`swingstrike.planning.aiming.aim`), before the arm's checks:
    ball 1's centre at t_s ``centre1_m`` and ball 2's at the collision ``ball2_m`` (NaN for
    "target"), the horizontal unit ``direction`` of the operation, the racket ``normal``
    (unit) and speed ``speed_m_s`` along it, ball 1's velocity before and after the impact,
    the racket face centre ``contact_m`` and the stroke ends ``p0_m``, ``p1_m`` (stand
    frame, m); ``aiming``: the normal mode used."""

    root: Root
    aiming: str
    centre1_m: Vec
    ball2_m: Vec
    direction: tuple[float, float]
    normal: Vec
    speed_m_s: float
    v_before_m_s: Vec
    v_after_m_s: Vec
    contact_m: Vec
    p0_m: Vec
    p1_m: Vec


@dataclass(frozen=True)
class Fragile:
    """A root that is feasible to aim but not robust to the impact scatter: ball 1 (or, in
    "combo", ball 2) may miss at a corner of it (``detail`` says by how much). Taken only
    when no examined root is robust; never a reason on the wire."""

    detail: str


def make_plan(arm: Puma560, stand: StandGeometry, *, plan_id: int, operation: str, root: Root,
              cand: Candidate, qs: StrokeConfigurations, approach_s: float, run: RunUp,
              tau1_s: float, slack_s: float, margin_s: float, t_now_s: float,
              models: Sequence[MotionModel], errors: ExpectedErrors) -> Plan:
    """The Plan of a candidate that passed every check: the stroke in the arm's base frame
    too, the time budget (``commit_time_s`` = t_s - tau1 - margin) and the models used."""
    contact_b, normal_b = to_base_frame(arm, cand.contact_m, cand.normal)
    p0_b, _ = to_base_frame(arm, cand.p0_m)
    p1_b, _ = to_base_frame(arm, cand.p1_m)
    tgt = stand.targets_m.get(operation) if operation != "ball" else None
    assert normal_b is not None
    return Plan(
        plan_id=plan_id, operation=operation, t_plan_s=float(t_now_s), t_s=float(root.t_s),
        tau_s=float(root.t_collision_s - root.t_s), t_collision_s=float(root.t_collision_s),
        root_index=int(root.k), root_group=root.group, root_kind=root.kind,
        aiming=cand.aiming, impact_point_m=cand.centre1_m, ball2_point_m=cand.ball2_m,
        target_point_m=np.array(tgt, dtype=float) if tgt is not None else nan3(),
        strike_direction=np.array([cand.direction[0], cand.direction[1], 0.0]),
        normal=cand.normal, contact_point_m=cand.contact_m, p0_m=cand.p0_m, p1_m=cand.p1_m,
        contact_point_base_m=contact_b, normal_base=normal_b, p0_base_m=p0_b,
        p1_base_m=p1_b, q_p0=qs.q_p0, q_impact=qs.q_impact, q_p1=qs.q_p1,
        racket_speed_m_s=float(cand.speed_m_s), ball_velocity_before_m_s=cand.v_before_m_s,
        ball_velocity_after_m_s=cand.v_after_m_s, approach_s=float(approach_s),
        tau3_s=float(run.tau3_s), tau1_s=float(tau1_s), slack_s=float(slack_s),
        commit_time_s=float(root.t_s - tau1_s - margin_s),
        models=tuple(ModelRef.of(m) for m in models), errors=errors)
