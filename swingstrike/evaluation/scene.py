"""The stand in 3D for Foxglove, built from numbers: foxglove.SceneUpdate and FrameTransforms.

Pure message building (no bus): from a truth message (balls, target, the simulated arm's
joint angles) and the estimator's published models, :class:`StandScene` builds the balls,
their strings, the target, the racket and each ball's predicted trajectory (the model over
the next ``horizon_s``), and the transforms stand -> arm base -> each PUMA-560 link ->
racket. :func:`log_message` turns a process log line into a foxglove.Log.

Kept cheap (the scene process runs beside the stand, at 25 Hz so that the balls move
smoothly in the 3D panel, a 10 Hz scene makes a 1.5 m/s ball jump 15 cm per update):

- everything that does not move (sizes, colours, string pivots, the target) is built once
  and copied into each update;
- the arm's forward kinematics (one pinocchio pass for the links and the racket) runs only
  when the joint angles change: an arm at rest costs a re-stamp of the last transforms;
- a predicted trajectory is the nonlinear model integrated (RK4) over ``horizon_s``: it is
  recomputed when the ball's newest model is ``trajectory_period_s`` newer than the one
  drawn, or at once when the newest model puts the ball more than ``redraw_m`` from where
  the drawn one does now (a strike, a re-hang). Each update draws the cached curve from
  the present on, so it starts at the ball whichever model it came from. Integrating a
  curve is most of the scene's CPU: at 2 Hz per ball (the default) the drawn curve is at
  most 0.5 s old and within ``redraw_m`` of the newest prediction.
"""

from __future__ import annotations

import math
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

from swingstrike.arm.puma560 import Puma560
from swingstrike.estimation.model import MotionModel, position_at, positions
from swingstrike.msgs import LogLine, MotionEstimate, SimTruth
from swingstrike.sim.config import StandConfig
from swingstrike.wire import model_from_msg

BALL_COLOURS = (Color(r=0.1, g=0.4, b=0.9, a=1.0), Color(r=0.1, g=0.7, b=0.3, a=1.0))
LOG_LEVELS = {1: Log.DEBUG, 2: Log.INFO, 3: Log.WARNING, 4: Log.ERROR}
TRAJECTORY_POINTS = 60          # over horizon_s


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)


def _set_stamp(stamp: Timestamp, t_ns: int) -> None:
    stamp.seconds, stamp.nanos = divmod(t_ns, 1_000_000_000)


def _pose(p: Any, rot: np.ndarray | None = None) -> Pose:
    q = pin.Quaternion(rot if rot is not None else np.eye(3))
    return Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(x=q.x, y=q.y, z=q.z, w=q.w))


def log_message(line: LogLine) -> Log:
    """A process log line as a foxglove.Log (for Foxglove's Log panel)."""
    return Log(timestamp=_stamp(line.t_ns), level=LOG_LEVELS.get(line.level, Log.UNKNOWN),
               message=line.text, name=line.process)


@dataclass
class Trajectory:
    """A ball's drawn prediction: a line of positions (z = 0) every ``step_s`` from ``t0_s`` on."""

    model: MotionModel          # the model it was computed from
    t0_s: float
    step_s: float
    line: LinePrimitive         # the ball's path template with every point


@dataclass
class SceneFrame:
    """One update of the scene: the primitives, and the arm's transforms when it has joint angles."""

    update: SceneUpdate
    transforms: FrameTransforms | None


class StandScene:
    """Builds the scene's messages (see module docstring); holds the caches between updates."""

    def __init__(self, stand: StandConfig, arm: Puma560, *, horizon_s: float,
                 trajectory_period_s: float, redraw_m: float) -> None:
        self.stand = stand
        self.arm = arm
        self.horizon_s = horizon_s
        self.trajectory_period_s = trajectory_period_s
        self.redraw_m = redraw_m
        self.models: dict[int, MotionModel] = {}
        self._drawn: dict[int, Trajectory] = {}
        self._build_templates()
        self._arm_q: tuple[float, ...] | None = None
        self._tf = FrameTransforms()
        self._racket = CubePrimitive()
        self.update = SceneUpdate()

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

    def on_motion(self, est: MotionEstimate) -> None:
        """Keep each ball's newest published model."""
        for m in est.models:
            self.models[m.ball] = model_from_msg(m)

    # -- predicted trajectories -----------------------------------------------------------------
    def trajectory(self, ball: int, now_s: float) -> Trajectory | None:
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
            drawn = Trajectory(model, now_s, step, line)
            self._drawn[ball] = drawn
        return drawn

    @staticmethod
    def _add_path(line: LinePrimitive, drawn: Trajectory, now_s: float, z_m: float) -> None:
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
        plate = self.arm.config.racket
        hs = plate.plate_half_size_m
        self._racket = CubePrimitive(pose=_pose(r.translation, r.rotation),
                                     size=Vector3(x=2 * hs[0], y=2 * hs[1],
                                                  z=2 * plate.plate_half_thickness_m),
                                     color=Color(r=0.8, g=0.6, b=0.1, a=1.0))

    def build(self, t: SimTruth) -> SceneFrame:
        """The scene at the truth's instant. The update message is reused (cleared) by the
        next call: publish it before building the next one."""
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
        if q.shape != (6,):
            return SceneFrame(up, None)
        self._arm(q)
        e.cubes.append(self._racket)
        for tr in self._tf.transforms:
            _set_stamp(tr.timestamp, t.t_ns)
        return SceneFrame(up, self._tf)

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
