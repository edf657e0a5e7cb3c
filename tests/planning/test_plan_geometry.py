"""Strike geometry of section 6: tangent-plane normal, contact point, P0/P1, impact law, aim."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from planning.plan_helpers import ALPHA, OMEGA, REST1, REST2, linear

from swingstrike.estimation.model import evaluate
from swingstrike.planning.geometry import (
    BallGeometry,
    ImpactConfig,
    StandGeometry,
    aim_racket,
    ball_after_racket,
    ball_centre,
    ball_velocity,
    bisector_plane,
    contact_point,
    racket_normal,
    racket_speed_for,
    required_velocity,
    string_axis,
    stroke_points,
    tangent_residual,
    target_ball_speed,
)
from swingstrike.planning.outcome import post_impact_model
from swingstrike.stand import packaged_stand

BALL = BallGeometry((-0.25, 0.0, 0.20), 2.20, 0.0335)
defl = st.floats(-0.4, 0.4, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(dx=defl, dy=defl, az=angle)
def test_racket_normal_is_unit_and_tangent_to_the_sphere(dx: float, dy: float,
                                                         az: float) -> None:
    u = (math.cos(az), math.sin(az))
    n = racket_normal(u, dx, dy, BALL.string_length_m)
    assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
    # the paper's condition n_x dx + n_y dy + n_z' sqrt(l^2 - dx^2 - dy^2) = 0 (z' down)
    assert abs(tangent_residual(n, dx, dy, BALL.string_length_m)) < 1e-12
    # equivalently n is orthogonal to the string, pivot -> ball centre
    centre = ball_centre(BALL, REST1, dx, dy)
    pivot = np.array([REST1[0], REST1[1], BALL.pivot_z_m])
    assert abs(float(n @ (centre - pivot))) < 1e-12
    # n_x : n_y = u_x : u_y with the sign of the strike direction
    assert abs(n[0] * u[1] - n[1] * u[0]) < 1e-12
    assert n[0] * u[0] + n[1] * u[1] > 0.0


@settings(max_examples=100, deadline=None)
@given(dx=defl, dy=defl, az=angle)
def test_contact_point_and_stroke_points(dx: float, dy: float, az: float) -> None:
    u = (math.cos(az), math.sin(az))
    centre = ball_centre(BALL, REST1, dx, dy)
    pivot = np.array([REST1[0], REST1[1], BALL.pivot_z_m])
    assert np.linalg.norm(centre - pivot) == pytest.approx(BALL.string_length_m, abs=1e-12)
    n = racket_normal(u, dx, dy, BALL.string_length_m)
    c = contact_point(centre, n, BALL.radius_m)
    assert np.linalg.norm(centre - c) == pytest.approx(BALL.radius_m, abs=1e-12)
    p0, p1 = stroke_points(c, n, 0.20)
    assert np.linalg.norm(p0 - c) == pytest.approx(0.20, abs=1e-12)
    assert np.linalg.norm(p1 - c) == pytest.approx(0.20, abs=1e-12)
    assert np.linalg.norm(p1 - p0) == pytest.approx(0.40, abs=1e-12)
    np.testing.assert_allclose((p1 - p0) / 0.4, n, atol=1e-12)   # moves along its normal
    # horizontal projection along the strike direction, P0 behind the ball
    h = (p1 - p0)[:2]
    assert abs(h[0] * u[1] - h[1] * u[0]) < 1e-12 and h @ np.array(u) > 0
    assert float((centre - p0) @ n) == pytest.approx(0.20 + BALL.radius_m, abs=1e-12)


def test_impact_law_newton_and_tangency() -> None:
    dx, dy = 0.08, -0.12
    v = ball_velocity(BALL, dx, dy, 0.25, -0.30)
    axis = string_axis(BALL, dx, dy)
    assert abs(float(v @ axis)) < 1e-12                # on the sphere's tangent plane
    n = racket_normal((0.3, 0.95), dx, dy, BALL.string_length_m)
    n = n / np.linalg.norm(n)
    for mu in (0.0, 0.35, 2.0):
        after = ball_after_racket(v, n, axis, 0.6, 0.75, mu, 0.55)
        # Newton: relative normal velocity reversed and scaled by e
        assert float((after - 0.6 * n) @ n) == pytest.approx(-0.75 * float((v - 0.6 * n) @ n))
        assert abs(float(after @ axis)) < 1e-12        # the string is neither slack nor jerked
        t_before = v - float(v @ n) * n
        t_after = after - float(after @ n) * n
        assert np.linalg.norm(t_after) <= np.linalg.norm(t_before) + 1e-12
    # the racket speed formula gives the wanted normal speed (any friction)
    v_n = float(v @ n)
    speed = racket_speed_for(0.9, v_n, 0.75)
    after = ball_after_racket(v, n, axis, speed, 0.75, 0.35, 0.55)
    assert float(after @ n) == pytest.approx(0.9)
    # a racket that does not catch up changes nothing
    slow = ball_after_racket(v, n, axis, v_n - 0.1, 0.75, 0.35, 0.55)
    np.testing.assert_array_equal(slow, v)


@pytest.mark.parametrize("mode", ["line", "compensate"])
def test_aim_racket_gives_the_wanted_velocity(mode: str) -> None:
    dx, dy = -0.06, -0.10
    v = ball_velocity(BALL, dx, dy, 0.30, 0.15)          # sideways velocity present
    u = (0.0, 1.0)
    want = (0.0, 0.9)
    line = u if mode == "line" else None
    out = aim_racket(v, dx, dy, BALL, want, packaged_stand().impacts, line_xy=line,
                     iterations=6)
    assert out is not None
    n, speed, after = out
    assert speed > 0.0
    assert abs(tangent_residual(n, dx, dy, BALL.string_length_m)) < 1e-12
    if mode == "line":
        assert abs(n[0]) < 1e-12 and n[1] > 0             # normal along the strike line
        assert float(after[:2] @ np.array(u)) == pytest.approx(0.9, abs=1e-6)
        assert abs(after[0]) > 0.05                         # the sideways velocity stays
    else:
        np.testing.assert_allclose(after[:2], want, atol=2e-3)   # cancelled


def test_required_velocity_reaches_the_point_on_the_model() -> None:
    d0 = (0.05, -0.08)
    arrive = (0.38, 0.10)
    w = required_velocity(d0, arrive, 0.25, ALPHA, OMEGA)
    assert w is not None
    base = linear(0, REST1, (0.0, 0.0, 0.0, 0.0))
    post = post_impact_model(base, 3.0, d0[0], d0[1], w[0], w[1])
    pos = evaluate(post, 3.25)[0][0]
    np.testing.assert_allclose(pos - np.array(REST1), arrive, atol=1e-12)
    assert required_velocity(d0, arrive, math.pi / OMEGA, ALPHA, OMEGA) is None


def test_target_ball_speed_energy() -> None:
    v0 = target_ball_speed(-0.15, 0.40, OMEGA, 0.4)
    assert v0 ** 2 + OMEGA ** 2 * 0.15 ** 2 == pytest.approx(0.4 ** 2 + OMEGA ** 2 * 0.40 ** 2)


def test_bisector_plane() -> None:
    (mx, my), c = bisector_plane(REST1, REST2)
    assert (mx, my) == pytest.approx((1.0, 0.0)) and c == pytest.approx(0.0)
    r1, r2 = (-0.3, 0.1), (0.2, 0.25)
    (mx, my), c = bisector_plane(r1, r2)
    mid = (0.5 * (r1[0] + r2[0]), 0.5 * (r1[1] + r2[1]))
    assert mx * mid[0] + my * mid[1] - c == pytest.approx(0.0, abs=1e-12)
    half = 0.5 * math.hypot(r2[0] - r1[0], r2[1] - r1[1])
    assert mx * r2[0] + my * r2[1] - c == pytest.approx(half)
    # the paper's form: (x_b - x_b0) x + (y_b - y_b0) y = (x_b^2 + y_b^2 - x_b0^2 - y_b0^2) / 2
    lhs = (r2[0] - r1[0]) * mid[0] + (r2[1] - r1[1]) * mid[1]
    assert lhs == pytest.approx((r2[0] ** 2 + r2[1] ** 2 - r1[0] ** 2 - r1[1] ** 2) / 2)


def test_stand_geometry_and_impacts_from_stand_toml() -> None:
    from swingstrike.sim.config import load_stand_config

    stand = load_stand_config()
    geo = StandGeometry.from_description(stand.description)
    assert geo == StandGeometry.default()
    for got, want in zip(geo.balls, packaged_stand().balls):
        assert got.rest_m == want.rest_position_m and got.radius_m == want.radius_m
        # what a tape gives: the nominal length, not the simulated world's own strings
        assert got.string_length_m == packaged_stand().string_length_m
    assert geo.targets_m["target"] == stand.operation("target").target_position_m
    assert geo.targets_m["combo"] == stand.operation("combo").target_position_m
    imp = stand.description.impacts            # what the planner assumes: the lab's [impacts]
    assert isinstance(imp, ImpactConfig) and imp == packaged_stand().impacts
    with pytest.raises(ValueError, match="restitutions in"):
        dataclasses.replace(imp, racket_restitution=1.5)