"""Scene: the stand in 3D for Foxglove (foxglove.SceneUpdate and foxglove.FrameTransforms).

An evaluation process (it draws the simulator's truth, which no pipeline process reads):
at ``rate_hz`` it publishes on ss/scene the balls, their strings, the target, the racket
and each ball's predicted trajectory (the estimator's published model over the next
``horizon_s``), and on ss/scene/tf the transforms stand -> arm base -> each PUMA-560 link
-> racket, from the simulated arm's joint angles. Process log lines are also republished
as foxglove.Log on ss/scene/log so Foxglove's Log panel shows them. The messages are built
by swingstrike.evaluation.scene (what is cached and when a trajectory is recomputed).

params: rate_hz (25), horizon_s (3.0), trajectory_rate_hz (2), redraw_m (0.01), stand;
declared with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import sys
from typing import Any

from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from swingstrike.arm.stand_arm import arm_of
from swingstrike.evaluation.scene import StandScene, log_message
from swingstrike.msgs import LogLine, MotionEstimate, SimTruth
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main
from swingstrike.sim.config import load_stand_config

PARAMS = ParamSpec(
    "scene",
    Param("rate_hz", float, 25.0, "scene updates per second, Hz", gt=0.0, le=100.0),
    Param("horizon_s", float, 3.0, "predicted trajectories this far ahead, s", gt=0.0, le=30.0),
    Param("trajectory_rate_hz", float, 2.0, "a trajectory is recomputed at most this often "
          "unless the ball moved away from it, Hz", gt=0.0, le=100.0),
    Param("redraw_m", float, 0.01, "recompute a trajectory at once when the newest model puts "
          "the ball this far from it, m", ge=0.0, le=1.0),
    Param("stand", str, None, "stand TOML (unset: the packaged one)"),
)


class Scene:
    """Publishes the 3D scene at ``rate_hz`` from the newest truth (see module docstring)."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        stand = load_stand_config(params["stand"])
        self.scene = StandScene(stand, arm_of(stand.description),
                                horizon_s=params["horizon_s"],
                                trajectory_period_s=1.0 / params["trajectory_rate_hz"],
                                redraw_m=params["redraw_m"])
        self.truth: SimTruth | None = None
        self.pub = node.publisher(topics.PREFIX + "/scene", SceneUpdate)
        self.tf_pub = node.publisher(topics.PREFIX + "/scene/tf", FrameTransforms)
        self.log_pub = node.publisher(topics.PREFIX + "/scene/log", Log)
        node.subscribe(topics.TRUTH, SimTruth, self.on_truth, keep="latest")
        node.subscribe(topics.MOTION, MotionEstimate, self.scene.on_motion, keep="latest")
        # log lines are republished for Foxglove's Log panel at the next wake (at most
        # IDLE_WAKE_S later): none wakes the loop on its own
        node.subscribe(topics.LOG.format(process="*"), LogLine, self.on_log, wake=False)
        node.every(1.0 / params["rate_hz"], self.publish)

    def on_truth(self, t: SimTruth) -> None:
        self.truth = t

    def on_log(self, line: LogLine) -> None:
        self.log_pub.put(log_message(line), line.t_ns)

    def publish(self) -> None:
        t = self.truth
        if t is None:
            return
        frame = self.scene.build(t)
        if frame.transforms is not None:
            self.tf_pub.put(frame.transforms, t.t_ns)
        self.pub.put(frame.update, t.t_ns)


EVALUATION = True   # reads the simulator's truth: evaluation, not pipeline


def setup(node: Node, params: dict[str, Any]) -> Scene:
    return Scene(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup, evaluation=True))
