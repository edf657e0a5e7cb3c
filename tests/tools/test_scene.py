"""The 3D scene process (procs/scene.py), driven without zenoh: what it draws and what it caches."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from swingstrike.estimation.model import MotionModel, positions
from swingstrike.msgs import MotionEstimate, SimTruth
from swingstrike.procs.scene import TRAJECTORY_POINTS, Scene
from swingstrike.runtime import topics
from swingstrike.wire import model_to_msg


class _Pub:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def put(self, msg: Any, data_time_ns: int | None = None) -> None:
        self.sent.append(msg.SerializeToString())


class _Node:
    def __init__(self) -> None:
        self.handlers: dict[str, Any] = {}
        self.pubs: dict[str, _Pub] = {}

    def publisher(self, key: str, cls: Any, **_: Any) -> _Pub:
        return self.pubs.setdefault(key, _Pub())

    def subscribe(self, key: str, cls: Any, handler: Any, **_: Any) -> None:
        self.handlers[key] = handler

    def every(self, period_s: float, fn: Any) -> None:
        pass


def _model(ball: int, epoch_s: float, amplitude_m: float) -> MotionModel:
    return MotionModel(kind="linear", ball=ball, epoch_s=epoch_s, alpha_per_s=0.01,
                       omega_rad_s=2.1, params=np.array([amplitude_m, 0.0, 0.0, amplitude_m / 2]),
                       rest_x_m=0.2 * ball, rest_y_m=0.0, covariance=np.eye(4) * 1e-8,
                       residual_rms_m=1e-4, n_measurements=30, first_time_s=epoch_s - 1.0,
                       last_time_s=epoch_s)


def _estimate(epoch_s: float, amplitude_m: float) -> MotionEstimate:
    est = MotionEstimate()
    for ball in (0, 1):
        model_to_msg(_model(ball, epoch_s, amplitude_m), est.models.add())
    return est


def _truth(t_s: float, q: list[float]) -> SimTruth:
    t = SimTruth(t_ns=round(t_s * 1e9), target_standing=True)
    t.arm_q.extend(q)
    for i in range(2):
        b = t.balls.add()
        b.position.x, b.position.y, b.position.z = 0.2 * i, 0.05, -2.2
    return t


@pytest.fixture
def scene() -> tuple[Scene, _Node]:
    node = _Node()
    return Scene(node, {}), node  # type: ignore[arg-type]


def _last(node: _Node) -> SceneUpdate:
    return SceneUpdate.FromString(node.pubs[topics.PREFIX + "/scene"].sent[-1])


def test_scene_draws_balls_strings_target_racket_and_predictions(scene) -> None:
    sc, node = scene
    q = [0.0, -0.5, 0.5, 0.0, 0.3, 0.0]
    node.handlers[topics.MOTION](_estimate(100.0, 0.1))
    node.handlers[topics.TRUTH](_truth(100.0, q))
    sc.publish()
    e = _last(node).entities[0]
    assert [s.pose.position.y for s in e.spheres] == [0.05, 0.05]
    assert len(e.lines) == 4 and len(e.cubes) == 1 and len(e.cylinders) >= 1
    path = e.lines[1]
    assert len(path.points) == TRAJECTORY_POINTS and path.pose.position.z == pytest.approx(-2.2)
    want = positions(_model(0, 100.0, 0.1), 100.0 + np.linspace(0.0, 3.0, TRAJECTORY_POINTS))
    got = np.array([(p.x, p.y) for p in path.points])
    assert np.allclose(got, want, atol=1e-9)
    # the racket and the tf agree with the arm's own forward kinematics
    pose = sc.arm.fk(np.array(q))
    c = e.cubes[0].pose.position
    assert np.allclose((c.x, c.y, c.z), pose.position_m, atol=1e-9)
    tf = FrameTransforms.FromString(node.pubs[topics.PREFIX + "/scene/tf"].sent[-1])
    assert {t.child_frame_id for t in tf.transforms} >= {"arm_base", "link6", "racket"}
    assert all(t.timestamp.ToNanoseconds() == round(100.0 * 1e9) for t in tf.transforms)


def test_prediction_is_cached_until_due_and_redrawn_when_the_model_jumps(scene) -> None:
    sc, node = scene
    q = [0.0] * 6
    node.handlers[topics.MOTION](_estimate(100.0, 0.1))
    node.handlers[topics.TRUTH](_truth(100.0, q))
    sc.publish()
    first = sc._drawn[0]
    # 40 ms later, a slightly newer model: the drawn curve is kept, shown from the present on
    node.handlers[topics.MOTION](_estimate(100.04, 0.1))
    node.handlers[topics.TRUTH](_truth(100.04, q))
    sc.publish()
    assert sc._drawn[0] is first
    path = _last(node).entities[0].lines[1]
    want = positions(first.model, [100.04 + 1e-12])[0]
    assert abs(path.points[0].x - want[0]) <= 0.1 * 2.1 * 3.0 / 59  # within one grid step
    assert len(path.points) == TRAJECTORY_POINTS
    # a model that puts the ball elsewhere now (a strike) is drawn at once
    node.handlers[topics.MOTION](_estimate(100.08, 0.3))
    node.handlers[topics.TRUTH](_truth(100.08, q))
    sc.publish()
    assert sc._drawn[0] is not first and sc._drawn[0].model.params[0] == 0.3
    # and one a refresh period (1 / trajectory_rate_hz) newer is drawn too
    t_due = 100.08 + sc.trajectory_period_s + 0.02
    node.handlers[topics.MOTION](_estimate(t_due, 0.3))
    node.handlers[topics.TRUTH](_truth(t_due, q))
    before = sc._drawn[0]
    sc.publish()
    assert sc._drawn[0] is not before
