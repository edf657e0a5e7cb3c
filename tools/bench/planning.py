"""Planner figures: time per plan() call per operation (python -m swingstrike.tools.bench.planning)."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from swingstrike.arm.puma560 import FloatArray, IkFailure, Puma560
from swingstrike.estimation.model import MotionModel
from swingstrike.planning.geometry import StandGeometry
from swingstrike.planning.config import PlannerConfig
from swingstrike.planning.plan import Plan
from swingstrike.planning.planner import StrikePlanner

OMEGA_RAD_S = 2.112
ALPHA_PER_S = 0.005
#: Semi-major axis ranges (ball 1, ball 2) per operation, as stand.toml [operations.*].
AMPLITUDES_M = {"target": ((0.05, 0.30), (0.0, 0.30)), "ball": ((0.05, 0.20), (0.05, 0.50)),
                "combo": ((0.05, 0.20), (0.05, 0.20))}


from swingstrike.arm.stand_arm import ready_configuration  # noqa: E402  (the stand's waiting pose)


def orbit_model(ball: int, rest_xy: tuple[float, float], semi_major_m: float,
                semi_minor_m: float, orientation_rad: float, phase_rad: float,
                epoch_s: float = 0.0, omega_rad_s: float = OMEGA_RAD_S,
                alpha_per_s: float = ALPHA_PER_S, sigma_m: float = 1e-4,
                kind: str = "linear", string_length_m: float = 2.2) -> MotionModel:
    """A motion model of the elliptical orbit d(tau) = R(phi) [a cos(w tau + p),
    b sin(w tau + p)] exp(-alpha tau) (b < 0: clockwise), tau = t - epoch.

    Linear kind: c1 = a cos phi cos p - b sin phi sin p ... (expanding the cos/sin of a sum);
    nonlinear kind: the same deflection and velocity at the epoch. ``sigma_m``: per-parameter
    standard deviation of the covariance (diagonal)."""
    ca, sa = math.cos(orientation_rad), math.sin(orientation_rad)
    a, b, p = semi_major_m, semi_minor_m, phase_rad
    ux = (a * math.cos(p), -a * math.sin(p))       # coefficients of (cos, sin) along u
    vy = (b * math.sin(p), b * math.cos(p))         # along v
    c1, c2 = ca * ux[0] - sa * vy[0], ca * ux[1] - sa * vy[1]
    c3, c4 = sa * ux[0] + ca * vy[0], sa * ux[1] + ca * vy[1]
    params = np.array([c1, c2, c3, c4])
    extra: dict[str, float] = {}
    if kind == "nonlinear":
        w, al = omega_rad_s, alpha_per_s
        params = np.array([c1, c3, w * c2 - al * c1, w * c4 - al * c3])
        extra = {"string_length_m": string_length_m}
    return MotionModel(kind=kind, ball=ball, epoch_s=epoch_s, alpha_per_s=alpha_per_s,
                       omega_rad_s=omega_rad_s, params=params, rest_x_m=rest_xy[0],
                       rest_y_m=rest_xy[1], covariance=np.eye(4) * sigma_m ** 2,
                       residual_rms_m=3e-4, n_measurements=40, first_time_s=epoch_s - 2.0,
                       last_time_s=epoch_s, **extra)


def example_models(operation: str) -> list[MotionModel]:
    """The worked example of each operation (docs/planning.md figures and the tests):
    "target": ball 1 on a 15 x 8 cm ellipse; "ball": ball 2 swinging 35 cm along x through
    the bisecting plane; "combo": orbits with roots of (5.2) in the paper's half-space."""
    r1, r2 = (-0.25, 0.0), (0.25, 0.0)
    if operation == "target":
        return [orbit_model(0, r1, 0.15, 0.08, 0.3, 0.5), orbit_model(1, r2, 0.1, 0.05, 0.0, 0.0)]
    if operation == "ball":
        return [orbit_model(0, r1, 0.12, 0.06, 0.2, 1.0), orbit_model(1, r2, 0.35, 0.1, 0.1, 2.0)]
    if operation == "combo":
        return [orbit_model(0, r1, 0.1, 0.04, 0.2, 0.3), orbit_model(1, r2, 0.2, -0.08, 1.5, 4.0)]
    raise ValueError(f"no example for operation {operation!r}")


def random_models(rng: np.random.Generator, operation: str,
                  stand: StandGeometry) -> list[MotionModel]:
    """Two models with orbits drawn like the sim's trials of ``operation`` (semi-major axis
    uniform in the stand.toml range, minor/major ratio uniform in [0, 1] with a random
    direction, random orientation and phase)."""
    out = []
    for i in range(2):
        lo, hi = AMPLITUDES_M[operation][i]
        a = float(rng.uniform(lo, hi))
        b = a * float(rng.uniform(0.0, 1.0)) * float(rng.choice([-1.0, 1.0]))
        rest = stand.balls[i].rest_m
        out.append(orbit_model(i, (rest[0], rest[1]), a, b, float(rng.uniform(0.0, math.pi)),
                               float(rng.uniform(0.0, 2.0 * math.pi))))
    return out


def _perturbed(m: MotionModel, rng: np.random.Generator, sigma_m: float) -> MotionModel:
    """The same model with its params jittered (an estimator update)."""
    return dataclasses.replace(m, params=np.asarray(m.params) + rng.normal(0.0, sigma_m, 4))


