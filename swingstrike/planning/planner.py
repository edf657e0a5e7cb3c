"""The strike planner (paper sections 5, 6): motion models in, a checked plan or a refusal out."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from swingstrike.arm.puma560 import IkFailure, IkFailureReason, Puma560
from swingstrike.arm.puma560_config import N_JOINTS
from swingstrike.arm.strike_trajectory import StrikeTrajectoryConfig
from swingstrike.estimation.model import (
    MotionModel,
    position_sigma_at,
    positions,
    state_at,
)
from swingstrike.planning.geometry import (
    BallGeometry,
    ImpactConfig,
    StandGeometry,
    Vec,
    aim_racket,
    ball_after_ball,
    ball_after_racket,
    ball_centre,
    ball_velocity,
    bisector_plane,
    contact_point,
    required_velocity,
    string_axis,
    stroke_points,
    target_ball_speed,
    to_base_frame,
    unit_xy,
)
from swingstrike.planning.strike_time import (
    OPERATIONS,
    Root,
    StrikeTimeConfig,
    TauTable,
    ball_roots,
    bisector_roots,
    combo_roots,
    target_roots,
)
from swingstrike.planning.kinematics import StrokeKinematics
from swingstrike.planning.roots import bracketed_root
from swingstrike.planning.timing import ArmTiming, RunUp, reach_radius_m

NORMAL_MODES = ("line", "compensate")
#: A remembered kinematic failure applies to a root whose contact point is within this (m).
_FAIL_MATCH_M = 0.01
BALL_AIMINGS = ("bisector", "line")
#: _try_root's marker for a root that is feasible to aim but not robust to the scatter
_FRAGILE = object()


class RefusalReason(str, Enum):
    """Why no plan: the reason strings of a Refusal (compare with ``==`` to the string)."""

    NO_MODEL = "no model"
    NAN_MODEL = "NaN in model"
    ABSURD_MODEL = "model out of range"
    STALE_MODEL = "model too old"
    UNCERTAIN = "model too uncertain"
    INVALID_INPUT = "invalid input"
    UNKNOWN_OPERATION = "unknown operation"
    NO_TARGET = "no target for this operation"
    NO_ROOT = "no feasible root within horizon"
    UNREACHABLE = "unreachable"
    JOINT_LIMIT = "joint limit"
    SINGULAR = "singular"
    TOO_FAST = "racket speed beyond the arm's limits"
    HEIGHTS = "balls at different heights"
    RACKET_IN_PATH = "racket in the ball's path"
    TOO_LATE = "too late"


#: Failures of a root that a newer estimate of the same trial does not cure (time only
#: passes, the arm's pose and limits stay): remembered per root, unlike "model too
#: uncertain", which the next measurements may cure.
_STICKY = frozenset({_FRAGILE, RefusalReason.TOO_LATE, RefusalReason.TOO_FAST,
                     RefusalReason.RACKET_IN_PATH, RefusalReason.HEIGHTS,
                     RefusalReason.UNREACHABLE, RefusalReason.JOINT_LIMIT,
                     RefusalReason.SINGULAR})
#: a root of a new call is the remembered one when its t_s is within this (s)
_STICKY_MATCH_S = 0.05


@dataclass(frozen=True)
class Refusal:
    """No plan: ``reason`` (one of :class:`RefusalReason`), a sentence ``detail``, and the
    per-candidate reasons tried (``candidates``: (t_s, reason) pairs, earliest first)."""

    reason: RefusalReason
    detail: str
    candidates: tuple[tuple[float, str], ...] = ()

    def __bool__(self) -> bool:
        return False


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
    same while re-planning keeps the same root.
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


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the strike planner (all times s, lengths m, speeds m/s).

    ``horizon_s``: roots are looked for in [t_now, t_now + horizon]; ``max_prediction_s``:
    and not beyond the oldest model's last measurement + this. ``margin_s``: time margin
    in the budget (slack = t_s - t_now - tau1 - margin must be > 0). ``half_stroke_m``:
    |P0P1| / 2 (paper: 0.20). ``max_sigma_m``: a model more uncertain than this at t_s is
    not used. ``normal_mode``: "line" (the paper: the normal's horizontal part along the
    strike direction, the ball's sideways velocity kept) or "compensate" (ours: the normal
    chosen so that ball 1 leaves with the wanted horizontal velocity, its sideways velocity
    cancelled). ``ball_aiming``: "bisector" (the paper's improved aiming for "ball") or
    "line" (5.1). ``tau_table``: tau from the balls' distance ("ball", "combo");
    ``fallback_tau_tables``: tried in turn when no root of the tables before gives a plan.
    ``*_groups``: root groups accepted per operation. ``target_arrival_speed``:
    ball 1's speed left when it reaches the target ("target"); ``ball_speed_range``:
    allowed speeds of ball 1 after the strike; ``racket_speed_max``: cap on the racket
    speed. ``max_candidates``: roots examined per plan() call. ``root_match_tol_s``: a new
    root within this of the previous plan's t_s is the same root (plan id kept).
    ``max_joint_jump_rad``: P0 and P1 configurations must be within this of the impact one
    (the same IK branch). ``racket_clearance_m``: smallest allowed gap between ball 1 and
    the plate before the impact. ``max_deflection_m``, ``max_speed_m_s``,
    ``max_rest_offset_m``: beyond these a model is absurd. ``max_model_age_s``: a model
    whose last measurement is older than this is stale. ``robust_operations``: for these a
    root is taken only when ball 1 still reaches its object at every corner of the impact
    coefficients' scatter (restitution and friction at 1 -+ scatter x nominal):
    ``miss_spread_m <= -robust_margin_m``, and ("combo") ball 2 is predicted to reach the
    target by that margin; when no examined root is robust the earliest feasible one is
    taken (a strike that may miss beats none).
    """

    strike_time: StrikeTimeConfig = field(default_factory=StrikeTimeConfig)
    # A bat ball of ~1.2 m/s and flights up to 0.5 s (the paper capped tau at 0.3 s). A
    # slower ball is easier for the arm but its flight is longer, so the racket's 20%
    # restitution scatter moves the collision further: over 60 random orbits (the planner's
    # own prediction, ``robust_operations``) 0.8 m/s gave 19 robust "ball" plans and 1 combo
    # plan predicted to hit the target, 1.2 m/s 42 and 15; at 1.4 m/s and above the arm's
    # racket speed refuses most roots.
    tau_table: TauTable = field(
        default_factory=lambda: TauTable.physical(ball_speed_m_s=1.2, tau_max_s=0.5))
    # ... and when no root of that table is feasible (mostly: the racket speed it needs is
    # beyond the arm on those strike lines), slower bat balls in turn.
    fallback_tau_tables: tuple[TauTable, ...] = field(
        default_factory=lambda: (TauTable.physical(ball_speed_m_s=0.8, tau_max_s=0.7),
                                 TauTable.physical(ball_speed_m_s=0.6, tau_max_s=0.9)))
    trajectory: StrikeTrajectoryConfig = field(default_factory=StrikeTrajectoryConfig)
    impact: ImpactConfig = field(default_factory=ImpactConfig)
    horizon_s: float = 8.0
    max_prediction_s: float = 8.0
    margin_s: float = 0.10
    half_stroke_m: float = 0.20
    max_sigma_m: float = 0.010
    normal_mode: str = "compensate"
    ball_aiming: str = "bisector"
    target_groups: tuple[str, ...] = ("near",)
    ball_groups: tuple[str, ...] = ("opposite", "same")
    combo_groups: tuple[str, ...] = ("front",)
    target_arrival_speed_m_s: float = 0.6
    ball_speed_range_m_s: tuple[float, float] = (0.2, 2.0)
    racket_speed_max_m_s: float = 1.5
    max_candidates: int = 8
    root_match_tol_s: float = 0.25
    max_joint_jump_rad: float = 1.0
    racket_clearance_m: float = 0.0
    max_deflection_m: float = 0.8
    max_speed_m_s: float = 5.0
    max_rest_offset_m: float = 0.15
    max_model_age_s: float = 10.0
    robust_operations: tuple[str, ...] = ("target", "ball", "combo")
    robust_margin_m: float = 0.010

    def __post_init__(self) -> None:
        if self.normal_mode not in NORMAL_MODES:
            raise ValueError(f"PlannerConfig.normal_mode must be one of {NORMAL_MODES}")
        if self.ball_aiming not in BALL_AIMINGS:
            raise ValueError(f"PlannerConfig.ball_aiming must be one of {BALL_AIMINGS}")
        lo, hi = self.ball_speed_range_m_s
        pos = (self.horizon_s, self.max_prediction_s, self.half_stroke_m, self.max_sigma_m,
               self.racket_speed_max_m_s, self.root_match_tol_s, self.max_joint_jump_rad,
               self.max_deflection_m, self.max_speed_m_s, self.max_rest_offset_m,
               self.max_model_age_s, hi)
        if not all(math.isfinite(v) and v > 0.0 for v in pos) or not (0.0 <= lo < hi):
            raise ValueError(f"PlannerConfig: positive finite settings required, got {self!r}")
        if not (math.isfinite(self.margin_s) and self.margin_s >= 0.0
                and self.target_arrival_speed_m_s >= 0.0 and self.max_candidates >= 1):
            raise ValueError("PlannerConfig: margin_s, target_arrival_speed_m_s >= 0, "
                             "max_candidates >= 1")


