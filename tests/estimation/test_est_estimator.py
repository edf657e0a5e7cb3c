"""Estimator: pixels in, models out; each bad input is counted, handled, and corrupts nothing."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from estimation.est_truth import Pinhole, ball_xyz, ellipse_state, truth

from swingstrike.estimation.estimator import REASONS, Estimator, EstimatorConfig
from swingstrike.estimation.model import MotionModel, position_at

CAM = Pinhole(phi=0.02, cx=0.003, cy=-0.002)
CALS = [CAM.calibration(-0.25, 0.0), CAM.calibration(0.25, 0.0)]
PX_NOISE = 0.09          # 0.3 mm at the rest plane
T0 = 1234.5
DT = 0.04


class Scene:
    """Two balls on given orbits, observed through the pinhole camera with pixel noise."""

    def __init__(self, orbits: tuple[tuple[float, float, float], ...], n: int = 50,
                 seed: int = 0, horizon_s: float = 5.0, dt_s: float = DT) -> None:
        rng = np.random.default_rng(seed)
        self.t = T0 + dt_s * np.arange(n)
        self.t_pred = self.t[-1] + horizon_s
        self.px: list[np.ndarray] = []
        self.future: list[np.ndarray] = []
        for cal, (a, b, phase) in zip(CALS, orbits):
            pos, _ = truth(np.append(self.t, self.t_pred), ellipse_state(a, b, phase, 0.4), t0=T0)
            xyz = ball_xyz(cal.rest_x_m, cal.rest_y_m, pos[:-1])
            self.px.append(CAM.pixels(xyz) + rng.normal(0.0, PX_NOISE, (n, 2)))
            self.future.append(pos[-1] + [cal.rest_x_m, cal.rest_y_m])

    def feed(self, est: Estimator, i0: int = 0, i1: int | None = None,
             between: Callable[[Estimator, int], None] | None = None) -> None:
        for i in range(i0, len(self.t) if i1 is None else i1):
            for ball in (0, 1):
                est.add_observation(ball, float(self.t[i]), *map(float, self.px[ball][i]))
            if between is not None:
                between(est, i)

    def error(self, est: Estimator, ball: int) -> float:
        m = est.model(ball)
        assert m is not None
        return float(np.hypot(*(np.array(position_at(m, self.t_pred)) - self.future[ball])))


SMALL = ((0.04, 0.02, 0.3), (0.03, 0.0, 1.0))
BIG = ((0.3, 0.15, 0.3), (0.2, 0.1, 2.0))


def test_pixels_to_five_second_predictions() -> None:
    scene = Scene(BIG)
    est = Estimator(EstimatorConfig(), CALS)
    scene.feed(est)
    for ball in (0, 1):
        m = est.model(ball)
        assert m is not None and m.kind == "nonlinear" and m.n_measurements == 50
        assert scene.error(est, ball) < 1e-3
    c = est.counters
    assert c["accepted"] == 96 and c["pending"] == 4
    assert sum(v for k, v in c.items() if k not in ("accepted", "pending")) == 0


def test_model_kind_selection() -> None:
    small = Scene(SMALL, n=20)
    est = Estimator(EstimatorConfig(), CALS)
    small.feed(est)
    assert est.model(0).kind == "linear"                        # type: ignore[union-attr]
    big = Scene(BIG, n=20)
    for kind, want in (("linear", "linear"), ("nonlinear", "nonlinear")):
        est = Estimator(EstimatorConfig(model_kind=kind), CALS)
        big.feed(est)
        assert est.model(0).kind == want                        # type: ignore[union-attr]
    with pytest.raises(ValueError, match="model_kind"):
        EstimatorConfig(model_kind="cubic")


def clean_and_dirty(between: Callable[[Estimator, int], None], orbits=BIG, n: int = 30
                    ) -> tuple[Estimator, Estimator, Scene]:
    scene = Scene(orbits, n=n)
    clean = Estimator(EstimatorConfig(), CALS)
    scene.feed(clean)
    dirty = Estimator(EstimatorConfig(), CALS)
    scene.feed(dirty, between=between)
    return clean, dirty, scene


def assert_same_models(a: Estimator, b: Estimator) -> None:
    for ball in (0, 1):
        ma, mb = a.model(ball), b.model(ball)
        assert ma is not None and mb is not None
        assert ma.to_fields() == mb.to_fields()


def rejected_unchanged(est: Estimator, reason: str, call: Callable[[], MotionModel | None]) -> None:
    """Run ``call``; it must return None, count ``reason`` once and change no model."""
    before = [est.model(b) for b in (0, 1)]
    counts = est.counters
    assert call() is None
    assert est.last_reason == reason
    after = est.counters
    assert after[reason] == counts[reason] + 1
    assert all(after[k] == counts[k] for k in REASONS if k != reason)
    assert [est.model(b) for b in (0, 1)] == before


@pytest.mark.parametrize("bad", ["nan_col", "inf_row", "nan_time", "inf_time"])
def test_non_finite_observations(bad: str) -> None:
    def between(est: Estimator, i: int) -> None:
        if i % 5 == 4:
            t = {"nan_time": float("nan"), "inf_time": float("inf")}.get(bad, T0 + i * DT + 0.01)
            col = float("nan") if bad == "nan_col" else 100.0
            row = float("inf") if bad == "inf_row" else 100.0
            rejected_unchanged(est, "non_finite", lambda: est.add_observation(0, t, col, row))

    clean, dirty, _ = clean_and_dirty(between)
    assert dirty.counters["non_finite"] == 6
    assert_same_models(clean, dirty)


def test_time_going_backwards() -> None:
    scene = Scene(BIG, n=30)

    def between(est: Estimator, i: int) -> None:
        if i > 3 and i % 4 == 0:
            rejected_unchanged(est, "time_backwards", lambda: est.add_observation(
                1, float(scene.t[i - 2]), *map(float, scene.px[1][i - 2])))

    clean, dirty, _ = clean_and_dirty(between)
    assert dirty.counters["time_backwards"] == 7
    assert_same_models(clean, dirty)


def test_duplicate_timestamps() -> None:
    scene = Scene(BIG, n=30)

    def between(est: Estimator, i: int) -> None:
        if i % 3 == 0:   # the same exposure again, even with a different centre
            rejected_unchanged(est, "duplicate_time", lambda: est.add_observation(
                0, float(scene.t[i]), *map(float, scene.px[0][i] + 2.0)))

    clean, dirty, _ = clean_and_dirty(between)
    assert dirty.counters["duplicate_time"] == 10
    assert_same_models(clean, dirty)


def test_unknown_ball_and_out_of_range() -> None:
    def between(est: Estimator, i: int) -> None:
        t = T0 + i * DT + 0.02
        rejected_unchanged(est, "unknown_ball", lambda: est.add_observation(2, t, 100.0, 100.0))
        rejected_unchanged(est, "unknown_ball", lambda: est.add_observation(-1, t, 100.0, 100.0))
        if i == 10:
            rejected_unchanged(est, "out_of_range", lambda: est.add_observation(0, t, 1e5, 1e5))

    clean, dirty, _ = clean_and_dirty(between)
    assert dirty.counters["unknown_ball"] == 60 and dirty.counters["out_of_range"] == 1
    assert_same_models(clean, dirty)


def test_swapped_ball_is_rejected() -> None:
    scene = Scene(BIG, n=40)
    rng = np.random.default_rng(4)

    def between(est: Estimator, i: int) -> None:
        if i >= 10 and i % 3 == 0:
            # the tracker labels ball 2's centre as ball 1 in the next exposure
            t = float(scene.t[i] + 0.5 * DT)
            pos, _ = truth(np.array([t]), ellipse_state(*BIG[1][:2], BIG[1][2], 0.4), t0=T0)
            xyz = ball_xyz(CALS[1].rest_x_m, CALS[1].rest_y_m, pos)
            px = CAM.pixels(xyz)[0] + rng.normal(0.0, PX_NOISE, 2)
            rejected_unchanged(est, "swapped", lambda: est.add_observation(0, t, *map(float, px)))

    clean, dirty, _ = clean_and_dirty(between, n=40)
    assert dirty.counters["swapped"] == 10 and dirty.counters["outlier"] == 0
    assert_same_models(clean, dirty)


def test_outlier_is_rejected() -> None:
    scene = Scene(BIG, n=30)

    def between(est: Estimator, i: int) -> None:
        if i in (12, 20):       # a 5 px (17 mm) glitch half a frame later
            t = float(scene.t[i] + 0.5 * DT)
            m = est.model(0)
            assert m is not None
            col, row = est.pseudo_map(0).pixel(*np.subtract(position_at(m, t),
                                                            (m.rest_x_m, m.rest_y_m)))
            rejected_unchanged(est, "outlier", lambda: est.add_observation(0, t, col + 5.0, row))

    clean, dirty, _ = clean_and_dirty(between)
    assert dirty.counters["outlier"] == 2
    assert_same_models(clean, dirty)


def test_long_gap_restarts_the_fit() -> None:
    scene = Scene(BIG, n=60)
    est = Estimator(EstimatorConfig(max_gap_s=1.0), CALS)
    scene.feed(est, 0, 10)
    assert est.model(0).n_measurements == 10          # type: ignore[union-attr]
    # 1.24 s without ball 1 (t[9] -> t[40]: out of view, or lost); ball 2 continues
    for i in range(10, 60):
        if i >= 40:
            out = est.add_observation(0, float(scene.t[i]), *map(float, scene.px[0][i]))
            if i == 40:
                assert out is None and est.last_reason == "pending"
                assert est.counters["long_gap"] == 1 and est.model(0) is None
        est.add_observation(1, float(scene.t[i]), *map(float, scene.px[1][i]))
    m = est.model(0)
    assert m is not None and m.n_measurements == 20 and m.first_time_s == scene.t[40]
    assert scene.error(est, 0) < 3e-3
    assert est.counters["long_gap"] == 1
    assert est.model(1).n_measurements == 60          # type: ignore[union-attr]


def test_strike_restarts_on_the_new_motion() -> None:
    est = Estimator(EstimatorConfig(), CALS)
    before = Scene(BIG, n=30)
    before.feed(est)
    m_old = est.model(0)
    # at T0 + 1.2 s ball 1 is struck: a new motion observed from the next frame on
    t_hit = float(before.t[-1])
    t = t_hit + DT * np.arange(1, 40)
    new_state = (0.05, -0.1, 0.3, -0.45)
    pos, _ = truth(np.append(t, t[-1] + 5.0), new_state, t0=t_hit)
    rng = np.random.default_rng(8)
    px = CAM.pixels(ball_xyz(CALS[0].rest_x_m, CALS[0].rest_y_m, pos[:-1]))
    px += rng.normal(0.0, PX_NOISE, px.shape)
    outs = [est.add_observation(0, float(ti), *map(float, p)) for ti, p in zip(t, px)]
    assert outs[0] is None and outs[1] is None and est.model(0) is not m_old
    assert est.counters["outlier"] == 2 and est.counters["strike_restart"] == 1
    m = est.model(0)
    assert m is not None and m.first_time_s == t[0] and m.n_measurements == 39
    want = pos[-1] + [CALS[0].rest_x_m, CALS[0].rest_y_m]
    assert np.hypot(*(np.array(position_at(m, t[-1] + 5.0)) - want)) < 1.5e-3


def test_pseudo_measurement_input_and_reset() -> None:
    est = Estimator(EstimatorConfig(), CALS[:1])
    t = T0 + DT * np.arange(20)
    pos, _ = truth(t, ellipse_state(0.1, 0.05, 0.0), t0=T0)
    for ti, (x, y) in zip(t, pos):
        est.add_pseudo_measurement(0, float(ti), float(x), float(y))
    m = est.model(0)
    assert m is not None and m.n_measurements == 20
    assert est.add_pseudo_measurement(0, float(t[-1] + 1), float("nan"), 0.0) is None
    assert est.last_reason == "non_finite"
    est.reset()
    assert est.model(0) is None
    assert est.add_pseudo_measurement(0, float(t[0]), 0.0, 0.0) is None   # time restarts too
    assert est.last_reason == "pending"


def test_gate_stays_tight_on_a_long_large_swing() -> None:
    est = Estimator(EstimatorConfig(), CALS)
    t = T0 + DT * np.arange(301)                 # 12 s of a 50 x 25 cm orbit
    pos, _ = truth(t, ellipse_state(0.5, 0.25, 0.3, 0.4), t0=T0)
    xyz = ball_xyz(CALS[0].rest_x_m, CALS[0].rest_y_m, pos)
    px = CAM.pixels(xyz) + np.random.default_rng(6).normal(0.0, PX_NOISE, (t.size, 2))
    for ti, p in zip(t[:-2], px[:-2]):
        est.add_observation(0, float(ti), *map(float, p))
    m = est.model(0)
    assert m is not None and m.kind == "nonlinear"
    ball = est._balls[0]                          # noqa: SLF001 (white-box check)
    assert ball.fit.fit.sigma() > 5e-3            # the linear fit's own residuals: centimetres
    assert ball.fit.gate_radius(m, float(t[-2])) == ball.fit.config.gate_floor_m
    rejected_unchanged(est, "outlier", lambda: est.add_observation(
        0, float(t[-2]), float(px[-2, 0] + 3.0), float(px[-2, 1])))   # 3 px = 10 mm off
    assert est.add_observation(0, float(t[-1]), *map(float, px[-1])) is not None


def test_refit_interval_at_a_high_field_rate() -> None:
    """At 500 fields/s with a 20 ms refit interval, the nonlinear model is refitted (and
    add_observation returns a model) once per interval, with every measurement in it, and
    predicts as well as a refit at every field."""
    scene = Scene(BIG, n=1500, seed=3, dt_s=0.002)            # 3 s at 500 fields/s
    every = Estimator(EstimatorConfig(), CALS)
    spaced = Estimator(EstimatorConfig(nonlinear_min_interval_s=0.02), CALS)
    published: list[float] = []
    for i, t in enumerate(scene.t):
        every.add_observation(0, float(t), *map(float, scene.px[0][i]))
        m = spaced.add_observation(0, float(t), *map(float, scene.px[0][i]))
        if m is not None and m.kind == "nonlinear":
            published.append(float(t))
            assert m is spaced.model(0)
    a, b = every.model(0), spaced.model(0)
    assert a is not None and b is not None and b.kind == a.kind == "nonlinear"
    assert 0.0 <= a.epoch_s - b.epoch_s < 0.02
    assert b.n_measurements == a.n_measurements
    gaps = np.diff(published)
    assert len(published) > 100 and gaps.min() >= 0.02 - 1e-9 and gaps.max() < 0.02 + 0.0021
    assert scene.error(spaced, 0) < 1e-3
    assert abs(scene.error(spaced, 0) - scene.error(every, 0)) < 2e-4


def test_a_short_glitch_at_a_high_field_rate_is_not_a_strike() -> None:
    """At 500 fields/s three outliers span 4 ms: a glitch of the tracker for a few fields
    (here 5 fields, 2 cm off, moving as one free motion would) must not restart the fit;
    a real strike still does, once its outliers span jump_min_span_s (60 ms, the paper's
    3 fields at 25 fields/s take 80 ms)."""
    scene = Scene(BIG, n=700, seed=5, dt_s=0.002)             # 1.4 s at 500 fields/s
    est = Estimator(EstimatorConfig(nonlinear_min_interval_s=0.02), CALS)
    for i in range(500):
        est.add_observation(0, float(scene.t[i]), *map(float, scene.px[0][i]))
    m_before = est.model(0)
    for i in range(500, 505):                                # 10 ms off by ~2 cm (6.5 px)
        col, row = scene.px[0][i]
        assert est.add_observation(0, float(scene.t[i]), col + 6.5 + 0.1 * (i - 500), row) is None
    for i in range(505, 700):
        est.add_observation(0, float(scene.t[i]), *map(float, scene.px[0][i]))
    c = est.counters
    assert c["outlier"] == 5 and c["strike_restart"] == 0 and m_before is not None
    assert scene.error(est, 0) < 1e-3          # the same motion, 5 s ahead to < 1 mm
    # a real strike: a new motion from t_hit on, 500 fields/s
    t_hit = float(scene.t[-1])
    t = t_hit + 0.002 * np.arange(1, 200)
    pos, _ = truth(np.append(t, t[-1] + 1.0), (0.05, -0.1, 0.3, -0.45), t0=t_hit)
    px = CAM.pixels(ball_xyz(CALS[0].rest_x_m, CALS[0].rest_y_m, pos[:-1]))
    px += np.random.default_rng(9).normal(0.0, PX_NOISE, px.shape)
    restarted_at = None
    for ti, p in zip(t, px):
        est.add_observation(0, float(ti), *map(float, p))
        if restarted_at is None and est.counters["strike_restart"] == 1:
            restarted_at = float(ti)
    assert restarted_at is not None and 0.06 <= restarted_at - t[0] < 0.07
    m = est.model(0)
    want = pos[-1] + [CALS[0].rest_x_m, CALS[0].rest_y_m]
    assert m is not None and np.hypot(*(np.array(position_at(m, t[-1] + 1.0)) - want)) < 1e-3
