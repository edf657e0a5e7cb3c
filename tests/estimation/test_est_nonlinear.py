"""Nonlinear spherical-pendulum fit: 5 s predictions on 50 cm swings, drag, optimality, failure."""

from __future__ import annotations

import numpy as np
import pytest
from estimation.est_truth import ALPHA, L, OMEGA, ellipse_state, truth

from swingstrike.estimation.dynamics import PendulumParams
from swingstrike.estimation.linear import LinearFit
from swingstrike.estimation.model import evaluate
from swingstrike.estimation.nonlinear import (
    NonlinearConfig,
    NotPhysical,
    fit_nonlinear,
    nonlinear_model,
)

NOISE = 3e-4
PEND = PendulumParams(L, ALPHA, OMEGA)


def trial(a: float, b: float, seed: int, n: int = 50, beta: float = 0.0,
          beta_model: float = 0.0) -> tuple[float, float, float]:
    """(nonlinear 5 s error, linear 5 s error, nonlinear predicted sigma) in m for one trial.

    beta: quadratic drag of the truth; beta_model: the one the nonlinear model assumes.
    """
    cfg = NonlinearConfig()
    rng = np.random.default_rng(seed)
    s0 = ellipse_state(a, b, rng.uniform(0, 2 * np.pi), rng.uniform(0, np.pi))
    t = 500.0 + 0.04 * np.arange(n)
    tp = t[-1] + 5.0
    pos, _ = truth(np.append(t, tp), s0, t0=500.0, beta=beta)
    meas = pos[:n] + rng.normal(0.0, NOISE, (n, 2))
    lin = LinearFit(ALPHA, OMEGA)
    for ti, (x, y) in zip(t, meas):
        lin.add(ti, x, y)
    pend = PendulumParams(L, ALPHA, OMEGA, beta_model)
    res = fit_nonlinear(t, meas[:, 0], meas[:, 1], t[-1], lin.state(t[-1]), pend, cfg)
    assert res.converged and res.iterations <= 4
    model = nonlinear_model(res, 0, 0.0, 0.0, pend, cfg, t[0], t[-1])
    pn, _, sig = evaluate(model, tp)
    pl, _, _ = evaluate(lin.model(0, 0.0, 0.0), tp)
    return (float(np.hypot(*(pn[0] - pos[-1]))), float(np.hypot(*(pl[0] - pos[-1]))),
            float(sig[0]))


def test_50x25_cm_five_seconds_ahead_nonlinear_beats_linear() -> None:
    errs = np.array([trial(0.5, 0.25, seed) for seed in range(6)])
    rms = np.sqrt(np.mean(errs ** 2, axis=0))
    assert rms[0] < 1e-3          # goal: <= 3 mm at 50 cm; measured ~0.2 mm
    assert rms[1] > 15e-3         # the paper's linear model: ~26 mm in the digest's table
    # the published uncertainty is the right size (within a factor 3)
    assert 1 / 3 < rms[0] / np.sqrt(np.mean(errs[:, 2] ** 2)) < 3


def test_planar_50_cm_and_small_swings() -> None:
    for a, b in ((0.5, 0.0), (0.05, 0.0)):
        errs = np.array([trial(a, b, seed) for seed in range(3)])
        assert np.sqrt(np.mean(errs[:, 0] ** 2)) < 1e-3


def test_quadratic_drag_is_modelled_when_configured() -> None:
    beta = 0.0204                       # a tennis ball in air (the sim stand's c_quad / m)
    e_known = np.array([trial(0.4, 0.2, s, beta=beta, beta_model=beta)[0] for s in range(3)])
    e_unknown = np.array([trial(0.4, 0.2, s, beta=beta)[0] for s in range(3)])
    assert np.sqrt(np.mean(e_known ** 2)) < 1e-3
    assert np.sqrt(np.mean(e_unknown ** 2)) > 5e-3


def test_fit_is_a_least_squares_optimum() -> None:
    rng = np.random.default_rng(11)
    s0 = ellipse_state(0.45, 0.2, 1.0, 0.5)
    t = 0.04 * np.arange(40)
    pos, _ = truth(t, s0)
    meas = pos + rng.normal(0.0, NOISE, pos.shape)
    res = fit_nonlinear(t, meas[:, 0], meas[:, 1], t[-1], (0.0, 0.0, 0.0, 0.0), PEND,
                        NonlinearConfig(max_iterations=20))
    assert res.converged   # even from a zero initial guess

    def rss(p: np.ndarray) -> float:
        m = nonlinear_model(res.__class__(p, res.covariance, res.epoch_s, 0, 0, 0, True),
                            0, 0.0, 0.0, PEND, NonlinearConfig(), t[0], t[-1])
        r = evaluate(m, t)[0] - meas
        return float(np.sum(r ** 2))

    best = rss(res.params)
    assert np.sqrt(best / (2 * t.size)) == pytest.approx(res.residual_rms_m, rel=1e-3)
    for i in range(4):
        for sgn in (-1, 1):
            p = res.params.copy()
            p[i] += sgn * 2e-5
            assert rss(p) > best


