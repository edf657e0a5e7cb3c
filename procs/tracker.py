"""Tracker: the paper's section 2 vision loop, one field at a time, newest field first.

It takes the background from the grabber's queryable, evaluates the estimator's latest
published motion model of each ball at the field's exposure time to centre its predicted
windows (no round trip), and publishes each ball's centre on ss/tracker/observations and
what it read on ss/camera/NAME/annotations (foxglove.ImageAnnotations) on the field's
timestamp. Until models arrive it predicts from its own last fields. The work is
swingstrike.vision.session.TrackerSession's; this process wires it to the bus.

params: camera ("cam0"), calibration (path; default the user's own, else the packaged one),
use_estimator (true), annotations (true), tracker (table of TrackerConfig overrides),
frames ("latest": a late tracker skips to the newest field and counts the drops, as the live
loop must; "all": every field in order, for deterministic reprocessing of a log),
stand (path; default the packaged one: its camera mount gives the pixel pitch); declared
with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import sys
import time
from typing import Any

import zenoh
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

from swingstrike.msgs import BallObservations, ExperimentCommand, Frame, MotionEstimate
from swingstrike.resources import default_calibration
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec, dataclass_table
from swingstrike.runtime.process import process_main
from swingstrike.runtime.trial import TrialGate
from swingstrike.stand import load_stand
from swingstrike.vision.config import TrackerConfig
from swingstrike.vision.kernels import warm_up as warm_up_kernels
from swingstrike.vision.session import TrackerSession
from swingstrike.wire import annotations_bytes, frame_pixels, observations_msg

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
    Param("frames", str, "latest", "\"latest\": the two newest fields waiting, older ones "
          "dropped (live); \"all\": every field in order (deterministic reprocessing)",
          choices=("latest", "all")),
    Param("stand", str, None, "stand TOML, for its camera mount (unset: the packaged one)"),
)


class TrackerProcess:
    """Wires swingstrike.vision.session.TrackerSession to frames, models and the bus."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        self.camera = params["camera"]
        self.mount = load_stand(params["stand"]).camera
        self.session = TrackerSession(TrackerConfig(**params["tracker"]), self.mount,
                                      params["calibration"] or default_calibration(),
                                      params["use_estimator"], node.log)
        self.annotate = params["annotations"]
        self.obs_pub = node.publisher(topics.OBSERVATIONS, BallObservations,
                                      priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)
        self.ann_pub = node.publisher(topics.ANNOTATIONS.format(camera=self.camera),
                                      ImageAnnotations)
        self.gate = TrialGate()
        self._bg_key = topics.BACKGROUND.format(camera=self.camera)
        # commands first: the main loop drains the inboxes in this order, so a reset that
        # has arrived applies before a field that arrived with it
        node.subscribe(topics.COMMAND, ExperimentCommand, self.on_command)
        node.subscribe(topics.FRAMES.format(camera=self.camera), Frame, self.on_frame,
                       keep=params["frames"], depth=topics.FIELDS_KEPT,
                       time_of=lambda f: f.header.exposure_ns)
        if params["use_estimator"]:
            node.subscribe(topics.MOTION, MotionEstimate, self.on_motion, keep="latest")
        node.every(BACKGROUND_QUERY_PERIOD_S, self._query_background)
        warm_up_kernels()        # load the compiled windows now, not at the first field
        node.status = "waiting for the background"

    # -- inputs ------------------------------------------------------------------------------
    def _query_background(self) -> None:
        if self.session.has_background:
            return
        self.session.query_background(self.node.session, self._bg_key)
        if self.session.has_background:
            self.node.status = "ok"

    def on_command(self, cmd: ExperimentCommand) -> None:
        if self.gate.reset(cmd):       # a new trial: the balls are somewhere else
            self.session.new_trial()

    def on_motion(self, est: MotionEstimate) -> None:
        if self.gate.admits(est.t_ns):
            self.session.add_estimate(est)

    # -- one field ---------------------------------------------------------------------------
    def on_frame(self, frame: Frame) -> None:
        if frame.header.background:
            return                                  # taken before the experiment
        if not self.session.has_background:
            self.node.extra_dropped += 1            # no background yet: cannot subtract
            return
        if not self.gate.admits(frame.header.exposure_ns):
            return                                  # the balls are being re-hung: no trial
        img = frame_pixels(frame)
        h = frame.header
        result = self.session.process(img, h.exposure_ns, h.seq)
        now = time.monotonic_ns()
        self.obs_pub.put(observations_msg(result, h.seq, h.exposure_ns,
                                          self.mount.pixel_pitch_mm, self.session.compute_us,
                                          now), h.exposure_ns)
        if self.annotate:
            self.ann_pub.put_bytes(annotations_bytes(result, h.exposure_ns), h.exposure_ns)
        status = self.session.status_after(result)
        if status is not None:
            self.node.status = status


def setup(node: Node, params: dict[str, Any]) -> TrackerProcess:
    return TrackerProcess(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup))