@dataclass
class _Candidate:
    """Working state of one root while it is checked."""

    root: Root
    aiming: str
    centre1: Vec
    ball2: Vec
    direction: tuple[float, float]
    normal: Vec
    speed: float
    v_before: Vec
    v_after: Vec
    contact: Vec
    p0: Vec
    p1: Vec


def _nan3() -> Vec:
    return np.full(3, math.nan)


def _finite(*values: float) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


class StrikePlanner:
    """Plans strikes for the operations "target", "ball" and "combo" (pure logic, no I/O).

    ``plan(models, operation, t_now_s, q_current)`` returns a :class:`Plan` for the earliest
    feasible root or a :class:`Refusal`; call it again whenever the estimate improves. The
    instance remembers the last plan: a re-plan that keeps the same root keeps its plan id
    and warm-starts the inverse kinematics from it; once ``t_now`` passes the plan's
    :meth:`commit_time_s` the same plan is returned unchanged until its t_s (then it is
    forgotten). :meth:`reset` forgets it at once (new trial).
    """

    def __init__(self, config: PlannerConfig, arm: Puma560, stand: StandGeometry) -> None:
        self.config = config
        self.arm = arm
        self.stand = stand
        self.timing = ArmTiming(arm, config.trajectory)
        self.kinematics = StrokeKinematics(arm)
        self._shoulder = arm.base_to_stand_point(np.zeros(3))
        self._reach = reach_radius_m(arm)
        self._plate_radius = float(math.hypot(*arm.config.racket.plate_half_size_m))
        self._last: Plan | None = None
        self._next_id = 1
        #: kinematic failures of earlier calls: (operation, t_s, contact point, reason, detail)
        self._failed: list[tuple[str, float, Vec, RefusalReason, str]] = []
        #: failures a newer estimate does not cure: (operation, table, t_s, reason, detail)
        self._sticky: list[tuple[str, int, float, object, str]] = []

    # ------------------------------------------------------------------ public
    def reset(self) -> None:
        """Forget the last plan and the remembered kinematic failures (a new trial)."""
        self._last = None
        self._failed = []
        self._sticky = []

    def withdraw(self, plan: Plan, why: str) -> None:
        """Drop ``plan`` (its root is remembered as too late, so re-planning moves on to the
        next one): for a caller that finds, on its own clock, that the plan can no longer be
        executed in time."""
        if self._last is plan:
            self._last = None
        self._remember(plan.operation, plan.t_s, plan.contact_point_m, RefusalReason.TOO_LATE,
                       why)

    def commit_time_s(self, plan: Plan) -> float:
        """The time after which ``plan`` must not change: the arm must leave for P0 then,
        t_s - tau1 - margin (tau1 includes the command lead)."""
        return plan.t_s - plan.tau1_s - self.config.margin_s

    def plan(self, models: Sequence[MotionModel | None], operation: str, t_now_s: float,
             q_current: np.ndarray) -> Plan | Refusal:
        """The plan for the earliest feasible root of ``operation``, or why there is none.

        ``models``: [ball 1, ball 2] (ball 2 unused by "target"); ``t_now_s``: the time the
        plan is made for (s, the models' clock); ``q_current``: the arm's joint angles (rad),
        assumed at rest. Never raises for bad input: it becomes a Refusal.
        """
        try:
            return self._plan(models, operation, t_now_s, q_current)
        except (ValueError, ArithmeticError, TypeError, IndexError) as exc:   # never raise:
            # bad input that slipped past the checks (e.g. a nonlinear model whose params
            # leave its sphere, found only when it is integrated) becomes a refusal
            return Refusal(RefusalReason.INVALID_INPUT, f"planning failed: {exc}")

    # ------------------------------------------------------------------ validation
    def _check_inputs(self, models: Sequence[MotionModel | None], operation: str,
                      t_now_s: float, q_current: np.ndarray
                      ) -> tuple[list[MotionModel], np.ndarray] | Refusal:
        if not isinstance(operation, str) or operation not in OPERATIONS:
            return Refusal(RefusalReason.UNKNOWN_OPERATION,
                           f"operation {operation!r} is not one of {OPERATIONS}")
        if not _finite(t_now_s):
            return Refusal(RefusalReason.INVALID_INPUT, f"t_now_s must be finite, got {t_now_s!r}")
        try:
            q = np.asarray(q_current, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            return Refusal(RefusalReason.INVALID_INPUT, "q_current must be 6 numbers")
        if q.shape != (N_JOINTS,) or not np.all(np.isfinite(q)):
            return Refusal(RefusalReason.INVALID_INPUT, "q_current must be 6 finite angles")
        if not self.arm.within_limits(q):
            return Refusal(RefusalReason.INVALID_INPUT, "q_current is outside the joint limits")
        need = 1 if operation == "target" else 2
        if not isinstance(models, Sequence) or len(models) < need:
            return Refusal(RefusalReason.NO_MODEL, f"operation {operation!r} needs {need} "
                                                   f"model(s)")
        used: list[MotionModel] = []
        for i in range(need):
            m = models[i]
            if not isinstance(m, MotionModel):
                return Refusal(RefusalReason.NO_MODEL, f"no model for ball {i + 1}")
            bad = self._check_model(m, i, t_now_s)
            if bad is not None:
                return bad
            used.append(m)
        if need == 2 and used[0].ball == used[1].ball:
            return Refusal(RefusalReason.INVALID_INPUT, "both models are of the same ball")
        if operation in ("target", "combo") and operation not in self.stand.targets_m:
            return Refusal(RefusalReason.NO_TARGET, f"the stand has no target for {operation!r}")
        return used, q

    def _check_model(self, m: MotionModel, i: int, t_now_s: float) -> Refusal | None:
        cfg = self.config
        scalars = (m.epoch_s, m.alpha_per_s, m.omega_rad_s, m.rest_x_m, m.rest_y_m,
                   m.last_time_s, m.first_time_s)
        if not _finite(*scalars) or not np.all(np.isfinite(m.params)) or not np.all(
                np.isfinite(m.covariance)):
            return Refusal(RefusalReason.NAN_MODEL, f"ball {i + 1}'s model has a NaN or inf")
        if not (0.3 < m.omega_rad_s < 20.0 and 0.0 <= m.alpha_per_s < 1.0):
            return Refusal(RefusalReason.ABSURD_MODEL, f"ball {i + 1}: omega {m.omega_rad_s} "
                                                       f"or alpha {m.alpha_per_s} out of range")
        p = [float(v) for v in m.params]
        if m.kind == "linear":
            amp = math.hypot(math.hypot(p[0], p[1]), math.hypot(p[2], p[3]))
            speed = m.omega_rad_s * amp
        else:
            amp, speed = math.hypot(p[0], p[1]), math.hypot(p[2], p[3])
        if amp > cfg.max_deflection_m or speed > cfg.max_speed_m_s:
            return Refusal(RefusalReason.ABSURD_MODEL,
                           f"ball {i + 1}: deflection {amp:.3f} m / speed {speed:.3f} m/s "
                           f"beyond {cfg.max_deflection_m} m / {cfg.max_speed_m_s} m/s")
        rest = self.stand.balls[i].rest_m
        off = math.hypot(m.rest_x_m - rest[0], m.rest_y_m - rest[1])
        if off > cfg.max_rest_offset_m:
            return Refusal(RefusalReason.ABSURD_MODEL, f"ball {i + 1}: rest position "
                                                       f"{off:.3f} m from the stand's")
        if abs(m.epoch_s - t_now_s) > 1e4:
            return Refusal(RefusalReason.ABSURD_MODEL, f"ball {i + 1}: epoch {m.epoch_s} s is "
                                                       f"far from t_now {t_now_s} s")
        if m.last_time_s > t_now_s + 1.0:
            return Refusal(RefusalReason.ABSURD_MODEL, f"ball {i + 1}: measurements from the "
                                                       f"future ({m.last_time_s - t_now_s:.2f} s)")
        if t_now_s - m.last_time_s > cfg.max_model_age_s:
            return Refusal(RefusalReason.STALE_MODEL, f"ball {i + 1}: last measurement "
                                                      f"{t_now_s - m.last_time_s:.2f} s ago")
        return None

    # ------------------------------------------------------------------ planning
    def _plan(self, models: Sequence[MotionModel | None], operation: str, t_now_s: float,
              q_current: np.ndarray) -> Plan | Refusal:
        checked = self._check_inputs(models, operation, t_now_s, q_current)
        if isinstance(checked, Refusal):
            return checked
        used, q_now = checked
        last = self._last
        if last is not None:
            if t_now_s >= last.t_s or last.operation != operation:
                self._last = last = None
            elif t_now_s >= self.commit_time_s(last):
                return last
        if self._failed and self._failed[0][0] != operation:
            self._failed = []
        if self._sticky and self._sticky[0][0] != operation:
            self._sticky = []
        cfg = self.config
        t_lo = t_now_s + self.timing.lead_s + self.timing.hold_s
        t_hi = min(t_now_s + cfg.horizon_s,
                   min(m.last_time_s for m in used) + cfg.max_prediction_s)
        failures: list[tuple[float, str, RefusalReason, str]] = []
        fragile: list[tuple[int, Root]] = []   # (table, root) that would miss at a corner
        robust = operation in cfg.robust_operations
        tables = [cfg.tau_table]
        if operation != "target":
            tables.extend(cfg.fallback_tau_tables)
        for k, table in enumerate(tables):
            for n_seen, root in enumerate(self._roots(operation, used, t_lo, t_hi, table)):
                if n_seen >= cfg.max_candidates:
                    break
                out = self._try_root(root, operation, used, t_now_s, q_now, robust, k)
                if isinstance(out, Plan):
                    self._last = out
                    return out
                if out[0] is _FRAGILE:
                    fragile.append((k, root))
                    continue
                reason, detail = out
                failures.append((root.t_s, f"{reason.value}: {detail}", reason, detail))
        # no robust root: the earliest fragile one that is feasible (a strike that may
        # miss beats none; a later fragile one is not better enough to wait for)
        for k, root in fragile:
            out = self._try_root(root, operation, used, t_now_s, q_now, False, k)
            if isinstance(out, Plan):
                self._last = out
                return out
            reason, detail = out
            failures.append((root.t_s, f"{reason.value}: {detail}", reason, detail))
        failures.sort(key=lambda f: f[0])
        cands = tuple((t, text) for t, text, _, _ in failures)
        if not failures:
            return Refusal(RefusalReason.NO_ROOT,
                           f"no root of the {operation!r} equation in the accepted groups "
                           f"within [{t_lo - t_now_s:.2f}, {t_hi - t_now_s:.2f}] s", cands)
        chosen = next((f for f in failures if f[2] != RefusalReason.TOO_LATE), failures[0])
        return Refusal(chosen[2], f"t_s = +{chosen[0] - t_now_s:.3f} s: {chosen[3]} "
                                  f"({len(failures)} root(s) tried)", cands)

    def _roots(self, operation: str, used: list[MotionModel], t_lo: float,
               t_hi: float, tau_table: TauTable) -> Iterator[Root]:
        cfg = self.config
        st = cfg.strike_time
        m1 = used[0]
        if operation == "target":
            tgt = self.stand.targets_m["target"]
            for r in target_roots(m1, (tgt[0], tgt[1]), t_lo, t_hi, st):
                if r.group in cfg.target_groups:
                    yield r
            return
        m2 = used[1]
        if operation == "ball":
            if cfg.ball_aiming == "bisector":
                plane = bisector_plane((m1.rest_x_m, m1.rest_y_m), (m2.rest_x_m, m2.rest_y_m))
                gen = bisector_roots(m1, m2, plane, self.stand.balls[1].radius_m, t_lo, t_hi,
                                     tau_table, st)
            else:
                gen = ball_roots(m1, m2, t_lo, t_hi, tau_table, st)
            for r in gen:
                if r.group in cfg.ball_groups:
                    yield r
            return
        tgt = self.stand.targets_m["combo"]
        for r in combo_roots(m1, m2, (tgt[0], tgt[1]), t_lo, t_hi, tau_table, st):
            if r.group in cfg.combo_groups:
                yield r

    def _try_root(self, root: Root, operation: str, used: list[MotionModel], t_now_s: float,
                  q_now: np.ndarray, robust: bool = False, table: int = 0
                  ) -> Plan | tuple[RefusalReason | object, str]:
        """Check one root (``table``: which tau table it came from); a failure that newer
        estimates will not cure is remembered for the rest of the trial, so that re-planning
        at the estimator's rate does not redo it (see :attr:`_STICKY`)."""
        for op, tb, t_f, reason, detail in self._sticky:
            if (op == operation and tb == table and abs(t_f - root.t_s) < _STICKY_MATCH_S
                    and (robust or reason is not _FRAGILE)):
                return reason, detail
        out = self._check_root(root, operation, used, t_now_s, q_now, robust)
        if not isinstance(out, Plan) and out[0] in _STICKY:
            self._sticky.append((operation, table, root.t_s, out[0], out[1]))
            if len(self._sticky) > 64:
                self._sticky.pop(0)
        return out

    def _check_root(self, root: Root, operation: str, used: list[MotionModel], t_now_s: float,
                    q_now: np.ndarray, robust: bool) -> Plan | tuple[RefusalReason | object, str]:
        cfg = self.config
        m1 = used[0]
        m2 = used[1] if len(used) > 1 else None
        sigma1 = position_sigma_at(m1, root.t_s)
        sigma2 = position_sigma_at(m2, root.t_collision_s) if m2 is not None else math.nan
        worst = max(sigma1, sigma2 if m2 is not None else 0.0)
        if not worst <= cfg.max_sigma_m:
            return (RefusalReason.UNCERTAIN,
                    f"sigma {worst * 1e3:.1f} mm at t_s > {cfg.max_sigma_m * 1e3:.1f} mm")
        cand = self._aim(root, operation, m1, m2)
        if isinstance(cand, tuple):
            return cand
        misses = None
        if robust:
            misses = self._misses(operation, root, cand, m1, m2)
            spread = max(misses[0])
            if not spread <= -cfg.robust_margin_m:
                return (_FRAGILE, f"misses by {spread * 1e3:+.1f} mm at a corner of the "
                                  f"impact scatter")
            if operation == "combo":
                assert m2 is not None
                t_miss = self._combo_target_miss(m1, m2, misses)
                if not t_miss <= -cfg.robust_margin_m:
                    return (_FRAGILE, f"ball 2 would miss the target by {t_miss * 1e3:+.1f} mm")
        if cand.speed > cfg.racket_speed_max_m_s:
            return (RefusalReason.TOO_FAST, f"racket speed {cand.speed:.3f} m/s > "
                                            f"{cfg.racket_speed_max_m_s:.3f} m/s")
        if float(np.linalg.norm(cand.contact - self._shoulder)) > self._reach or float(
                np.linalg.norm(cand.p0 - self._shoulder)) > self._reach:
            return (RefusalReason.UNREACHABLE, "the strike point is beyond the arm's reach")
        # the racket cannot be faster than V on the run-up: tau3 >= L / V
        tau1_lo = self.timing.lead_s + self.timing.hold_s + cfg.half_stroke_m / cand.speed
        if root.t_s - t_now_s <= tau1_lo + cfg.margin_s:
            return (RefusalReason.TOO_LATE, f"t_s - t_now = {root.t_s - t_now_s:.3f} s < "
                                            f"lower bound of tau1 + margin "
                                            f"{tau1_lo + cfg.margin_s:.3f} s")
        for op, t_f, c_f, reason, detail in self._failed:
            if (op == operation and abs(t_f - root.t_s) < cfg.root_match_tol_s
                    and float(np.linalg.norm(c_f - cand.contact)) < _FAIL_MATCH_M):
                return reason, f"{detail} (as at the previous call)"
        qs = self._configurations(cand, q_now)
        if isinstance(qs, tuple) and len(qs) == 2 and isinstance(qs[0], RefusalReason):
            self._remember(operation, root.t_s, cand.contact, qs[0], qs[1])
            return qs
        q_p0, q_imp, q_p1 = qs   # type: ignore[misc]
        approach = self.timing.approach_s(q_now, q_p0)
        if approach is None:
            return (RefusalReason.JOINT_LIMIT, "no joint move from q_current to P0")
        run = self.timing.run_up(q_p0, q_imp, q_p1, cfg.half_stroke_m, cand.speed)
        if isinstance(run, str):
            return (RefusalReason.TOO_FAST, run)
        tau1 = self.timing.lead_s + approach + self.timing.hold_s + run.tau3_s
        slack = root.t_s - t_now_s - tau1 - cfg.margin_s
        if not slack > 0.0:
            self._remember(operation, root.t_s, cand.contact, RefusalReason.TOO_LATE,
                           f"t_s - t_now < tau1 + margin = {tau1 + cfg.margin_s:.3f} s")
            return (RefusalReason.TOO_LATE,
                    f"t_s - t_now = {root.t_s - t_now_s:.3f} s < tau1 + margin = "
                    f"{tau1 + cfg.margin_s:.3f} s (lead {self.timing.lead_s:.3f}, approach "
                    f"{approach:.3f}, hold {self.timing.hold_s:.3f}, run-up {run.tau3_s:.3f})")
        clearance = self._racket_clearance(m1, m2, cand, root.t_s, root.t_collision_s, run)
        t_arrive = root.t_s - run.tau3_s - self.timing.hold_s
        approach_gap = self._approach_clearance(m1, m2, q_now, q_p0, t_arrive - approach, t_arrive)
        if approach_gap < cfg.racket_clearance_m + 0.01:
            return (RefusalReason.RACKET_IN_PATH,
                    f"on its way to P0 the plate comes within {approach_gap * 1e3:.1f} mm of a ball")
        if clearance < cfg.racket_clearance_m:
            return (RefusalReason.RACKET_IN_PATH,
                    f"a ball comes within {clearance * 1e3:.1f} mm of the plate")
        errors = self._expected_errors(operation, root, cand, m1, m2, sigma1, sigma2, clearance,
                                       misses)
        return self._make_plan(operation, root, cand, (q_p0, q_imp, q_p1), approach, run,
                               tau1, slack, t_now_s, used, errors)

    def _remember(self, operation: str, t_s: float, contact: Vec, reason: RefusalReason,
                  detail: str) -> None:
        """Remember a failure that costs inverse kinematics, so that re-planning (0.5 mm
        newer estimates) does not redo it: the same root (t_s within root_match_tol_s) with
        the contact point within 1 cm fails the same way. Too late stays too late."""
        self._failed.append((operation, t_s, contact.copy(), reason, detail))
        if len(self._failed) > 32:
            self._failed.pop(0)

    # ------------------------------------------------------------------ aiming
    def _aim(self, root: Root, operation: str, m1: MotionModel,
             m2: MotionModel | None) -> _Candidate | tuple[RefusalReason, str]:
        """Impact point, strike direction, wanted velocity of ball 1, racket normal and speed."""
        cfg = self.config
        b1, b2 = self.stand.balls
        t_s = root.t_s
        dx, dy, vx, vy = state_at(m1, t_s)
        rest1 = (m1.rest_x_m, m1.rest_y_m)
        centre1 = ball_centre(b1, rest1, dx, dy)
        if not np.all(np.isfinite(centre1)):
            return (RefusalReason.ABSURD_MODEL, "ball 1 off its sphere at t_s")
        v_before = ball_velocity(b1, dx, dy, vx, vy)
        ball2 = _nan3()
        if operation == "target":
            c = self.stand.targets_m["target"]
            u = unit_xy(c[0] - rest1[0], c[1] - rest1[1])
            if u is None:
                return (RefusalReason.NO_TARGET, "the target is at ball 1's rest position")
            s0 = dx * u[0] + dy * u[1]
            s_hit = math.hypot(c[0] - rest1[0], c[1] - rest1[1]) - (
                self.stand.target_radius_m + b1.radius_m)
            lam = target_ball_speed(s0, s_hit, m1.omega_rad_s, cfg.target_arrival_speed_m_s)
            want = (lam * u[0], lam * u[1])
            direction = u
            arrive = None
        else:
            assert m2 is not None
            t_c = root.t_collision_s
            tau = t_c - t_s
            d2x, d2y, _, _ = state_at(m2, t_c)
            ball2 = ball_centre(b2, (m2.rest_x_m, m2.rest_y_m), d2x, d2y)
            if operation == "ball":
                aim_dir = unit_xy(ball2[0] - centre1[0], ball2[1] - centre1[1])
                direction = aim_dir  # type: ignore[assignment]
            else:
                c = self.stand.targets_m["combo"]
                aim_dir = unit_xy(c[0] - ball2[0], c[1] - ball2[1])
                direction = unit_xy(c[0] - centre1[0], c[1] - centre1[1])  # type: ignore
                if cfg.normal_mode == "compensate" and aim_dir is not None:
                    aim_dir = self._combo_line_of_centres(m1, m2, t_s, t_c, (dx, dy), ball2,
                                                          aim_dir)
            if aim_dir is None or direction is None:
                return (RefusalReason.NO_ROOT, "degenerate geometry at the root")
            if tau <= 0.0:
                return (RefusalReason.NO_ROOT, "the balls touch at t_s (tau = 0)")
            offset = self._contact_offset(rest1, ball2, aim_dir)
            if offset is None:
                return (RefusalReason.HEIGHTS, "ball 1 would pass over or under ball 2 "
                                               "(their heights differ by more than 2 R there)")
            arrive = (ball2[0] - offset[0] * aim_dir[0] - rest1[0],
                      ball2[1] - offset[0] * aim_dir[1] - rest1[1])
            w = required_velocity((dx, dy), arrive, tau, m1.alpha_per_s, m1.omega_rad_s)
            if w is None:
                return (RefusalReason.NO_ROOT, f"flight of {tau:.3f} s: no aim")
            want = w
        lo, hi = cfg.ball_speed_range_m_s
        want_speed = math.hypot(*want)
        if operation != "target" and not lo <= want_speed <= hi:
            return (RefusalReason.TOO_FAST, f"ball 1 would need {want_speed:.3f} m/s after "
                                            f"the strike (allowed {lo}..{hi} m/s)")
        line = direction if cfg.normal_mode == "line" else None
        aim = aim_racket(v_before, dx, dy, b1, want, cfg.impact, line_xy=line)
        if aim is None:
            return (RefusalReason.TOO_FAST, "no racket speed > 0 gives the wanted ball velocity")
        normal, speed, v_after = aim
        if line is None and arrive is not None:
            aim = self._correct_aim(root, m1, b1, (dx, dy), v_before, want, arrive, v_after)
            if aim is not None:
                normal, speed, v_after = aim
        contact = contact_point(centre1, normal, b1.radius_m)
        p0, p1 = stroke_points(contact, normal, cfg.half_stroke_m)
        return _Candidate(root=root, aiming=cfg.normal_mode, centre1=centre1, ball2=ball2,
                          direction=direction, normal=normal, speed=speed, v_before=v_before,
                          v_after=v_after, contact=contact, p0=p0, p1=p1)

    def _contact_offset(self, rest1: tuple[float, float], ball2: Vec,
                        m: tuple[float, float]) -> tuple[float, float] | None:
        """Horizontal distance s_h between the centres when ball 1 touches ball 2 coming along
        the horizontal unit m: the centres are 2R apart in 3-D and the balls hang at different
        heights (ball 1 at P2 - s_h m on its own sphere), so s_h = sqrt(4 R^2 - dz^2) with
        dz = z1 - z2, solved by fixed point; returns (s_h, dz). None when |dz| > 0.95 x 2R (ball 1 would pass
        over or under ball 2, or hit its string: the paper's reason for the bisecting plane)."""
        b1, b2 = self.stand.balls
        contact = b1.radius_m + b2.radius_m
        s_h = contact
        dz = 0.0
        l1 = b1.string_length_m
        for _ in range(3):
            dx = float(ball2[0]) - s_h * m[0] - rest1[0]
            dy = float(ball2[1]) - s_h * m[1] - rest1[1]
            h2 = l1 * l1 - dx * dx - dy * dy
            if h2 <= 0.0:
                return None
            dz = b1.pivot_z_m - math.sqrt(h2) - float(ball2[2])
            if abs(dz) > 0.95 * contact:
                return None
            s_h = math.sqrt(contact * contact - dz * dz)
        return s_h, dz

    def _combo_line_of_centres(self, m1: MotionModel, m2: MotionModel, t_s: float, t_c: float,
                               d1: tuple[float, float], ball2: Vec,
                               first: tuple[float, float]) -> tuple[float, float]:
        """Operation 3, ours: the direction m of the line of centres at the collision that
        sends ball 2 to the target, allowing for ball 2's own velocity and its pendulum.

        The paper makes m point from ball 2 to the target; ball 2 then keeps its sideways
        velocity and misses (its ~50%). Here m = (cos phi, sin phi) solves
        v2'(phi) x w2(phi) = 0: ball 1 is aimed to touch ball 2 at P2(t_c) - s_h m after
        tau = t_c - t_s (shooting, :func:`required_velocity`; s_h from
        :meth:`_contact_offset`), arriving at v1; ball 2 leaves with
        v2' = v2 + (1 + e)/2 ((v1 - v2) . l) l_h (l the 3-D line of centres,
        :func:`ball_after_ball`); w2 is the velocity of the same speed that takes ball 2 on
        its pendulum to the target's surface (:func:`_shoot_at_speed`). phi is bracketed
        within +-0.6 rad of the paper's direction and refined by Brent's method; the paper's m
        when there is no solution.
        """
        b1, b2 = self.stand.balls
        cfg = self.config
        c = self.stand.targets_m["combo"]
        rest1 = (m1.rest_x_m, m1.rest_y_m)
        rest2 = (m2.rest_x_m, m2.rest_y_m)
        tau = t_c - t_s
        e2x, e2y, v2x, v2y = state_at(m2, t_c)
        v2z = float(ball_velocity(b2, e2x, e2y, v2x, v2y)[2])
        x2, y2 = float(ball2[0]), float(ball2[1])
        k = unit_xy(c[0] - x2, c[1] - y2)
        if k is None:
            return first
        reach = self.stand.target_radius_m + b2.radius_m
        goal = (c[0] - reach * k[0] - rest2[0], c[1] - reach * k[1] - rest2[1])
        d2 = (x2 - rest2[0], y2 - rest2[1])
        dist = math.hypot(goal[0] - d2[0], goal[1] - d2[1])
        contact = b1.radius_m + b2.radius_m
        e_bb = cfg.impact.ball_restitution

        def mismatch(phi: float) -> float:
            m = (math.cos(phi), math.sin(phi))
            off = self._contact_offset(rest1, ball2, m)
            if off is None:
                return math.nan
            s_h, dz = off
            arrive = (x2 - s_h * m[0] - rest1[0], y2 - s_h * m[1] - rest1[1])
            w1 = required_velocity(d1, arrive, tau, m1.alpha_per_s, m1.omega_rad_s)
            if w1 is None:
                return math.nan
            post = post_impact_model(m1, t_s, d1[0], d1[1], w1[0], w1[1])
            e1x, e1y, v1x, v1y = state_at(post, t_c)
            v1z = float(ball_velocity(b1, e1x, e1y, v1x, v1y)[2])
            # the 3-D line of centres l = (s_h m, -dz) / 2R, from ball 1 to ball 2
            cos_h = s_h / contact
            rel = ((v1x - v2x) * m[0] + (v1y - v2y) * m[1]) * cos_h - (v1z - v2z) * dz / contact
            if rel <= 0.0:
                return math.nan
            delta = 0.5 * (1.0 + e_bb) * rel * cos_h
            ax, ay = v2x + delta * m[0], v2y + delta * m[1]
            sp = math.hypot(ax, ay)
            w2 = _shoot_at_speed(d2, goal, sp, dist, m2.alpha_per_s, m2.omega_rad_s)
            if w2 is None or sp == 0.0:
                return math.nan
            return (ax * w2[1] - ay * w2[0]) / (sp * math.hypot(*w2))

        phi0 = math.atan2(first[1], first[0])
        phis = phi0 + np.linspace(-0.6, 0.6, 7)
        vals = [mismatch(float(p)) for p in phis]
        best: float | None = None
        for i in range(len(phis) - 1):
            a, b = vals[i], vals[i + 1]
            if math.isfinite(a) and math.isfinite(b) and a * b <= 0.0:
                try:
                    r = float(bracketed_root(mismatch, float(phis[i]), float(phis[i + 1]),
                                              xtol=1e-5))
                except ValueError:
                    continue
                if best is None or abs(r - phi0) < abs(best - phi0):
                    best = r
        if best is None:
            return first
        return math.cos(best), math.sin(best)

    def _correct_aim(self, root: Root, m1: MotionModel, b1: BallGeometry,
                     d0: tuple[float, float], v_before: Vec, want: tuple[float, float],
                     arrive: tuple[float, float], v_after: Vec
                     ) -> tuple[Vec, float, Vec] | None:
        """One shooting correction on the model's own dynamics (matters for the nonlinear
        kind): the miss of ball 1's predicted arrival, divided by the linear sensitivity
        d(arrival)/d(v0) = e^{-a T} sin(w T) / w, is added to the wanted velocity."""
        if m1.kind == "linear":
            return None
        tau = root.t_collision_s - root.t_s
        post = post_impact_model(m1, root.t_s, d0[0], d0[1], float(v_after[0]), float(v_after[1]))
        pos = positions(post, root.t_collision_s)[0]
        ex = arrive[0] + m1.rest_x_m - pos[0]
        ey = arrive[1] + m1.rest_y_m - pos[1]
        sens = math.exp(-m1.alpha_per_s * tau) * math.sin(m1.omega_rad_s * tau) / m1.omega_rad_s
        if abs(sens) < 1e-6:
            return None
        w2 = (want[0] + ex / sens, want[1] + ey / sens)
        return aim_racket(v_before, d0[0], d0[1], b1, w2, self.config.impact, line_xy=None)

    # ------------------------------------------------------------------ kinematics
    def _configurations(self, cand: _Candidate, q_now: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | tuple[RefusalReason, str]:
        """Joint angles at P0, the impact and P1 (:class:`StrokeKinematics`: the arm's
        closed-form IK nearest q_now for the impact, or warm-started from the previous plan
        of the same root, then the strike line walked to P0 and P1 on that branch); joint
        limits with the arm's margin and its singularity margin; P0 and P1 within
        ``max_joint_jump_rad`` of the impact configuration."""
        last = self._last
        warm = None
        if last is not None and abs(last.t_s - cand.root.t_s) < self.config.root_match_tol_s:
            warm = (last.q_p0, last.q_impact, last.q_p1)
        sol = self.kinematics.solve(cand.contact, cand.p0, cand.p1, cand.normal, q_now, warm)
        if isinstance(sol, IkFailure):
            return _ik_refusal(sol, "stroke")
        for where, q in (("P0", sol.q_p0), ("P1", sol.q_p1)):
            jump = float(np.max(np.abs(q - sol.q_impact)))
            if jump > self.config.max_joint_jump_rad:
                return (RefusalReason.UNREACHABLE, f"{where}: joints move {jump:.2f} rad from "
                                                   f"the impact configuration")
        return sol.q_p0, sol.q_impact, sol.q_p1

    def _racket_clearance(self, m1: MotionModel, m2: MotionModel | None, cand: _Candidate,
                          t_s: float, t_collision_s: float, run: RunUp) -> float:
        """Smallest gap (m) between a ball and the plate (a disc of the plate's half
        diagonal): ball 1 while the plate holds at P0 and runs up (until 30 ms before the
        impact, where the gap closes by design), and ball 2 ("ball", "combo") while the
        plate runs on to P1 after the impact (taken as a uniform deceleration from V to rest
        over the half stroke, T = 2 L / V) until the expected collision."""
        b1, b2 = self.stand.balls
        n = cand.normal
        t_start = t_s - run.tau3_s
        t0 = t_start - self.timing.hold_s
        t1 = t_s - 0.03
        gap = math.inf
        if t1 > t0:
            ts = np.linspace(t0, t1, 24)
            s = np.array([run.s_at(t - t_start) for t in ts])
            gap = self._plate_gap(_centres(m1, b1, ts), cand.p0, n, s) - b1.radius_m
        if m2 is not None and t_collision_s > t_s:
            ln = self.config.half_stroke_m
            v = cand.speed
            ts = np.linspace(t_s, t_collision_s + 0.05, 16)
            dt = np.minimum(ts - t_s, 2.0 * ln / v)
            s = ln + v * dt - v * v * dt * dt / (4.0 * ln)
            gap2 = self._plate_gap(_centres(m2, b2, ts), cand.p0, n, s) - b2.radius_m
            gap = min(gap, gap2)
        return gap

    def _approach_clearance(self, m1: MotionModel, m2: MotionModel | None, q_now: np.ndarray,
                            q_p0: np.ndarray, t_depart: float, t_arrive: float) -> float:
        """Smallest gap (m) between a ball and the plate (a disc of its half diagonal) on the
        way from the current pose to P0: the joint move is taken as the straight joint-space
        path with a smooth (3 s^2 - 2 s^3) time law over [t_depart, t_arrive], which is what
        a synchronised jerk-limited move from rest to rest nearly is."""
        gap = math.inf
        if not t_arrive > t_depart:
            return gap
        k = np.linspace(0.0, 1.0, 13)
        ts = t_depart + k * (t_arrive - t_depart)
        u = 3.0 * k * k - 2.0 * k ** 3
        half_diag = self._plate_radius
        for model, ball in ((m1, self.stand.balls[0]), (m2, self.stand.balls[1])):
            if model is None:
                continue
            centres = _centres(model, ball, ts)
            for j in range(len(ts)):
                pose = self.arm.fk(q_now + u[j] * (q_p0 - q_now))
                rel = centres[j] - pose.position_m
                along = float(rel @ pose.normal)
                radial = float(np.linalg.norm(rel - along * pose.normal))
                d = math.hypot(abs(along), max(0.0, radial - half_diag))
                gap = min(gap, d - ball.radius_m)
        return gap

    def _plate_gap(self, balls: np.ndarray, p0: Vec, n: Vec, s: np.ndarray) -> float:
        """Smallest distance (m) of the points ``balls`` (k, 3) from the plate disc centred at
        P0 + s_k n with normal n."""
        rel = balls - (p0[None, :] + s[:, None] * n[None, :])
        along = rel @ n
        radial = np.linalg.norm(rel - along[:, None] * n[None, :], axis=1)
        out = np.maximum(radial - self._plate_radius, 0.0)
        return float(np.min(np.hypot(out, along)))

    # ------------------------------------------------------------------ prediction
    def _expected_errors(self, operation: str, root: Root, cand: _Candidate, m1: MotionModel,
                         m2: MotionModel | None, sigma1: float, sigma2: float,
                         clearance: float, misses: tuple | None = None) -> ExpectedErrors:
        """Predict what happens after the impact (see :class:`ExpectedErrors`).

        Ball 1 leaves with the nominal impact law's velocity and, for the spread, with the
        racket restitution and friction at the four corners (1 -+ scatter) x nominal
        (normal and racket speed unchanged);
        its motion after the impact is the post-impact model of the same kind
        (:func:`post_impact_model`), sampled every ~10 ms with the closest approach refined
        by a parabola through the three samples around it. ``misses``: :meth:`_misses`'
        result when the caller has it already."""
        spread, gap0, ts, posts = misses or self._misses(operation, root, cand, m1, m2)
        t_contact = _first_crossing(ts, gap0)
        if operation == "target":
            return ExpectedErrors(sigma1, sigma2, spread[0], max(spread), t_contact, math.nan,
                                  spread[0], clearance)
        assert m2 is not None
        g1, g2 = self.stand.balls
        plane_d = target_miss = math.nan
        if math.isfinite(t_contact):
            post = posts[0]
            tc = np.array([t_contact])
            q1 = _centres(post, g1, tc)[0]
            q2 = _centres(m2, g2, tc)[0]
            mid = 0.5 * (q1 + q2)
            (mx, my), cpl = bisector_plane((post.rest_x_m, post.rest_y_m),
                                           (m2.rest_x_m, m2.rest_y_m))
            plane_d = abs(mx * float(mid[0]) + my * float(mid[1]) - cpl)
            if operation == "combo":
                target_miss = self._ball2_target_miss(post, m2, t_contact, q1, q2,
                                                      math.pi / m1.omega_rad_s)
        return ExpectedErrors(sigma1, sigma2, spread[0], max(spread), t_contact, plane_d,
                              target_miss, clearance)

    def _misses(self, operation: str, root: Root, cand: _Candidate, m1: MotionModel,
                m2: MotionModel | None
                ) -> tuple[list[float], np.ndarray, np.ndarray, list[MotionModel]]:
        """Ball 1's closest approach to its object ("target": the target's surface, else ball
        2's) after the strike, with the nominal impact coefficients first and then the four
        corners of the racket's restitution and friction at (1 -+ scatter) x nominal (normal
        and racket speed as planned). Returns (misses m, the nominal gap sampled at ts, ts,
        the post-impact models)."""
        cfg = self.config
        g1, g2 = self.stand.balls
        t_s = root.t_s
        d1 = (float(cand.centre1[0] - m1.rest_x_m), float(cand.centre1[1] - m1.rest_y_m))
        axis = string_axis(g1, *d1)
        e0, mu0, sc = (cfg.impact.racket_restitution, cfg.impact.racket_friction,
                       cfg.impact.racket_scatter)
        corners = [(e0, mu0)] + [(min(1.0, e0 * (1.0 + se * sc)), mu0 * (1.0 + sm * sc))
                                 for se in (-1.0, 1.0) for sm in (-1.0, 1.0)]
        posts = []
        for e, mu in corners:
            v_after = ball_after_racket(cand.v_before, cand.normal, axis, cand.speed, e, mu,
                                        cfg.impact.spin_inertia_factor)
            posts.append(post_impact_model(m1, t_s, d1[0], d1[1], float(v_after[0]),
                                           float(v_after[1])))
        misses: list[float] = []
        gap0 = np.zeros(0)
        if operation == "target":
            c = self.stand.targets_m["target"]
            ts = np.linspace(t_s, t_s + math.pi / m1.omega_rad_s, 151)
            reach = self.stand.target_radius_m + g1.radius_m
            for k, post in enumerate(posts):
                pos = positions(post, ts)
                gap = np.hypot(pos[:, 0] - c[0], pos[:, 1] - c[1]) - reach
                misses.append(_minimum(gap))
                if k == 0:
                    gap0 = gap
            return misses, gap0, ts, posts
        assert m2 is not None
        ts = np.linspace(t_s, root.t_collision_s + 0.3, 101)
        p2 = _centres(m2, g2, ts)
        reach = g1.radius_m + g2.radius_m
        for k, post in enumerate(posts):
            gap = np.linalg.norm(p2 - _centres(post, g1, ts), axis=1) - reach
            misses.append(_minimum(gap))
            if k == 0:
                gap0 = gap
        return misses, gap0, ts, posts

    def _combo_target_miss(self, m1: MotionModel, m2: MotionModel, misses: tuple) -> float:
        """Ball 2's closest approach to the target surface (m) after the nominal strike
        (:meth:`_misses`' result); +inf when ball 1 does not reach ball 2."""
        _, gap0, ts, posts = misses
        t_contact = _first_crossing(ts, gap0)
        if not math.isfinite(t_contact):
            return math.inf
        g1, g2 = self.stand.balls
        tc = np.array([t_contact])
        q1 = _centres(posts[0], g1, tc)[0]
        q2 = _centres(m2, g2, tc)[0]
        return self._ball2_target_miss(posts[0], m2, t_contact, q1, q2,
                                       math.pi / m1.omega_rad_s)

    def _ball2_target_miss(self, post: MotionModel, m2: MotionModel, t_contact: float,
                           q1: Vec, q2: Vec, half: float) -> float:
        """Ball 2's closest approach to the target surface after ball 1 hits it at t_contact."""
        post2 = ball2_after_collision(post, m2, t_contact, q1, q2, self.stand,
                                      self.config.impact.ball_restitution)
        c = self.stand.targets_m["combo"]
        ts2 = np.linspace(t_contact, t_contact + half, 151)
        pos2 = positions(post2, ts2)
        dist = np.hypot(pos2[:, 0] - c[0], pos2[:, 1] - c[1]) - (
            self.stand.target_radius_m + self.stand.balls[1].radius_m)
        return _minimum(dist)

    # ------------------------------------------------------------------ plan
    def _make_plan(self, operation: str, root: Root, cand: _Candidate,
                   qs: tuple[np.ndarray, np.ndarray, np.ndarray], approach: float, run: RunUp,
                   tau1: float, slack: float, t_now_s: float, used: list[MotionModel],
                   errors: ExpectedErrors) -> Plan:
        last = self._last
        if (last is not None and last.operation == operation
                and abs(last.t_s - root.t_s) < self.config.root_match_tol_s):
            plan_id = last.plan_id
        else:
            plan_id = self._next_id
            self._next_id += 1
        contact_b, normal_b = to_base_frame(self.arm, cand.contact, cand.normal)
        p0_b, _ = to_base_frame(self.arm, cand.p0)
        p1_b, _ = to_base_frame(self.arm, cand.p1)
        tgt = self.stand.targets_m.get(operation) if operation != "ball" else None
        assert normal_b is not None
        return Plan(
            plan_id=plan_id, operation=operation, t_plan_s=float(t_now_s), t_s=float(root.t_s),
            tau_s=float(root.t_collision_s - root.t_s), t_collision_s=float(root.t_collision_s),
            root_index=int(root.k), root_group=root.group, root_kind=root.kind,
            aiming=cand.aiming, impact_point_m=cand.centre1, ball2_point_m=cand.ball2,
            target_point_m=np.array(tgt, dtype=float) if tgt is not None else _nan3(),
            strike_direction=np.array([cand.direction[0], cand.direction[1], 0.0]),
            normal=cand.normal, contact_point_m=cand.contact, p0_m=cand.p0, p1_m=cand.p1,
            contact_point_base_m=contact_b, normal_base=normal_b, p0_base_m=p0_b,
            p1_base_m=p1_b, q_p0=qs[0], q_impact=qs[1], q_p1=qs[2],
            racket_speed_m_s=float(cand.speed), ball_velocity_before_m_s=cand.v_before,
            ball_velocity_after_m_s=cand.v_after, approach_s=float(approach),
            tau3_s=float(run.tau3_s), tau1_s=float(tau1), slack_s=float(slack),
            commit_time_s=float(root.t_s - tau1 - self.config.margin_s),
            models=tuple(ModelRef.of(m) for m in used), errors=errors)


# --------------------------------------------------------------------------- helpers
def post_impact_model(m: MotionModel, t_s: float, dx: float, dy: float, vx: float,
                      vy: float) -> MotionModel:
    """The model of the same kind and constants for the motion starting at t_s with
    deflection (dx, dy) and velocity (vx, vy): linear c1 = dx, c2 = (vx + alpha dx) / w
    (likewise c3, c4); nonlinear (dx, dy, vx, vy). Evaluated with the estimation API."""
    if m.kind == "linear":
        a, w = m.alpha_per_s, m.omega_rad_s
        params = np.array([dx, (vx + a * dx) / w, dy, (vy + a * dy) / w])
    else:
        params = np.array([dx, dy, vx, vy])
    return dataclasses.replace(m, epoch_s=t_s, params=params, covariance=np.zeros((4, 4)),
                               residual_rms_m=0.0, n_measurements=0, first_time_s=t_s,
                               last_time_s=t_s)


def ball2_after_collision(post1: MotionModel, m2: MotionModel, t_contact: float, q1: Vec,
                          q2: Vec, stand: StandGeometry, restitution: float) -> MotionModel:
    """Ball 2's motion model after ball 1 (moving as ``post1``) touches it at t_contact with
    centres q1, q2 (3-D): the frictionless equal-mass collision along the line of centres
    (:func:`ball_after_ball`, 3-D velocities on the spheres), then the horizontal velocity
    as the new initial condition (the string takes the vertical impulse)."""
    g1, g2 = stand.balls
    line = (q2 - q1) / float(np.linalg.norm(q2 - q1))
    s1 = state_at(post1, t_contact)
    s2 = state_at(m2, t_contact)
    d1 = (float(q1[0] - post1.rest_x_m), float(q1[1] - post1.rest_y_m))
    d2 = (float(q2[0] - m2.rest_x_m), float(q2[1] - m2.rest_y_m))
    v1 = ball_velocity(g1, d1[0], d1[1], s1[2], s1[3])
    v2 = ball_velocity(g2, d2[0], d2[1], s2[2], s2[3])
    _, v2a = ball_after_ball(v1, v2, line, restitution)
    return post_impact_model(m2, t_contact, d2[0], d2[1], float(v2a[0]), float(v2a[1]))


def ball_centres(m: MotionModel, ball: BallGeometry, ts: np.ndarray) -> np.ndarray:
    """3-D ball centres (n, 3) of model m at times ts (on the ball's sphere)."""
    return _centres(m, ball, ts)


def _centres(m: MotionModel, ball: BallGeometry, ts: np.ndarray) -> np.ndarray:
    """3-D ball centres (n, 3) of model m at times ts."""
    pos = positions(m, ts)
    dx = pos[:, 0] - m.rest_x_m
    dy = pos[:, 1] - m.rest_y_m
    z = ball.pivot_z_m - np.sqrt(np.maximum(ball.string_length_m ** 2 - dx * dx - dy * dy, 0.0))
    return np.column_stack((pos, z))


def _shoot_at_speed(d0: tuple[float, float], goal: tuple[float, float], speed: float,
                    distance: float, alpha: float, omega: float) -> tuple[float, float] | None:
    """The velocity of magnitude ~``speed`` that takes a pendulum from deflection d0 to
    ``goal`` (:func:`required_velocity` for the flight time T with |v(T)| = speed, found by
    bisection on T in (0.2 d / v, 0.9 pi / w); |v| falls as T grows). None if no T fits."""
    lo, hi = 0.2 * distance / max(speed, 1e-3), 0.9 * math.pi / omega
    if not lo < hi:
        return None
    w_lo = required_velocity(d0, goal, lo, alpha, omega)
    w_hi = required_velocity(d0, goal, hi, alpha, omega)
    if w_lo is None or w_hi is None:
        return None
    if math.hypot(*w_hi) > speed:
        return w_hi                 # too slow for any flight: the slowest aim
    if math.hypot(*w_lo) < speed:
        return w_lo
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        w = required_velocity(d0, goal, mid, alpha, omega)
        if w is None:
            return None
        if math.hypot(*w) > speed:
            lo = mid
        else:
            hi = mid
    return required_velocity(d0, goal, 0.5 * (lo + hi), alpha, omega)


def _minimum(values: np.ndarray) -> float:
    """Minimum of a sampled smooth function, refined by the parabola through the smallest
    sample and its neighbours (sampling a fly-by every 10 ms overestimates it otherwise)."""
    i = int(np.argmin(values))
    v = float(values[i])
    if 0 < i < values.size - 1:
        a, c = float(values[i - 1]), float(values[i + 1])
        den = a - 2.0 * v + c
        if den > 0.0:
            v = v - (c - a) ** 2 / (8.0 * den)
    return v


def _first_crossing(ts: np.ndarray, gap: np.ndarray) -> float:
    """First time the gap reaches 0 (linear interpolation), NaN if never."""
    idx = np.nonzero(gap <= 0.0)[0]
    if idx.size == 0:
        return math.nan
    i = int(idx[0])
    if i == 0:
        return float(ts[0])
    g0, g1 = float(gap[i - 1]), float(gap[i])
    return float(ts[i - 1] + (ts[i] - ts[i - 1]) * g0 / (g0 - g1))


def _ik_refusal(f: IkFailure, where: str) -> tuple[RefusalReason, str]:
    mapping = {IkFailureReason.UNREACHABLE: RefusalReason.UNREACHABLE,
               IkFailureReason.JOINT_LIMIT: RefusalReason.JOINT_LIMIT,
               IkFailureReason.SINGULAR: RefusalReason.SINGULAR,
               IkFailureReason.INVALID_INPUT: RefusalReason.INVALID_INPUT,
               IkFailureReason.NOT_CONVERGED: RefusalReason.UNREACHABLE}
    return mapping[f.reason], f"{where}: {f.detail}"
