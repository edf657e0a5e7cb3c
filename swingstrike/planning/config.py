"""Settings of the strike planner (PlannerConfig): horizon, margins, aiming, robustness."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from swingstrike.arm.strike_trajectory import StrikeTrajectoryConfig
from swingstrike.planning.geometry import ImpactConfig
from swingstrike.stand import packaged_stand
from swingstrike.planning.strike_time import StrikeTimeConfig, TauTable

NORMAL_MODES = ("line", "compensate")
BALL_AIMINGS = ("bisector", "line")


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
    impact: ImpactConfig = field(default_factory=lambda: packaged_stand().impacts)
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
