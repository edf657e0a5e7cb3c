"""Grabber reader: owns the camera source, stamps each field at exposure, publishes it.

The source is a plug-in (swingstrike.grabber.sources: the simulated stand's camera cable,
an OpenCV device, video file or image folder; swingstrike.grabber.log_source: the fields
of a recorded log), chosen by ``source``. Fields go out on
ss/camera/NAME/frames as swingstrike.Frame through zenoh shared memory, with a sequence
number (+1 per field read, so gaps are drops) and the count of fields it dropped. The
first ``background_frames`` fields (taken before the experiment, with the balls away) make
the background image (swingstrike.grabber.background), served on the queryable
ss/camera/NAME/background and saved beside the run's log so a restarted grabber serves the
same one; a stored ``background_image`` can be given instead.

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

import cv2
import numpy as np
import zenoh

from swingstrike.grabber.background import BackgroundCapture
from swingstrike.grabber.sources import (CameraSource, OpenCVSource, OpenCVSourceConfig,
                                         SimCableSource, SourceError, to_mono8)
from swingstrike.msgs import Frame, FrameHeader
from swingstrike.runtime import topics
from swingstrike.runtime.bus import encoding_of
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec, field_default
from swingstrike.runtime.process import process_main
from swingstrike.wire import frame_payload

SOURCES = ("sim", "opencv", "log")


def _opencv_default(name: str) -> object:
    return field_default(OpenCVSourceConfig, name)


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
    Param("device", (str, int), _opencv_default("device"), "opencv: a device index or path, a "
          "video file or an image folder"),
    Param("rate_hz", float, _opencv_default("rate_hz"), "opencv: pace frames at this rate (0: "
          "the device's timing or the file's fps), Hz", ge=0.0, le=10000.0),
    Param("exposure_s", float, _opencv_default("exposure_s"), "opencv: exposure time, "
          "subtracted to stamp its middle, s", ge=0.0, le=1.0),
    Param("loop", bool, _opencv_default("loop"), "opencv, log: play a file, folder or log "
          "from its start when it ends"),
    Param("retry_s", float, _opencv_default("retry_s"), "opencv: reopen a lost device after "
          "this long, s", gt=0.0, le=3600.0),
    Param("max_retries", int, _opencv_default("max_retries"), "opencv: reopen attempts (-1: "
          "forever)", ge=-1, le=1_000_000),
    # source = "log" (swingstrike.grabber.log_source.LogSourceConfig; loop is shared)
    Param("log", str, None, "log: the MCAP log (or any of its segments) whose camera fields "
          "to play"),
    Param("log_speed", float, 1.0, "log: play this many times faster than recorded",
          gt=0.0, le=100.0),
)


def _stored_background(node: Node, stored: str | None, saved: Path) -> np.ndarray | None:
    """The background given (``stored``) or saved by an earlier grabber of this run."""
    for candidate in ([Path(stored)] if stored else []) + [saved]:
        if candidate.is_file():
            img = cv2.imread(str(candidate), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise ValueError(f"background image {candidate} is unreadable")
            node.log("info", f"background from {candidate}")
            return img
        if stored and candidate == Path(stored):
            raise FileNotFoundError(f"background image {stored} not found")
    return None


def open_source(node: Node, params: dict[str, Any], deliver: Any) -> CameraSource:
    """The source ``params["source"]`` names, delivering to ``deliver``."""
    if params["source"] == "sim":
        def count_drops(n: int) -> None:
            node.extra_dropped += n

        return SimCableSource(topics.SIM_CAMERA.format(camera=params["camera"]), deliver,
                              node.subscribe, count_drops)
    if params["source"] == "log":
        from swingstrike.grabber.log_source import LogSource, LogSourceConfig

        if not params["log"]:
            raise SourceError("source = \"log\" needs grabber.log, the log to play")
        return LogSource(LogSourceConfig(log=params["log"], camera=params["camera"],
                                         speed=params["log_speed"], loop=params["loop"]),
                         deliver, node.log)
    cfg = OpenCVSourceConfig(**{k: (str(v) if k == "device" else v) for k, v in params.items()
                                if k in OpenCVSourceConfig.__dataclass_fields__})
    return OpenCVSource(cfg, deliver, node.log)


class Grabber:
    """Validates, stamps and publishes fields; builds and serves the background."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        self.camera = params["camera"]
        self.source_name = params["source"]
        self.width = params["width"]
        self.height = params["height"]
        self.seq = 0
        self.rejected_frames = 0
        self._lock = threading.Lock()
        self._bg_path = Path(node.run_dir) / f"{node.run_id}-background-{self.camera}.png"
        self.background = BackgroundCapture(
            params["background_frames"],
            _stored_background(node, params["background_image"], self._bg_path))
        self.pub = node.publisher(topics.FRAMES.format(camera=self.camera), Frame, shm=True,
                                  priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)
        self._queryable = node.session.declare_queryable(
            topics.BACKGROUND.format(camera=self.camera), self._on_background_query)
        self.source = open_source(node, params, self.deliver)
        self.source.start()
        node.every(0.5, self._update_status)

    def _update_status(self) -> None:
        if self.source.status not in ("ok", "starting"):
            self.node.status = self.source.status
        elif self.rejected_frames and self.node.status.startswith("bad frames"):
            pass
        else:
            self.node.status = "ok" if self.background.done else "capturing background"

    @staticmethod
    def _pixels(grey: np.ndarray) -> memoryview | bytes:
        """The field's bytes, row-major: a view when the array already is (no copy)."""
        return memoryview(grey).cast("B") if grey.flags.c_contiguous else grey.tobytes()

    def deliver(self, image: np.ndarray, exposure_ns: int) -> None:
        """Validate one field from the source and publish it (any thread)."""
        t0 = time.monotonic_ns()
        with self._lock:
            try:
                grey = to_mono8(image)
                if self.width == 0:
                    self.height, self.width = grey.shape
                    self.node.log("info", f"field size {self.width}x{self.height}")
                if grey.shape != (self.height, self.width):
                    raise ValueError(f"field of {grey.shape[1]}x{grey.shape[0]}, expected "
                                     f"{self.width}x{self.height}")
            except ValueError as exc:
                self.rejected_frames += 1
                self.node.status = f"bad frames: {exc}"
                self.node.reject(f"camera {self.camera}", str(exc))
                return
            is_bg = not self.background.done
            if is_bg and self.background.add(grey):
                self._save_background()
            header = FrameHeader(seq=self.seq, exposure_ns=exposure_ns,
                                 published_ns=time.monotonic_ns(), camera=self.camera,
                                 source=self.source_name, width=self.width, height=self.height,
                                 dropped=self.node.dropped, background=is_bg)
            self.seq += 1
            self.pub.put_bytes(frame_payload(header, "mono8", self._pixels(grey)), exposure_ns)
            self.node.note_processing(time.monotonic_ns() - t0, exposure_ns)

    def _save_background(self) -> None:
        try:
            self._bg_path.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(self._bg_path), self.background.image)
        except OSError as exc:
            self.node.log("warning", f"could not save the background: {exc}")
        self.node.log("info", f"background captured from {self.background.n_fields} fields")

    def _on_background_query(self, query: zenoh.Query) -> None:
        bg = self.background.image
        if bg is None:
            query.reply_err("background not captured yet")
            return
        msg = Frame(header=FrameHeader(camera=self.camera, width=bg.shape[1], height=bg.shape[0],
                                       background=True, source=self.source_name),
                    encoding="mono8", data=bg.tobytes())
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
