"""Shared helpers for the sim tests: ideal configurations and recorded runs."""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from swingstrike.sim.config import StandConfig, load_stand_config
from swingstrike.arm.racket import RacketState
from swingstrike.sim.trial import make_trial
from swingstrike.sim.world import World


def ideal_config(linear_alpha: float = 0.0, quadratic: float = 0.0,
                 rest_x: tuple[float, float] | None = None,
                 equal_strings: bool = False) -> StandConfig:
    """The default stand with the given drag on both balls, no spin damping, no impact
    scatter; optionally other rest x positions (pivots move with them) and both strings
    of the nominal length."""
    cfg = load_stand_config()
    balls = []
    for i, b in enumerate(cfg.balls):
        rest = b.rest_position_m if rest_x is None else (rest_x[i], 0.0, b.rest_position_m[2])
        balls.append(dc.replace(b, linear_drag_alpha_per_s=linear_alpha,
                                quadratic_drag_kg_m=quadratic, spin_damping_per_s=0.0,
                                rest_position_m=rest,
                                string_extra_m=0.0 if equal_strings else b.string_extra_m))
    return dc.replace(
        cfg, balls=(balls[0], balls[1]),
        racket_contact=dc.replace(cfg.racket_contact, scatter=0.0, per_impact_scatter=0.0),
        ball_contact=dc.replace(cfg.ball_contact, scatter=0.0, per_impact_scatter=0.0))


def record(world: World, duration_s: float, ball: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Step ``world`` at dt_max for duration_s; times (n,) and deflections (n, 2) of
    ``ball`` from its rest position, one sample per step."""
    cfg = world.config
    rx, ry, _ = cfg.balls[ball].rest_position_m
    dt = cfg.world.dt_max_s
    n = int(round(duration_s / dt))
    t = np.empty(n)
    d = np.empty((n, 2))
    for k in range(n):
        world.step(dt)
        x, y, _ = world.ball_position(ball)
        t[k] = world.t_s
        d[k] = (x - rx, y - ry)
    return t, d


def swinging_world(cfg: StandConfig, deflection: tuple[float, float],
                   velocity: tuple[float, float] = (0.0, 0.0), seed: int = 0) -> World:
    """A world with ball 1 started at ``deflection``/``velocity`` and ball 2 at rest."""
    world = World(cfg, seed)
    world.reset(make_trial(cfg, (deflection, (0.0, 0.0)), (velocity, (0.0, 0.0))))
    return world


def downward_crossings(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Times where x crosses 0 going down, linearly interpolated between samples."""
    i = np.where((x[:-1] > 0.0) & (x[1:] <= 0.0))[0]
    return t[i] + (t[i + 1] - t[i]) * x[i] / (x[i] - x[i + 1])


def plate(centre: tuple[float, float, float], normal: tuple[float, float, float],
          velocity: tuple[float, float, float],
          axis_u: tuple[float, float, float] = (1.0, 0.0, 0.0),
          half_size: tuple[float, float] = (0.075, 0.05)) -> RacketState:
    """A non-rotating racket plate."""
    return RacketState.plate(centre, normal, half_size, 0.002, axis_u=axis_u,
                             velocity_m_s=velocity)
