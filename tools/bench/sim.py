"""Speed and accuracy figures of the sim physics: ``python -m swingstrike.tools.bench.sim``."""

from __future__ import annotations

import dataclasses as dc
import json
import math
import statistics
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import ellipk

from swingstrike.arm.racket import RacketState
from swingstrike.sim.config import StandConfig, load_stand_config
from swingstrike.sim.pendulum import taut_accel
from swingstrike.sim.trial import apsidal_precession_rad_s, draw_trial, make_trial
from swingstrike.sim.world import World
from swingstrike.stand import packaged_stand

RACKET = packaged_stand().racket
# a plate facing +y (its normal, the racket z axis), x along the stand's x
FACING_Y = RacketState.plate((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 1.0), 1.0).rotation


def _ideal(cfg: StandConfig, alpha: float = 0.0, quadratic: float = 0.0) -> StandConfig:
    balls = tuple(dc.replace(b, linear_drag_alpha_per_s=alpha, quadratic_drag_kg_m=quadratic,
                             spin_damping_per_s=0.0) for b in cfg.balls)
    return dc.replace(cfg, balls=balls)  # type: ignore[arg-type]


def _world(cfg: StandConfig, d1: tuple[float, float], v1: tuple[float, float],
           d2: tuple[float, float] = (0.0, 0.0), v2: tuple[float, float] = (0.0, 0.0)) -> World:
    world = World(cfg, 0)
    world.reset(make_trial(cfg, (d1, d2), (v1, v2)))
    return world


