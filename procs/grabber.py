"""Grabber reader: owns the camera source, stamps each field at exposure, publishes it.

The source is a plug-in (swingstrike.grabber.sources: the simulated stand's camera cable,
an OpenCV device, video file or image folder; swingstrike.grabber.log_source: the fields
of a recorded log), chosen by ``source``. Fields go out on
ss/camera/NAME/frames as swingstrike.Frame through zenoh shared memory, with a sequence
number (+1 per field read, so gaps are drops) and the count of fields it dropped. The
first ``background_frames`` fields (taken before the experiment, with the balls away) make
the background image (swingstrike.grabber.background), served on the queryable
ss/camera/NAME/background and saved beside the run's log so a restarted grabber serves the
same one; a stored ``background_image`` can be given instead. The source is opened by
swingstrike.grabber.choose, each field checked and stamped by
swingstrike.grabber.fields.FieldStamper.

Cost: a field is 94.5 KB (350 x 270). The published Frame is serialised as its header and
encoding followed by the pixel bytes (``swingstrike.wire.frame_payload``: the same bytes
SerializeToString gives), so the pixels are copied once, into the payload.

params: camera ("cam0"), source ("sim" | "opencv" | "log"), width, height (0 = take the
first field's size), background_frames (8), background_image (path); for opencv: device,
rate_hz, exposure_s, loop, retry_s, max_retries; for log: log (path), log_speed, loop;
declared with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from swingstrike.grabber.background import BackgroundCapture, background_msg, stored_background
from swingstrike.grabber.choose import SOURCES, open_source, opencv_default
from swingstrike.grabber.fields import FieldStamper, RejectedField
from swingstrike.grabber.sources import SourceError
from swingstrike.msgs import Frame
from swingstrike.runtime import topics
from swingstrike.runtime.bus import encoding_of
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main

PARAMS = ParamSpec(
    "grabber",
    Param("camera", str, "cam0", "camera name (topics ss/camera/NAME/...)"),
    Param("source", str, "sim", "the simulated stand's camera cable, an OpenCV device, "
          "video file or image folder, or the fields of a recorded log", choices=SOURCES),
    Param("width", int, 0, "expected field width (0: the first field's), px", ge=0, le=16384),
    Param("height", int, 0, "expected field height (0: the first field's), px", ge=0, le=16384),
    Param("background_frames", int, 8, "fields whose median is the background (0 counts "
          "as 1)", ge=0, le=1000),
    Param("background_image", str, None, "a stored background PNG instead (unset: capture it)"),
    # source = "opencv" (swingstrike.grabber.sources.OpenCVSourceConfig)
    Param("device", (str, int), opencv_default("device"), "opencv: a device index or path, a "
          "video file or an image folder"),
    Param("rate_hz", float, opencv_default("rate_hz"), "opencv: pace frames at this rate (0: "
          "the device's timing or the file's fps), Hz", ge=0.0, le=10000.0),
    Param("exposure_s", float, opencv_default("exposure_s"), "opencv: exposure time, "
          "subtracted to stamp its middle, s", ge=0.0, le=1.0),
    Param("loop", bool, opencv_default("loop"), "opencv, log: play a file, folder or log "
          "from its start when it ends"),
    Param("retry_s", float, opencv_default("retry_s"), "opencv: reopen a lost device after "
          "this long, s", gt=0.0, le=3600.0),
    Param("max_retries", int, opencv_default("max_retries"), "opencv: reopen attempts (-1: "
          "forever)", ge=-1, le=1_000_000),
    # source = "log" (swingstrike.grabber.log_source.LogSourceConfig; loop is shared)
    Param("log", str, None, "log: the MCAP log (or any of its segments) whose camera fields "
          "to play"),
    Param("log_speed", float, 1.0, "log: play this many times faster than recorded",
          gt=0.0, le=100.0),
)


class Grabber:
    """Publishes the fields its source delivers; serves the background."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        self.camera = params["camera"]
        self.source_name = params["source"]
        self._lock = threading.Lock()
        bg_path = Path(node.run_dir) / f"{node.run_id}-background-{self.camera}.png"
        self.background = BackgroundCapture(
            params["background_frames"],
            stored_background(params["background_image"], bg_path, node.log))
        self.fields = FieldStamper(self.camera, self.source_name, params["width"],
                                   params["height"], self.background, bg_path,
                                   lambda: node.dropped, node.log)
        self.pub = node.publisher(topics.FRAMES.format(camera=self.camera), Frame, shm=True,
                                  priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)
        self._queryable = node.session.declare_queryable(
            topics.BACKGROUND.format(camera=self.camera), self._on_background_query)
        self.source = open_source(params, self.deliver, node.subscribe, self._count_drops,
                                  node.log)
        self.source.start()
        node.every(0.5, self._update_status)

    def _count_drops(self, n: int) -> None:
        self.node.extra_dropped += n

    def _update_status(self) -> None:
        self.node.status = self.fields.status(self.source.status, self.node.status)

    def deliver(self, image: np.ndarray, exposure_ns: int) -> None:
        """Validate one field from the source and publish it (any thread)."""
        t0 = time.monotonic_ns()
        with self._lock:
            try:
                payload = self.fields.payload(image, exposure_ns)
            except RejectedField as exc:
                self.node.status = f"bad frames: {exc}"
                self.node.reject(f"camera {self.camera}", str(exc))
                return
            self.pub.put_bytes(payload, exposure_ns)
            self.node.note_processing(time.monotonic_ns() - t0, exposure_ns)

    def _on_background_query(self, query: zenoh.Query) -> None:
        bg = self.background.image
        if bg is None:
            query.reply_err("background not captured yet")
            return
        msg = background_msg(bg, self.camera, self.source_name)
        query.reply(query.key_expr, msg.SerializeToString(), encoding=encoding_of(Frame))

    def close(self) -> None:
        self.source.close()
        self._queryable.undeclare()


def setup(node: Node, params: dict[str, Any]) -> Grabber:
    try:
        return Grabber(node, params)
    except SourceError as exc:
        raise ValueError(str(exc)) from None


if __name__ == "__main__":
    sys.exit(process_main(setup))
