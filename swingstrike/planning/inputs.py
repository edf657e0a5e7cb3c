"""The planner's input checks: a bad model, operation or arm state becomes a refusal."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swingstrike.arm.puma560 import Puma560
from swingstrike.arm.puma560_config import N_JOINTS
from swingstrike.estimation.model import MotionModel
from swingstrike.planning.config import PlannerConfig
from swingstrike.planning.geometry import StandGeometry
from swingstrike.planning.strike_time import OPERATIONS
from swingstrike.refusal import Refusal, RefusalReason


@dataclass(frozen=True, eq=False)
class CheckedInputs:
    """What passed :func:`check_inputs`: the models used (ball 1[, ball 2]) and the arm's
    joint angles ``q`` (rad, 6 finite values within the limits)."""

    models: list[MotionModel]
    q: np.ndarray


def finite(*values: float) -> bool:
    """Whether every value is a finite int or float."""
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def check_inputs(models: Sequence[MotionModel | None], operation: str, t_now_s: float,
                 q_current: np.ndarray, arm: Puma560, stand: StandGeometry,
                 cfg: PlannerConfig) -> CheckedInputs | Refusal:
    """The models ``operation`` uses and the arm's joint angles, checked (see
    :func:`check_model`), or the refusal that bad input becomes."""
    if not isinstance(operation, str) or operation not in OPERATIONS:
        return Refusal(RefusalReason.UNKNOWN_OPERATION,
                       f"operation {operation!r} is not one of {OPERATIONS}")
    if not finite(t_now_s):
        return Refusal(RefusalReason.INVALID_INPUT, f"t_now_s must be finite, got {t_now_s!r}")
    try:
        q = np.asarray(q_current, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return Refusal(RefusalReason.INVALID_INPUT, "q_current must be 6 numbers")
    if q.shape != (N_JOINTS,) or not np.all(np.isfinite(q)):
        return Refusal(RefusalReason.INVALID_INPUT, "q_current must be 6 finite angles")
    if not arm.within_limits(q):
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
        bad = check_model(m, i, t_now_s, stand, cfg)
        if bad is not None:
            return bad
        used.append(m)
    if need == 2 and used[0].ball == used[1].ball:
        return Refusal(RefusalReason.INVALID_INPUT, "both models are of the same ball")
    if operation in ("target", "combo") and operation not in stand.targets_m:
        return Refusal(RefusalReason.NO_TARGET, f"the stand has no target for {operation!r}")
    return CheckedInputs(used, q)


def check_model(m: MotionModel, i: int, t_now_s: float, stand: StandGeometry,
                cfg: PlannerConfig) -> Refusal | None:
    """Why ball ``i``'s model (0-based) cannot be planned on at t_now_s: NaN, absurd
    constants or amplitudes, a rest position off the stand's, measurements from the future,
    or stale; None when it can."""
    scalars = (m.epoch_s, m.alpha_per_s, m.omega_rad_s, m.rest_x_m, m.rest_y_m,
               m.last_time_s, m.first_time_s)
    if not finite(*scalars) or not np.all(np.isfinite(m.params)) or not np.all(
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
    rest = stand.balls[i].rest_m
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
