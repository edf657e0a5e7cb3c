"""Strike-time equations of section 5: analytic target roots, numeric (5.1)/(5.2) roots, tau."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from planning.plan_helpers import (
    COMBO_TARGET,
    OMEGA,
    REST1,
    REST2,
    TARGET,
    ball_case,
    combo_case,
    linear,
)

from swingstrike.estimation.model import deflection_at, position_at, state_at
from swingstrike.tools.bench.planning import orbit_model
from swingstrike.planning.geometry import bisector_plane
from swingstrike.planning.ball_roots import (
    ball_ratio_residual,
    ball_residual,
    ball_roots,
    ball_sine,
    bisector_roots,
    plane_distance,
)
from swingstrike.planning.combo_roots import combo_ratio_residual, combo_residual, combo_roots
from swingstrike.planning.strike_time import (
    StrikeTimeConfig,
    TauTable,
    bracket_roots,
    distance_at,
    equivalent_coefficients,
)
from swingstrike.planning.target_roots import target_ratio_residual, target_residual, target_roots

CFG = StrikeTimeConfig()
TAU = TauTable.physical()
coef = st.floats(-0.3, 0.3, allow_nan=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(c1=coef, c2=coef, c3=coef, c4=coef, epoch=st.floats(-5.0, 5.0))
def test_target_roots_are_on_the_line_spaced_pi_over_omega(c1: float, c2: float, c3: float,
                                                           c4: float, epoch: float) -> None:
    m = linear(0, REST1, (c1, c2, c3, c4), epoch=epoch)
    amp = max(abs(c1), abs(c2), abs(c3), abs(c4))
    if amp < 0.01:
        return
    roots = target_roots(m, TARGET, 0.0, 10.0, CFG)
    assert len(roots) >= 5                      # 10 s / (pi / w) = 6.7 roots
    ux, uy = TARGET[0] - REST1[0], TARGET[1] - REST1[1]
    for r in roots:
        dx, dy = deflection_at(m, r.t_s)
        # on the line through the rest position and the target: cross product zero
        # (float64 rounding of products of ~0.1 m terms: 1e-11 absolute; hypothesis found a
        # root at t = 0 with a residual of 9e-12)
        assert abs(target_residual(m, TARGET, r.t_s)) <= 1e-11 + 1e-9 * amp * amp
        if abs(dy) > 1e-3:                      # the paper's ratio form, away from its pole
            assert abs(target_ratio_residual(m, TARGET, r.t_s)) < 1e-6
        s = (dx * ux + dy * uy) / math.hypot(ux, uy)
        if abs(s) > 1e-9:
            assert r.group == ("near" if s < 0.0 else "far")
        assert 0.0 <= r.t_s <= 10.0
    steps = np.diff([r.t_s for r in roots])
    np.testing.assert_allclose(steps, math.pi / OMEGA, rtol=0, atol=1e-9)
    s_k = [(deflection_at(m, r.t_s)[0] * ux + deflection_at(m, r.t_s)[1] * uy) for r in roots]
    if min(abs(v) for v in s_k) > 1e-6:        # (s = 0: an orbit crossing the line at rest)
        groups = [r.group for r in roots]
        assert all(a != b for a, b in zip(groups, groups[1:]))   # the groups interleave


def test_target_roots_of_a_swing_along_the_line_are_its_turning_points() -> None:
    # ball 1 swings exactly along the line rest -> target (+y): every instant is on the line
    m = linear(0, REST1, (0.0, 0.0, 0.12, 0.05))
    roots = target_roots(m, TARGET, 0.0, 6.0, CFG)
    assert len(roots) >= 3
    for r in roots:
        _, dy, _, vy = state_at(m, r.t_s)
        assert abs(vy) < 0.01 * OMEGA * 0.13    # (nearly) at rest: a turning point
        assert r.group == ("near" if dy < 0 else "far")


def test_nonlinear_target_roots_are_refined_on_the_model() -> None:
    # a 30 x 15 cm orbit: precession and the longer period move the roots off the analytic
    # progression of the equivalent linear motion
    m = orbit_model(0, REST1, 0.30, 0.15, 0.4, 0.7, kind="nonlinear")
    roots = target_roots(m, TARGET, 0.0, 8.0, CFG)
    assert len(roots) >= 4
    for r in roots:
        assert abs(target_residual(m, TARGET, r.t_s)) < 1e-7   # xtol 1e-7 s x ~0.3 m^2/s
    c1, c2, c3, c4 = equivalent_coefficients(m)
    lin = linear(0, REST1, (c1, c2, c3, c4))
    lin_roots = target_roots(lin, TARGET, 0.0, 8.0, CFG)
    shifts = [min(abs(r.t_s - q.t_s) for q in lin_roots) for r in roots]
    assert max(shifts) > 1e-3                   # the refinement mattered
    assert max(shifts) < 0.45 * math.pi / OMEGA


def test_bracket_roots_rejects_poles() -> None:
    def f(t: float) -> float:
        return math.cos(t) / math.sin(t)

    def g(t: np.ndarray) -> np.ndarray:
        return np.cos(t) / np.sin(t)

    roots = list(bracket_roots(g, f, 0.1, 9.0, 0.01, 1e-10))
    # cot has roots at pi/2 + k pi and sign changes (poles) at k pi: only the roots remain
    np.testing.assert_allclose(roots, [math.pi / 2, 3 * math.pi / 2, 5 * math.pi / 2],
                               atol=1e-8)


def test_ball_roots_satisfy_5_1_and_none_is_spurious() -> None:
    bat, other = ball_case()
    roots = list(ball_roots(bat, other, 0.0, 8.0, TAU, CFG))
    assert len(roots) >= 3
    for r in roots:
        assert abs(ball_residual(bat, other, r.t_s, r.tau_s)) < 1e-7   # brentq xtol 1e-7 s
        sine, nd = ball_sine(bat, other, r.t_s, r.tau_s)
        assert sine < CFG.max_sine_residual and nd >= CFG.min_deflection_m
        _, dy0 = deflection_at(bat, r.t_s)
        x2, y2 = position_at(other, r.t_s + r.tau_s)
        y_big = y2 - bat.rest_y_m - dy0
        if abs(dy0) > 1e-3 and abs(y_big) > 1e-3:
            assert abs(ball_ratio_residual(bat, other, r.t_s, r.tau_s)) < 1e-5
        # tau from the table at the distance between the balls at t_s (converged)
        assert abs(r.tau_s - TAU.lookup(distance_at(bat, other, r.t_s))) < 5e-3
        assert 0.0 < r.tau_s <= 0.3
        v1, v2 = state_at(bat, r.t_s), state_at(other, r.t_s)
        dot = v1[2] * v2[2] + v1[3] * v2[3]
        assert r.group == ("opposite" if dot < 0 else "same")
    assert all(b.t_s - a.t_s > 1e-3 for a, b in zip(roots, roots[1:]))


def test_ball_roots_skip_the_cross_product_zero_at_the_rest_point() -> None:
    # bat ball swinging along y through its rest point, target ball hanging still on +x:
    # its deflection is never parallel to the line to ball 2 (along x), but the
    # cross-multiplied (5.1) vanishes each time the bat ball passes its rest point
    bat = linear(0, REST1, (0.0, 0.0, 0.10, 0.05))
    other = linear(1, REST2, (0.0, 0.0, 0.0, 0.0))
    tau0 = TauTable((0.0,), (0.0,))

    def f(t: float) -> float:
        return ball_residual(bat, other, t, 0.0)

    def g(t: np.ndarray) -> np.ndarray:
        return np.array([f(float(x)) for x in t])

    assert len(list(bracket_roots(g, f, 0.0, 6.0, 0.01, 1e-9))) >= 3   # they exist...
    assert list(ball_roots(bat, other, 0.0, 6.0, tau0, CFG)) == []      # ...and are rejected


def test_combo_roots_satisfy_5_2_with_the_half_space_group() -> None:
    bat, other = combo_case()
    roots = list(combo_roots(bat, other, COMBO_TARGET, 0.0, 8.0, TAU, CFG))
    assert any(r.group == "front" for r in roots)
    xb, yb, xb0, yb0 = other.rest_x_m, other.rest_y_m, bat.rest_x_m, bat.rest_y_m
    for r in roots:
        assert abs(combo_residual(bat, other, COMBO_TARGET, r.t_s, r.tau_s)) < 1e-7
        # the ratio form is ill-conditioned with the target near the line of the rests
        assert abs(combo_ratio_residual(bat, other, COMBO_TARGET, r.t_s, r.tau_s)) < 1e-3
        x, y = position_at(other, r.t_s)
        half_space = (xb - xb0) * (xb - x) + (yb - yb0) * (yb - y) > 0
        if r.group == "front":
            assert half_space
            x1, y1 = position_at(bat, r.t_s)
            x2, y2 = position_at(other, r.t_collision_s)
            # ball 2 between ball 1 and the target on the strike line
            assert (x2 - x1) * (COMBO_TARGET[0] - x1) + (y2 - y1) * (COMBO_TARGET[1] - y1) > 0


def test_bisector_roots_put_ball2_at_the_plane() -> None:
    bat, other = ball_case()
    plane = bisector_plane(REST1, REST2)
    roots = list(bisector_roots(bat, other, plane, 0.0335, 0.0, 8.0, TAU, CFG))
    assert roots and all(r.kind == "plane" for r in roots)
    for r in roots:
        assert abs(plane_distance(other, plane, r.t_collision_s) - 0.0335) < 1e-7
        assert r.t_collision_s - r.t_s == pytest.approx(r.tau_s)
        assert abs(r.tau_s - TAU.lookup(distance_at(bat, other, r.t_s))) < 5e-3


def test_bisector_roots_fall_back_to_the_nearest_approach() -> None:
    bat, _ = ball_case()
    other = orbit_model(1, REST2, 0.08, 0.04, 0.0, 0.0)   # never reaches x = 0
    plane = bisector_plane(REST1, REST2)
    roots = list(bisector_roots(bat, other, plane, 0.0335, 0.0, 8.0, TAU, CFG))
    assert roots and all(r.kind == "nearest" for r in roots)
    for r in roots:
        t = r.t_collision_s
        g0 = plane_distance(other, plane, t)
        assert g0 <= plane_distance(other, plane, t - 0.05)
        assert g0 <= plane_distance(other, plane, t + 0.05)


def test_tau_table() -> None:
    tab = TauTable.physical(ball_speed_m_s=1.0, contact_distance_m=0.067, tau_max_s=0.3)
    assert tab.lookup(0.0) == 0.0
    assert tab.lookup(0.267) == pytest.approx(0.2, abs=1e-9)
    assert tab.lookup(5.0) == pytest.approx(0.3)
    assert all(b >= a for a, b in zip(tab.taus_s, tab.taus_s[1:]))
    custom = TauTable((0.2, 0.4), (0.1, 0.25))
    assert custom.lookup(0.3) == pytest.approx(0.175)
    assert custom.lookup(0.0) == 0.1
    with pytest.raises(ValueError):
        TauTable((0.4, 0.2), (0.1, 0.2))
    with pytest.raises(ValueError):
        TauTable((0.1,), (math.nan,))
    with pytest.raises(ValueError):
        TauTable((0.1, 0.2), (0.1,))
