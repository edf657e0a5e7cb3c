"""Shared fixtures of the planning tests: motion models of known orbits, the arm, a planner."""

from __future__ import annotations

import functools

import numpy as np

from swingstrike.arm.puma560 import Puma560
from swingstrike.estimation.model import MotionModel
from swingstrike.tools.bench.planning import example_models, ready_configuration
from swingstrike.planning.geometry import StandGeometry
from swingstrike.planning.config import PlannerConfig
from swingstrike.planning.planner import StrikePlanner

OMEGA = 2.112
ALPHA = 0.005
REST1 = (-0.25, 0.0)
REST2 = (0.25, 0.0)
TARGET = (-0.25, 0.45)
COMBO_TARGET = (0.52, 0.04)


def linear(ball: int, rest: tuple[float, float], c: tuple[float, float, float, float],
           epoch: float = 0.0, sigma: float = 1e-4, omega: float = OMEGA,
           alpha: float = ALPHA) -> MotionModel:
    """A linear MotionModel with params c1..c4 (m) at ``epoch``."""
    return MotionModel(kind="linear", ball=ball, epoch_s=epoch, alpha_per_s=alpha,
                       omega_rad_s=omega, params=np.array(c, dtype=float), rest_x_m=rest[0],
                       rest_y_m=rest[1], covariance=np.eye(4) * sigma ** 2,
                       residual_rms_m=3e-4, n_measurements=40, first_time_s=epoch - 2.0,
                       last_time_s=epoch)


@functools.lru_cache(maxsize=1)
def arm() -> Puma560:
    """The default arm model (built once)."""
    return Puma560()


@functools.lru_cache(maxsize=1)
def q_ready() -> np.ndarray:
    """The waiting pose of the benchmarks (racket withdrawn towards the arm)."""
    return ready_configuration(arm())


def planner(**overrides: object) -> StrikePlanner:
    """A fresh planner on the default stand, with PlannerConfig overrides."""
    cfg = PlannerConfig(**overrides)  # type: ignore[arg-type]
    return StrikePlanner(cfg, arm(), StandGeometry.default())


def target_case() -> list[MotionModel]:
    """Operation 1: ball 1 on a 15 x 8 cm ellipse; ball 2 swings too (unused)."""
    return example_models("target")


def ball_case() -> list[MotionModel]:
    """Operation 2: ball 2 swings 35 cm along x, crossing the bisecting plane."""
    return example_models("ball")


def combo_case() -> list[MotionModel]:
    """Operation 3: a case with roots of (5.2) in the paper's half-space."""
    return example_models("combo")
