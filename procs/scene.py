"""Scene: the stand in 3D for Foxglove (foxglove.SceneUpdate and foxglove.FrameTransforms).

An evaluation process (it draws the simulator's truth, which no pipeline process reads):
at ``rate_hz`` it publishes on ss/scene the balls, their strings, the target, the racket
and each ball's predicted trajectory (the estimator's published model over the next
``horizon_s``), and on ss/scene/tf the transforms stand -> arm base -> each PUMA-560 link
-> racket, from the simulated arm's joint angles. Process log lines are also republished
as foxglove.Log on ss/scene/log so Foxglove's Log panel shows them.

Kept cheap (it runs beside the stand, at 25 Hz so that the balls move smoothly in the 3D
panel, a 10 Hz scene makes a 1.5 m/s ball jump 15 cm per update):

- everything that does not move (sizes, colours, string pivots, the target) is built once
  and copied into each update;
- the arm's forward kinematics (one pinocchio pass for the links and the racket) runs only
  when the joint angles change: an arm at rest costs a re-stamp of the last transforms;
- a predicted trajectory is the nonlinear model integrated (RK4) over ``horizon_s``: it is
  recomputed when the ball's newest model is ``1 / trajectory_rate_hz`` newer than the one
  drawn, or at once when the newest model puts the ball more than ``redraw_m`` from where
  the drawn one does now (a strike, a re-hang). Each update draws the cached curve from
  the present on, so it starts at the ball whichever model it came from. Integrating a
  curve is most of the scene's CPU: at 2 Hz per ball (the default) the drawn curve is at
  most 0.5 s old and within ``redraw_m`` of the newest prediction.

params: rate_hz (25), horizon_s (3.0), trajectory_rate_hz (2), redraw_m (0.01), stand;
declared with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp

from swingstrike.arm.stand_arm import load_arm
from swingstrike.estimation.model import MotionModel, position_at, positions
from swingstrike.msgs import LogLine, MotionEstimate, SimTruth
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main
from swingstrike.sim.config import load_stand_config
from swingstrike.wire import model_from_msg

BALL_COLOURS = (Color(r=0.1, g=0.4, b=0.9, a=1.0), Color(r=0.1, g=0.7, b=0.3, a=1.0))
LOG_LEVELS = {1: Log.DEBUG, 2: Log.INFO, 3: Log.WARNING, 4: Log.ERROR}
TRAJECTORY_POINTS = 60          # over horizon_s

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


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)


def _set_stamp(stamp: Timestamp, t_ns: int) -> None:
    stamp.seconds, stamp.nanos = divmod(t_ns, 1_000_000_000)


def _pose(p: Any, rot: np.ndarray | None = None) -> Pose:
    q = pin.Quaternion(rot if rot is not None else np.eye(3))
    return Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(x=q.x, y=q.y, z=q.z, w=q.w))


@dataclass
class _Trajectory:
    """A ball's drawn prediction: a line of positions (z = 0) every ``step_s`` from ``t0_s`` on."""

    model: MotionModel          # the model it was computed from
    t0_s: float
    step_s: float
    line: LinePrimitive         # the ball's path template with every point


