"""The strike sequencer's trajectory settings (StrikeTrajectoryConfig), shared with the planner."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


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
