"""Tracker: the paper's section 2 vision loop, one field at a time, newest field first.

It takes the background from the grabber's queryable, evaluates the estimator's latest
published motion model of each ball at the field's exposure time to centre its predicted
windows (no round trip), and publishes each ball's centre on ss/tracker/observations and
what it read on ss/camera/NAME/annotations (foxglove.ImageAnnotations) on the field's
timestamp. Until models arrive it predicts from its own last fields.

params: camera ("cam0"), calibration (path; default the user's own, else the packaged one),
use_estimator (true), annotations (true), tracker (table of TrackerConfig overrides),
frames ("latest": a late tracker skips to the newest field and counts the drops, as the live
loop must; "all": every field in order, for deterministic reprocessing of a log),
stand (path; default the packaged one: its camera mount gives the pixel pitch); declared with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np
import zenoh
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

from swingstrike.calibration_file import CalibrationFileError, camera_geometry, load_calibration
from swingstrike.resources import default_calibration
from swingstrike.estimation.model import position_at
from swingstrike.estimation.pseudo import PseudoMap
from swingstrike.msgs import BallObservations, ExperimentCommand, Frame, MotionEstimate
from swingstrike.runtime import topics
from swingstrike.runtime.bus import MalformedMessage, decode
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec, dataclass_table
from swingstrike.runtime.process import process_main
from swingstrike.vision.kernels import warm_up as warm_up_kernels
from swingstrike.vision.config import TrackerConfig
from swingstrike.vision.results import FrameError, NoBackgroundError
from swingstrike.runtime.trial import TrialGate
from swingstrike.stand import load_stand
from swingstrike.vision.estimator_models import EstimatorModels
from swingstrike.vision.tracker import Tracker
from swingstrike.wire import (
    annotations_bytes,
    frame_pixels,
    model_from_msg,
    observations_msg,
)

#: How often the tracker asks the grabber for the background until it has it (s): the
#: grabber answers at once ("not captured yet" while it collects its fields), so a short
#: period costs a query per tick for the first second and brings the first tracked field
#: up to 0.4 s sooner than a 0.5 s one.
BACKGROUND_QUERY_PERIOD_S = 0.1

PARAMS = ParamSpec(
    "tracker",
    Param("camera", str, "cam0", "camera name (topics ss/camera/NAME/...)"),
    Param("calibration", str, None, "calibration TOML (unset: the user's own, from "
          "`swingstrike calibrate`, else the packaged one)"),
    Param("use_estimator", bool, True, "centre the windows on the estimator's models"),
    Param("annotations", bool, True, "publish what it read as foxglove.ImageAnnotations"),
    Param("tracker", dict, {}, "TrackerConfig overrides (swingstrike/vision/config.py)",
          check=dataclass_table(TrackerConfig)),
    Param("frames", str, "latest", "\"latest\": skip to the newest field (live); \"all\": "
          "every field in order (deterministic reprocessing)", choices=("latest", "all")),
    Param("stand", str, None, "stand TOML, for its camera mount (unset: the packaged one)"),
)


class TrackerProcess:
    """Wires swingstrike.vision.Tracker to frames, models and the bus."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        self.camera = params["camera"]
        self.tracker = Tracker(TrackerConfig(**params["tracker"]))
        self.mount = load_stand(params["stand"]).camera
        self.use_estimator = params["use_estimator"]
        self.annotate = params["annotations"]
        self.maps: list[PseudoMap] | None = None
        self._cal_path = params["calibration"] or default_calibration()
        self.models: dict[int, Any] = {}                 # the models used for this field
        self.history: EstimatorModels = EstimatorModels()   # the recent ones per ball
        self.obs_pub = node.publisher(topics.OBSERVATIONS, BallObservations,
                                      priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)
        self.ann_pub = node.publisher(topics.ANNOTATIONS.format(camera=self.camera),
                                      ImageAnnotations)
        self._have_bg = False
        self.gate = TrialGate()
        self._last_bg_query = 0.0
        self._not_found_since: float | None = None
        keep = params["frames"]
        # commands first: the main loop drains the inboxes in this order, so a reset that
        # has arrived applies before a field that arrived with it
        node.subscribe(topics.COMMAND, ExperimentCommand, self.on_command)
        node.subscribe(topics.FRAMES.format(camera=self.camera), Frame, self.on_frame,
                       keep=keep, time_of=lambda f: f.header.exposure_ns)
        if self.use_estimator:
            node.subscribe(topics.MOTION, MotionEstimate, self.on_motion, keep="latest")
        node.every(BACKGROUND_QUERY_PERIOD_S, self._query_background)
        warm_up_kernels()        # load the compiled windows now, not at the first field
        node.status = "waiting for the background"

    # -- inputs ------------------------------------------------------------------------------
    def _query_background(self) -> None:
        if self._have_bg:
            return
        try:
            replies = self.node.session.get(topics.BACKGROUND.format(camera=self.camera),
                                            timeout=1.0)
            for reply in replies:
                if reply.ok is None:
                    continue
                bg = decode(reply.ok, Frame)
                self.set_background(frame_pixels(bg))
                return
        except (MalformedMessage, ValueError, zenoh.ZError) as exc:
            self.node.log("warning", f"background query failed: {exc}")

    def set_background(self, img: np.ndarray) -> None:
        self.tracker.set_background(img.copy())
        h, w = img.shape
        self._have_bg = True
        self.node.status = "ok"
        self.node.log("info", f"background {w}x{h} received")
        if self.use_estimator:
            try:
                cals = load_calibration(self._cal_path)
                geom = camera_geometry(self.mount, self._cal_path, w, h)
                self.maps = [PseudoMap(c, geom) for c in cals]
                self.tracker.set_rest_pixels([m.pixel(0.0, 0.0) for m in self.maps])
            except CalibrationFileError as exc:
                self.node.log("warning", f"{exc}; predicting from the tracker's own fields")

    def on_command(self, cmd: ExperimentCommand) -> None:
        if self.gate.reset(cmd):       # a new trial: the balls are somewhere else
            self.tracker.reset()
            self.models = {}
            self.history.clear()

    def on_motion(self, est: MotionEstimate) -> None:
        if not self.gate.admits(est.t_ns):
            return
        for m in est.models:
            self.history.add(est.t_ns, m.ball, model_from_msg(m))

    def predict(self, ball: int, t_s: float) -> tuple[float, float] | None:
        """The estimator's model of ``ball`` at ``t_s``, as a pixel (None: no model)."""
        if self.maps is None:
            return None
        model = self.models.get(ball)
        if model is None or ball >= len(self.maps):
            return None
        x, y = position_at(model, t_s)
        cal = self.maps[ball].calibration
        return self.maps[ball].pixel(x - cal.rest_x_m, y - cal.rest_y_m)

    # -- one field ---------------------------------------------------------------------------
    def on_frame(self, frame: Frame) -> None:
        if frame.header.background:
            return                                  # taken before the experiment
        if not self._have_bg:
            self.node.extra_dropped += 1            # no background yet: cannot subtract
            return
        if not self.gate.admits(frame.header.exposure_ns):
            return                                  # the balls are being re-hung: no trial
        img = frame_pixels(frame)
        h = frame.header
        self.models = self.history.for_field(h.exposure_ns)   # the model of two fields ago
        t0 = time.perf_counter_ns()
        try:
            result = self.tracker.process(img, h.exposure_ns * 1e-9,
                                          self.predict if self.models else None)
        except FrameError as exc:
            raise ValueError(f"field {h.seq}: {exc}") from None
        except NoBackgroundError as exc:
            raise ValueError(str(exc)) from None
        compute_us = (time.perf_counter_ns() - t0) / 1e3
        now = time.monotonic_ns()
        self.obs_pub.put(observations_msg(result, h.seq, h.exposure_ns,
                                          self.mount.pixel_pitch_mm, compute_us, now),
                         h.exposure_ns)
        if self.annotate:
            self.ann_pub.put_bytes(annotations_bytes(result, h.exposure_ns), h.exposure_ns)
        missing = [b.index + 1 for b in result.balls if not b.found and b.mode != "out_of_view"]
        if missing:
            if self._not_found_since is None:
                self._not_found_since = time.monotonic()
            elif time.monotonic() - self._not_found_since > 2.0:
                self.node.status = f"searching: ball {', '.join(map(str, missing))} not found"
        else:
            self._not_found_since = None
            self.node.status = "ok"


def setup(node: Node, params: dict[str, Any]) -> TrackerProcess:
    return TrackerProcess(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup))