class Scene:
    """Builds and publishes the 3D scene (see module docstring)."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        self.stand = load_stand_config(params["stand"])
        self.arm = load_arm(params["stand"])
        self.horizon_s = params["horizon_s"]
        self.trajectory_period_s = 1.0 / params["trajectory_rate_hz"]
        self.redraw_m = params["redraw_m"]
        self.truth: SimTruth | None = None
        self.models: dict[int, MotionModel] = {}
        self._drawn: dict[int, _Trajectory] = {}
        self._build_templates()
        self._arm_q: tuple[float, ...] | None = None
        self._tf = FrameTransforms()
        self._racket = CubePrimitive()
        self.update = SceneUpdate()
        self.pub = node.publisher(topics.PREFIX + "/scene", SceneUpdate)
        self.tf_pub = node.publisher(topics.PREFIX + "/scene/tf", FrameTransforms)
        self.log_pub = node.publisher(topics.PREFIX + "/scene/log", Log)
        node.subscribe(topics.TRUTH, SimTruth, self.on_truth, keep="latest")
        node.subscribe(topics.MOTION, MotionEstimate, self.on_motion, keep="latest")
        node.subscribe(topics.LOG.format(process="*"), LogLine, self.on_log)
        node.every(1.0 / params["rate_hz"], self.publish)

    def _build_templates(self) -> None:
        """The parts of the scene that never move, built once."""
        grey = Color(r=0.3, g=0.3, b=0.3, a=1.0)
        self._spheres: list[SpherePrimitive] = []
        self._strings: list[LinePrimitive] = []
        self._paths: list[LinePrimitive] = []
        for i, colour in enumerate(BALL_COLOURS[:len(self.stand.balls)]):
            d = self.stand.balls[i].diameter_m
            self._spheres.append(SpherePrimitive(pose=_pose((0.0, 0.0, 0.0)),
                                                 size=Vector3(x=d, y=d, z=d), color=colour))
            px, py, pz = self.stand.pivot_m(i)
            self._strings.append(LinePrimitive(
                type=LinePrimitive.LINE_STRIP, thickness=1.5, scale_invariant=True,
                points=[Point3(x=px, y=py, z=pz), Point3()], color=grey))
            self._paths.append(LinePrimitive(
                type=LinePrimitive.LINE_STRIP, thickness=2.0, scale_invariant=True,
                pose=_pose((0.0, 0.0, 0.0)),
                color=Color(r=colour.r, g=colour.g, b=colour.b, a=0.6)))
        self._targets: dict[bool, list[CylinderPrimitive]] = {True: [], False: []}
        tc = self.stand.target
        for name in ("target", "combo"):
            op = self.stand.operations.get(name)
            if op is not None and op.target_position_m is not None:
                tx, ty, _ = op.target_position_m
                for standing in (True, False):
                    self._targets[standing].append(CylinderPrimitive(
                        pose=_pose((tx, ty, tc.base_z_m + tc.height_m / 2)),
                        size=Vector3(x=2 * tc.radius_m, y=2 * tc.radius_m, z=tc.height_m),
                        color=Color(r=0.9, g=0.2, b=0.1, a=1.0 if standing else 0.3)))

    def on_truth(self, t: SimTruth) -> None:
        self.truth = t

    def on_motion(self, est: MotionEstimate) -> None:
        for m in est.models:
            self.models[m.ball] = model_from_msg(m)

    def on_log(self, line: LogLine) -> None:
        self.log_pub.put(Log(timestamp=_stamp(line.t_ns), level=LOG_LEVELS.get(line.level, Log.UNKNOWN),
                             message=line.text, name=line.process), line.t_ns)

    # -- predicted trajectories -----------------------------------------------------------------
    def trajectory(self, ball: int, now_s: float) -> _Trajectory | None:
        """The drawn prediction of a ball, recomputed when due (see module docstring)."""
        model = self.models.get(ball)
        if model is None:
            return None
        drawn = self._drawn.get(ball)
        if drawn is not None and drawn.model is not model:
            due = model.epoch_s - drawn.model.epoch_s >= self.trajectory_period_s
            if not due:
                nx, ny = position_at(model, now_s)
                dx, dy = position_at(drawn.model, now_s)
                due = math.hypot(nx - dx, ny - dy) > self.redraw_m
            if due:
                drawn = None
        if drawn is None:
            step = self.horizon_s / (TRAJECTORY_POINTS - 1)
            # long enough to still reach horizon_s ahead when it is a refresh period old
            n = TRAJECTORY_POINTS + math.ceil(self.trajectory_period_s / step) + 1
            pos = positions(model, now_s + step * np.arange(n))
            line = LinePrimitive()
            line.CopyFrom(self._paths[ball])
            line.points.extend([Point3(x=x, y=y) for x, y in pos.tolist()])
            drawn = _Trajectory(model, now_s, step, line)
            self._drawn[ball] = drawn
        return drawn

    @staticmethod
    def _add_path(line: LinePrimitive, drawn: _Trajectory, now_s: float, z_m: float) -> None:
        """The cached curve from the present on (TRAJECTORY_POINTS points), at height z_m.

        Copy and cut, not extend: upb copies a whole message in C, while extending a
        repeated field copies point by point (~10x slower).
        """
        line.CopyFrom(drawn.line)
        first = max(0, min(int((now_s - drawn.t0_s) / drawn.step_s),
                           len(line.points) - TRAJECTORY_POINTS))
        del line.points[first + TRAJECTORY_POINTS:]
        del line.points[:first]
        line.pose.position.z = z_m

    # -- the arm --------------------------------------------------------------------------------
    def _arm(self, q: np.ndarray) -> None:
        """Transforms and racket cube for joint angles q (cached while the arm is at rest)."""
        key = tuple(q.tolist())
        if key == self._arm_q:
            return
        self._arm_q = key
        self._tf = self.transforms(q, Timestamp())
        base = self.arm.config.base.transform()
        r = base * self.arm.data.oMf[self.arm.racket_frame_id]
        hs = self.arm.config.racket.plate_half_size_m
        self._racket = CubePrimitive(pose=_pose(r.translation, r.rotation),
                                     size=Vector3(x=2 * hs[0], y=2 * hs[1], z=0.004),
                                     color=Color(r=0.8, g=0.6, b=0.1, a=1.0))

    def publish(self) -> None:
        t = self.truth
        if t is None:
            return
        now_s = t.t_ns * 1e-9
        up = self.update
        up.Clear()
        e = up.entities.add(frame_id="stand", id="stand")
        _set_stamp(e.timestamp, t.t_ns)
        for i, b in enumerate(t.balls[:len(self._spheres)]):
            p = b.position
            s = e.spheres.add()
            s.CopyFrom(self._spheres[i])
            s.pose.position.x, s.pose.position.y, s.pose.position.z = p.x, p.y, p.z
            string = e.lines.add()
            string.CopyFrom(self._strings[i])
            end = string.points[1]
            end.x, end.y, end.z = p.x, p.y, p.z
            drawn = self.trajectory(i, now_s)
            if drawn is not None:
                self._add_path(e.lines.add(), drawn, now_s, p.z)
        e.cylinders.extend(self._targets[t.target_standing])
        q = np.asarray(t.arm_q, dtype=float)
        if q.shape == (6,):
            self._arm(q)
            e.cubes.append(self._racket)
            for tr in self._tf.transforms:
                _set_stamp(tr.timestamp, t.t_ns)
            self.tf_pub.put(self._tf, t.t_ns)
        self.pub.put(up, t.t_ns)

    def transforms(self, q: np.ndarray, stamp: Timestamp) -> FrameTransforms:
        """stand -> base -> joint frames (pinocchio FK of the arm model) -> racket."""
        model, data = self.arm.model, self.arm.data
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        out = FrameTransforms()
        base = self.arm.config.base.transform()
        out.transforms.add(timestamp=stamp, parent_frame_id="stand", child_frame_id="arm_base",
                           translation=_pose(base.translation).position,
                           rotation=_pose((0, 0, 0), base.rotation).orientation)
        for j in range(1, model.njoints):
            m = data.oMi[j]
            out.transforms.add(timestamp=stamp, parent_frame_id="arm_base",
                               child_frame_id=f"link{j}", translation=_pose(m.translation).position,
                               rotation=_pose((0, 0, 0), m.rotation).orientation)
        r = data.oMf[self.arm.racket_frame_id]
        out.transforms.add(timestamp=stamp, parent_frame_id="arm_base", child_frame_id="racket",
                           translation=_pose(r.translation).position,
                           rotation=_pose((0, 0, 0), r.rotation).orientation)
        return out


EVALUATION = True   # reads the simulator's truth: evaluation, not pipeline


def setup(node: Node, params: dict[str, Any]) -> Scene:
    return Scene(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup, evaluation=True))
