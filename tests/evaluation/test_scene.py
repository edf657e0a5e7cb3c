"""The 3D scene's messages (swingstrike.evaluation.scene), built from numbers: what it draws
and what it caches."""

from __future__ import annotations

import numpy as np
import pytest

from swingstrike.arm.stand_arm import load_arm
from swingstrike.estimation.model import positions
from swingstrike.evaluation.scene import TRAJECTORY_POINTS, StandScene, log_message
from swingstrike.msgs import LogLine
from swingstrike.sim.config import load_stand_config

from evaluation.scene_helpers import estimate, model, truth


@pytest.fixture(scope="module")
def scene() -> StandScene:
    return StandScene(load_stand_config(None), load_arm(None), horizon_s=3.0,
                      trajectory_period_s=0.5, redraw_m=0.01)


@pytest.fixture
def fresh(scene: StandScene) -> StandScene:
    """The module's scene with its caches emptied (building it loads the arm: slow)."""
    scene.models.clear()
    scene._drawn.clear()
    scene._arm_q = None
    return scene


def test_draws_balls_strings_target_racket_and_predictions(fresh: StandScene) -> None:
    q = [0.0, -0.5, 0.5, 0.0, 0.3, 0.0]
    fresh.on_motion(estimate(100.0, 0.1))
    frame = fresh.build(truth(100.0, q))
    e = frame.update.entities[0]
    assert [s.pose.position.y for s in e.spheres] == [0.05, 0.05]
    assert len(e.lines) == 4 and len(e.cubes) == 1 and len(e.cylinders) >= 1
    path = e.lines[1]
    assert len(path.points) == TRAJECTORY_POINTS and path.pose.position.z == pytest.approx(-2.2)
    want = positions(model(0, 100.0, 0.1), 100.0 + np.linspace(0.0, 3.0, TRAJECTORY_POINTS))
    got = np.array([(p.x, p.y) for p in path.points])
    assert np.allclose(got, want, atol=1e-9)
    # the racket and the tf agree with the arm's own forward kinematics
    pose = fresh.arm.fk(np.array(q))
    c = e.cubes[0].pose.position
    assert np.allclose((c.x, c.y, c.z), pose.position_m, atol=1e-9)
    assert frame.transforms is not None
    assert {t.child_frame_id for t in frame.transforms.transforms} >= {"arm_base", "link6",
                                                                      "racket"}
    assert all(t.timestamp.ToNanoseconds() == round(100.0 * 1e9)
               for t in frame.transforms.transforms)


def test_without_joint_angles_there_is_no_arm(fresh: StandScene) -> None:
    frame = fresh.build(truth(100.0, []))
    assert frame.transforms is None and len(frame.update.entities[0].cubes) == 0
    assert len(frame.update.entities[0].lines) == 2          # strings only: no model yet


def test_prediction_is_cached_until_due_and_redrawn_when_the_model_jumps(
        fresh: StandScene) -> None:
    q = [0.0] * 6
    fresh.on_motion(estimate(100.0, 0.1))
    fresh.build(truth(100.0, q))
    first = fresh._drawn[0]
    # 40 ms later, a slightly newer model: the drawn curve is kept, shown from the present on
    fresh.on_motion(estimate(100.04, 0.1))
    path = fresh.build(truth(100.04, q)).update.entities[0].lines[1]
    assert fresh._drawn[0] is first
    want = positions(first.model, [100.04 + 1e-12])[0]
    assert abs(path.points[0].x - want[0]) <= 0.1 * 2.1 * 3.0 / 59  # within one grid step
    assert len(path.points) == TRAJECTORY_POINTS
    # a model that puts the ball elsewhere now (a strike) is drawn at once
    fresh.on_motion(estimate(100.08, 0.3))
    fresh.build(truth(100.08, q))
    assert fresh._drawn[0] is not first and fresh._drawn[0].model.params[0] == 0.3
    # and one a refresh period (trajectory_period_s) newer is drawn too
    t_due = 100.08 + fresh.trajectory_period_s + 0.02
    fresh.on_motion(estimate(t_due, 0.3))
    before = fresh._drawn[0]
    fresh.build(truth(t_due, q))
    assert fresh._drawn[0] is not before


def test_a_log_line_becomes_a_foxglove_log() -> None:
    log = log_message(LogLine(t_ns=3_000_000_007, level=3, text="late", process="tracker"))
    assert (log.timestamp.seconds, log.timestamp.nanos) == (3, 7)
    assert log.level == log.WARNING and log.message == "late" and log.name == "tracker"
    assert log_message(LogLine(level=9)).level == log.UNKNOWN