def bench_planner(trials: int = 12, replans: int = 10, seed: int = 7,
                  config: PlannerConfig | None = None) -> dict[str, dict[str, float]]:
    """Time per plan() call (ms) for each operation: median and p99 over all calls, and of
    the fresh calls (first of a trial: no warm start) separately; plus the share of trials
    that got a plan. Each trial: one fresh call, then ``replans`` calls 40 ms apart with
    the models jittered by 0.5 mm (what re-planning on every estimate costs)."""
    arm = Puma560()
    stand = StandGeometry.default()
    planner = StrikePlanner(config or PlannerConfig(), arm, stand)
    q0 = ready_configuration(arm)
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, float]] = {}
    for op in ("target", "ball", "combo"):
        wall: list[float] = []
        cpu: list[float] = []
        fresh: list[float] = []
        planned = 0
        for _ in range(trials):
            models = random_models(rng, op, stand)
            planner.reset()
            for k in range(replans + 1):
                ms = models if k == 0 else [_perturbed(m, rng, 5e-4) for m in models]
                c0 = time.process_time()
                t0 = time.perf_counter()
                res = planner.plan(ms, op, 0.04 * k, q0)
                dt = (time.perf_counter() - t0) * 1e3
                cpu.append((time.process_time() - c0) * 1e3)
                wall.append(dt)
                if k == 0:
                    fresh.append(dt)
                    planned += isinstance(res, Plan)
        a, c, f = np.array(wall), np.array(cpu), np.array(fresh)
        out[op] = {"median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)),
                   "cpu_median_ms": float(np.median(c)), "cpu_p99_ms": float(np.percentile(c, 99)),
                   "fresh_median_ms": float(np.median(f)),
                   "fresh_p99_ms": float(np.percentile(f, 99)),
                   "calls": float(a.size), "planned_fraction": planned / trials}
    return out


def aiming_study(trials: int = 40, seed: int = 1) -> dict[str, dict[str, float]]:
    """The planner's own predictions on random trials, per operation and aiming: the share
    of trials planned, and of the plans the share predicted to hit (ball 1 reaches its
    object, miss <= 0), to hit with the racket restitution at (1 +- scatter) x nominal, and
    ("combo") to knock the target down (ball 2 reaches it). Aimings: "paper" (normal along
    the strike line; "ball": (5.1)) and "ours" (compensated normal; "ball": bisecting plane).
    These are predictions of the nominal impact model, not outcomes: the sim campaign is the
    judge."""
    arm = Puma560()
    stand = StandGeometry.default()
    q0 = ready_configuration(arm)
    out: dict[str, dict[str, float]] = {}
    settings = {"paper": PlannerConfig(normal_mode="line", ball_aiming="line"),
                "ours": PlannerConfig(normal_mode="compensate", ball_aiming="bisector")}
    for op in ("target", "ball", "combo"):
        for name, cfg in settings.items():
            planner = StrikePlanner(cfg, arm, stand)
            rng = np.random.default_rng(seed)
            plans: list[Plan] = []
            for _ in range(trials):
                models = random_models(rng, op, stand)
                planner.reset()
                res = planner.plan(models, op, 0.0, q0)
                if isinstance(res, Plan):
                    plans.append(res)
            n = max(1, len(plans))
            tm = [p.errors.target_miss_m for p in plans]
            out[f"{op}/{name}"] = {
                "planned": len(plans) / trials,
                "hit": sum(p.errors.miss_m <= 0.0 for p in plans) / n,
                "hit_spread": sum(p.errors.miss_spread_m <= 0.0 for p in plans) / n,
                "target_hit": (sum(math.isfinite(v) and v <= 0.0 for v in tm) / n
                               if op != "ball" else math.nan)}
    return out


def main() -> None:
    """Print the bench figures (``--study``: the aiming study too)."""
    import sys
    if "--study" in sys.argv[1:]:
        print("aiming study (the planner's predictions, nominal impact model)")
        print(f"{'operation/aiming':<18}{'planned':>9}{'hit':>7}{'hit+-e':>8}{'target':>8}")
        for key, r in aiming_study().items():
            print(f"{key:<18}{r['planned']:>9.2f}{r['hit']:>7.2f}{r['hit_spread']:>8.2f}"
                  f"{r['target_hit']:>8.2f}")
        print()
    res = bench_planner()
    print("plan() time per call, ms (goal p99 <= 5 ms); wall clock and process CPU time;")
    print("fresh = first call of a trial (closed-form IK, no warm start)")
    print(f"{'operation':<10}{'median':>8}{'p99':>8}{'cpu med':>9}{'cpu p99':>9}"
          f"{'fresh med':>11}{'fresh p99':>11}{'calls':>7}{'planned':>9}")
    for op, r in res.items():
        print(f"{op:<10}{r['median_ms']:>8.2f}{r['p99_ms']:>8.2f}{r['cpu_median_ms']:>9.2f}"
              f"{r['cpu_p99_ms']:>9.2f}{r['fresh_median_ms']:>11.2f}{r['fresh_p99_ms']:>11.2f}"
              f"{int(r['calls']):>7}{r['planned_fraction']:>9.2f}")


if __name__ == "__main__":
    main()
