"""World API: determinism, time keeping, sub-stepping and the truth snapshot."""

from __future__ import annotations

import numpy as np
import pytest

from sim.sim_helpers import plate
from swingstrike.sim.config import load_stand_config
from swingstrike.sim.events import ImpactKind
from swingstrike.arm.racket import RacketState
from swingstrike.sim.trial import draw_trial, make_trial
from swingstrike.sim.world import World

CFG = load_stand_config()  # full physics: drag, spin damping, per-impact scatter


def _busy_trial():
    """Balls thrown at each other, with spins, on full physics."""
    return make_trial(CFG, ((0.0, 0.0), (0.0, 0.02)), ((0.6, 0.05), (-0.4, -0.05)),
                      spin_rad_s=(1.5, -3.0))


def _wall(t: float) -> RacketState:
    """A still plate 12 cm beyond ball 2's rest position: ball 2 bounces off it."""
    return plate((0.37, 0.0, 0.20), (-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), axis_u=(0.0, 1.0, 0.0))


def _run(seed: int, t0: float = 0.0) -> tuple[np.ndarray, list]:
    world = World(CFG, seed)
    world.reset(_busy_trial(), t0_s=t0)
    samples = []
    for k in range(1, 41):
        world.advance_to(t0 + 0.1 * k, _wall)
        samples.append(world.ball_positions())
    return np.array(samples), list(world.events)


def test_same_seed_same_trajectory_bit_for_bit() -> None:
    a, ev_a = _run(7)
    b, ev_b = _run(7)
    kinds = {e.kind for e in ev_a}
    assert {ImpactKind.BALL_BALL, ImpactKind.RACKET_BALL} <= kinds  # impacts happened
    assert np.array_equal(a, b)
    assert ev_a == ev_b


def test_other_seed_other_impact_scatter() -> None:
    a, ev_a = _run(7)
    c, ev_c = _run(8)
    first = next(e for e in ev_a if e.kind is ImpactKind.BALL_BALL)
    other = next(e for e in ev_c if e.kind is ImpactKind.BALL_BALL)
    assert first.restitution != other.restitution
    assert not np.array_equal(a, c)


def test_start_time_follows_the_machine_clock_without_changing_the_physics() -> None:
    t0 = 81234.5678  # a monotonic clock a day after boot
    world0, world1 = World(CFG, 3), World(CFG, 3)
    trial = draw_trial(CFG, "free", np.random.default_rng(3))
    world0.reset(trial, t0_s=0.0)
    world1.reset(trial, t0_s=t0)
    assert world1.t_s == t0
    world0.advance_to(2.0)
    world1.advance_to(t0 + 2.0)
    assert world1.t_s == t0 + 2.0
    # the same physics; only the sub-step lengths differ in the last bits (t0 + 2 - t0)
    assert np.allclose(world0.ball_positions(), world1.ball_positions(), rtol=0, atol=1e-11)


def test_long_step_is_the_same_as_many_short_ones() -> None:
    trial = draw_trial(CFG, "free", np.random.default_rng(4))
    a, b = World(CFG, 0), World(CFG, 0)
    a.reset(trial)
    b.reset(trial)
    for _ in range(25):
        a.step(0.04)  # one camera field pair per call: 40 sub-steps
    for _ in range(1000):
        b.step(0.001)
    assert a.t_s == pytest.approx(1.0, abs=1e-12)
    assert np.array_equal(a.ball_positions(), b.ball_positions())


def test_advance_to_asks_for_the_racket_at_each_sub_step_start() -> None:
    world = World(CFG, 0)
    world.reset(make_trial(CFG), t0_s=10.0)
    asked: list[float] = []
    world.advance_to(10.0105, lambda t: asked.append(t))
    assert len(asked) == 11  # equal sub-steps, none over dt_max_s
    assert asked[0] == 10.0
    assert np.allclose(np.diff(asked), 0.0105 / 11)
    assert world.t_s == 10.0105
    with pytest.raises(ValueError, match="back in time"):
        world.advance_to(10.0)


def test_truth_snapshot() -> None:
    world = World(CFG, 0)
    trial = draw_trial(CFG, "combo", np.random.default_rng(9))
    world.reset(trial, t0_s=5.0)
    world.advance_to(5.5)
    truth = world.truth()
    assert truth.t_s == 5.5
    assert truth.positions_m.shape == (2, 3) and truth.velocities_m_s.shape == (2, 3)
    assert np.array_equal(truth.positions_m, world.ball_positions())
    with pytest.raises(ValueError):
        truth.positions_m[0, 0] = 0.0  # a snapshot, not a view into the world
    assert truth.string_taut == (True, True)
    assert truth.target is not None and truth.target.standing
    assert truth.target.position_m == CFG.operation("combo").target_position_m
    # spins decay exponentially with each ball's own damping
    for i in range(2):
        beta = CFG.balls[i].spin_damping_per_s
        assert truth.spin_rad_s[i] == pytest.approx(trial.spin_rad_s[i] * np.exp(-beta * 0.5),
                                                    rel=1e-9)
    # balls on their own spheres: rest 0.20 m above the table, on strings of l_i
    for i in range(2):
        r = truth.positions_m[i] - np.array(CFG.pivot_m(i))
        assert np.linalg.norm(r) == pytest.approx(CFG.string_length_m(i), abs=1e-12)


def test_deflection_beyond_the_string_is_refused() -> None:
    world = World(CFG, 0)
    with pytest.raises(ValueError, match="string length"):
        world.reset(make_trial(CFG, ((2.5, 0.0), (0.0, 0.0))))