def _record_y(world: World, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Times and ball 1's (dx, dy) at every sub-step."""
    cfg = world.config
    rx, ry, _ = cfg.balls[0].rest_position_m
    dt = cfg.world.dt_max_s
    n = int(round(duration_s / dt))
    t, d = np.empty(n), np.empty((n, 2))
    for k in range(n):
        world.step(dt)
        x, y, _ = world.ball_position(0)
        t[k], d[k] = world.t_s, (x - rx, y - ry)
    return t, d


def _period(t: np.ndarray, x: np.ndarray) -> float:
    i = np.where((x[:-1] > 0.0) & (x[1:] <= 0.0))[0]
    tc = t[i] + (t[i + 1] - t[i]) * x[i] / (x[i] - x[i + 1])
    return float(np.mean(np.diff(tc)))


def bench_speed(runs: int = 3) -> dict[str, float]:
    """Wall time of a 10 s trial with both balls on the default stand (drawn "free"
    trial, full drag and spin), stepped at 1 kHz with ``step(0.001)`` as the live stand
    does, in one ``advance_to`` call as a campaign does, and stepped with a racket state
    built every step (plate out of reach); medians of ``runs``."""
    cfg = load_stand_config()
    trial = draw_trial(cfg, "free", np.random.default_rng(0))
    live, batch, armed = [], [], []
    for _ in range(runs):
        world = World(cfg, 0)
        world.reset(trial)
        t0 = time.perf_counter()
        for _ in range(10_000):
            world.step(0.001)
        live.append(time.perf_counter() - t0)
        world.reset(trial)
        t0 = time.perf_counter()
        world.advance_to(10.0)
        batch.append(time.perf_counter() - t0)
        world.reset(trial)
        t0 = time.perf_counter()
        for k in range(10_000):  # a racket state built every step, as the arm model does
            racket = RacketState(position_m=np.array((-0.25, -0.55 + 1e-6 * k, 0.2)),
                                 rotation=FACING_Y.copy(), velocity_m_s=np.array((0.0, 1e-3, 0.0)),
                                 angular_velocity_rad_s=np.zeros(3),
                                 plate_half_size_m=RACKET.plate_half_size_m,
                                 plate_half_thickness_m=RACKET.plate_half_thickness_m)
            world.step(0.001, racket)
        armed.append(time.perf_counter() - t0)
    wall = statistics.median(live)
    wall_batch = statistics.median(batch)
    return {"sim_10s_trial_wall_s": wall, "sim_realtime_factor": 10.0 / wall,
            "sim_step_us": wall / 10_000 * 1e6,
            "sim_10s_trial_wall_s_advance_to": wall_batch,
            "sim_realtime_factor_advance_to": 10.0 / wall_batch,
            "sim_step_with_racket_us": statistics.median(armed) / 10_000 * 1e6}


def bench_accuracy() -> dict[str, float]:
    """Accuracy of RK4 at 1 kHz + projection against analytic results and a DOP853
    reference (see docs/sim.md)."""
    base = load_stand_config()
    cfg = _ideal(base)
    g = cfg.world.gravity_m_s2
    length = cfg.string_length_m(0)
    w0 = math.sqrt(g / length)
    out: dict[str, float] = {}

    # energy and constraint over 60 s, drag off: ball 1 on a 50 x 20 cm ellipse, ball 2
    # on a 40 cm straight swing (both along y, clear of each other)
    world = _world(cfg, (0.0, 0.5), (0.2 * w0, 0.0), (0.0, -0.4), (0.0, 0.0))
    e0 = world.swing_energies_j()
    drift, constraint = 0.0, 0.0
    for k in range(1, 601):
        world.advance_to(0.1 * k)
        e = world.swing_energies_j()
        drift = max(drift, *(abs(e[i] - e0[i]) / e0[i] for i in range(2)))
        constraint = max(constraint, *(abs(c) for c in world.constraint_errors_m()))
    out["energy_drift_60s_rel"] = drift
    out["constraint_drift_60s_m"] = constraint
    out["projection_per_step_max_m"] = world.max_projection_m
    out["impacts_in_energy_run"] = float(len(world.events))

    # small-amplitude period against 2 pi sqrt(l / g)
    t, d = _record_y(_world(cfg, (0.0, 0.001), (0.0, 0.0)), 20.0)
    out["small_period_rel_err"] = _period(t, d[:, 1]) / (2.0 * math.pi / w0) - 1.0

    # 50 cm planar swing against 4 sqrt(l/g) K(sin^2(theta0 / 2))
    t, d = _record_y(_world(cfg, (0.0, 0.5), (0.0, 0.0)), 13.0)
    theta0 = math.asin(0.5 / length)
    exact = 4.0 * math.sqrt(length / g) * float(ellipk(math.sin(theta0 / 2.0) ** 2))
    out["large_period_50cm_rel_err"] = _period(t, d[:, 1]) / exact - 1.0
    out["large_period_50cm_vs_linear_rel"] = exact / (2.0 * math.pi / w0) - 1.0

    # apsidal precession of a 20 x 10 cm ellipse against (3/8) w a b / l^2
    t, d = _record_y(_world(cfg, (0.0, 0.2), (-0.1 * w0, 0.0)), 30.0)
    r2 = d[:, 0] ** 2 + d[:, 1] ** 2
    peaks = np.where((r2[1:-1] > r2[:-2]) & (r2[1:-1] >= r2[2:]))[0] + 1
    angles = np.unwrap(2.0 * np.arctan2(d[peaks, 1], d[peaks, 0])) / 2.0
    rate = float(np.polyfit(t[peaks], angles, 1)[0])
    out["precession_20x10cm_rel_err"] = rate / apsidal_precession_rad_s(length, g, 0.2, 0.1) - 1.0

    # alpha from the envelope of a free decay with linear drag only
    alpha = 0.005
    t, d = _record_y(_world(_ideal(base, alpha=alpha), (0.0, 0.05), (0.0, 0.0)), 40.0)
    y = d[:, 1]
    peaks = np.where((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    out["alpha_fit_rel_err"] = -float(np.polyfit(t[peaks], np.log(y[peaks]), 1)[0]) / alpha - 1.0

    # full drag (linear + quadratic), 50 x 25 cm, 10 s, against DOP853 at rtol 1e-12
    cfg_d = _ideal(base, alpha=0.005, quadratic=1.16e-3)
    ball = cfg_d.balls[0]
    kl, kq = ball.linear_drag_kg_s / ball.mass_kg, ball.quadratic_drag_kg_m / ball.mass_kg
    world = _world(cfg_d, (0.0, 0.5), (-0.25 * w0, 0.0))
    pivot = np.array(cfg_d.pivot_m(0))
    s0 = np.concatenate([np.array(world.ball_position(0)) - pivot, world.ball_velocities()[0]])

    def rhs(_t: float, s: np.ndarray) -> list[float]:
        ax, ay, az, _ = taut_accel(*s, g, kl, kq)
        return [s[3], s[4], s[5], ax, ay, az]

    ref = solve_ivp(rhs, (0.0, 10.0), s0, method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=np.arange(1, 11, dtype=float))
    err = 0.0
    for k in range(10):
        world.advance_to(float(k + 1))
        err = max(err, float(np.linalg.norm(np.array(world.ball_position(0)) - pivot
                                            - ref.y[:3, k])))
    out["reference_err_10s_m"] = err
    return out


def bench_sim() -> dict[str, float]:
    """All figures: speed (medians of 3 runs) and accuracy."""
    return {**bench_speed(), **bench_accuracy()}


if __name__ == "__main__":
    print(json.dumps(bench_sim(), indent=1))
