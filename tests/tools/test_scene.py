"""The 3D scene process (procs/scene.py), driven without zenoh: what it subscribes to and
publishes; the messages themselves are tests/evaluation/test_scene.py's."""

from __future__ import annotations

from typing import Any

import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from evaluation.scene_helpers import estimate, truth
from swingstrike.evaluation.scene import TRAJECTORY_POINTS
from swingstrike.msgs import LogLine
from swingstrike.procs.scene import Scene
from swingstrike.runtime import topics


class _Pub:
    def __init__(self) -> None:
        self.sent: list[tuple[bytes, int | None]] = []

    def put(self, msg: Any, data_time_ns: int | None = None) -> None:
        self.sent.append((msg.SerializeToString(), data_time_ns))


class _Node:
    def __init__(self) -> None:
        self.handlers: dict[str, Any] = {}
        self.pubs: dict[str, _Pub] = {}
        self.periods: list[float] = []

    def publisher(self, key: str, cls: Any, **_: Any) -> _Pub:
        return self.pubs.setdefault(key, _Pub())

    def subscribe(self, key: str, cls: Any, handler: Any, **_: Any) -> None:
        self.handlers[key] = handler

    def every(self, period_s: float, fn: Any) -> None:
        self.periods.append(period_s)


@pytest.fixture
def scene() -> tuple[Scene, _Node]:
    node = _Node()
    return Scene(node, {}), node  # type: ignore[arg-type]


def test_the_scene_publishes_the_newest_truth_with_the_arm_and_predictions(scene) -> None:
    sc, node = scene
    assert node.periods == [pytest.approx(1 / 25)]
    sc.publish()                                      # no truth yet: nothing
    assert not node.pubs[topics.PREFIX + "/scene"].sent
    q = [0.0, -0.5, 0.5, 0.0, 0.3, 0.0]
    node.handlers[topics.MOTION](estimate(100.0, 0.1))
    node.handlers[topics.TRUTH](truth(100.0, q))
    sc.publish()
    data, t_ns = node.pubs[topics.PREFIX + "/scene"].sent[-1]
    e = SceneUpdate.FromString(data).entities[0]
    assert t_ns == round(100.0 * 1e9)
    assert len(e.lines) == 4 and len(e.lines[1].points) == TRAJECTORY_POINTS
    tf = FrameTransforms.FromString(node.pubs[topics.PREFIX + "/scene/tf"].sent[-1][0])
    assert {t.child_frame_id for t in tf.transforms} >= {"arm_base", "link6", "racket"}


def test_log_lines_are_republished_as_foxglove_logs(scene) -> None:
    _, node = scene
    node.handlers[topics.LOG.format(process="*")](LogLine(t_ns=5, level=2, text="hi",
                                                          process="planner"))
    data, t_ns = node.pubs[topics.PREFIX + "/scene/log"].sent[-1]
    assert t_ns == 5 and Log.FromString(data).message == "hi"