def test_unphysical_initial_state_is_reported() -> None:
    t = 0.04 * np.arange(10)
    with pytest.raises(NotPhysical):
        fit_nonlinear(t, np.full(10, 3.0), np.zeros(10), t[-1], (3.0, 0.0, 0.0, 0.0), PEND)


def test_incremental_track_matches_the_full_fit() -> None:
    """NonlinearTrack, refined one measurement at a time, gives fit_nonlinear's answer."""
    from swingstrike.estimation.nonlinear import NonlinearTrack

    cfg = NonlinearConfig()
    rng = np.random.default_rng(5)
    s0 = ellipse_state(0.45, 0.2, 0.7, 0.3)
    t = 200.0 + 0.04 * np.arange(120)                 # 4.8 s: the 3 s window slides
    pos, _ = truth(t, s0, t0=200.0)
    meas = pos + rng.normal(0.0, NOISE, pos.shape)
    lin = LinearFit(ALPHA, OMEGA)
    for ti, (x, y) in zip(t[:10], meas[:10]):
        lin.add(ti, x, y)
    track = NonlinearTrack(t[:10], meas[:10, 0], meas[:10, 1], lin.state(t[9]), PEND, cfg)
    for k in range(10, t.size):
        res = track.add(float(t[k]), float(meas[k, 0]), float(meas[k, 1]))
        if k % 15 == 0 or k == t.size - 1:
            window = (t[k] - t <= cfg.window_s) & (t <= t[k])
            full = fit_nonlinear(t[window], meas[window, 0], meas[window, 1], float(t[k]),
                                 tuple(res.params), PEND, NonlinearConfig(max_iterations=10))
            assert res.epoch_s == t[k] and res.n == full.n
            assert np.max(np.abs(res.params[:2] - full.params[:2])) < 2e-6       # m
            assert np.max(np.abs(res.params[2:] - full.params[2:])) < 2e-6       # m/s
            assert abs(res.residual_rms_m / full.residual_rms_m - 1.0) < 0.02
            assert np.allclose(res.covariance, full.covariance, rtol=0.05, atol=1e-12)


def test_batched_refinement_matches_one_at_a_time() -> None:
    """add_many of k measurements is the same fit as k calls of add (one solve, not k)."""
    from swingstrike.estimation.nonlinear import NonlinearTrack

    cfg = NonlinearConfig()
    rng = np.random.default_rng(8)
    s0 = ellipse_state(0.4, 0.15, 0.2, 0.5)
    t = 50.0 + 0.002 * np.arange(400)                 # 500 fields/s, 0.8 s
    pos, _ = truth(t, s0, t0=50.0)
    meas = pos + rng.normal(0.0, NOISE, pos.shape)
    lin = LinearFit(ALPHA, OMEGA)
    for ti, (x, y) in zip(t[:40], meas[:40]):
        lin.add(ti, x, y)

    def start() -> NonlinearTrack:
        return NonlinearTrack(t[:40], meas[:40, 0], meas[:40, 1], lin.state(t[39]), PEND, cfg)

    one, many = start(), start()
    for k0 in range(40, t.size, 10):                  # batches of 10: a refit every 20 ms
        batch = [(float(t[k]), float(meas[k, 0]), float(meas[k, 1]))
                 for k in range(k0, min(k0 + 10, t.size))]
        for m in batch:
            a = one.add(*m)
        b = many.add_many(batch)
        assert b.epoch_s == a.epoch_s == batch[-1][0] and b.n == a.n <= cfg.max_points
        assert np.max(np.abs(b.params[:2] - a.params[:2])) < 1e-7                 # m
        assert np.max(np.abs(b.params[2:] - a.params[2:])) < 1e-6                 # m/s
        # the sequential track may renew its nominal in between (chord method): the same
        # fixed point, a covariance from a Jacobian a few 1e-4 apart
        scale = np.sqrt(np.outer(np.diag(a.covariance), np.diag(a.covariance)))
        assert np.all(np.abs(b.covariance - a.covariance) <= 1e-3 * scale)
    with pytest.raises(ValueError, match="not after"):
        many.add_many([(float(t[-1]) + 0.01, 0.0, 0.0), (float(t[-1]) + 0.005, 0.0, 0.0)])
