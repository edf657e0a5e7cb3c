"""Camera sources: one small interface (``CameraSource``), a plug-in per kind of camera.

A source delivers fields (uint8 images: grey, BGR or BGRA) with their exposure time
(monotonic ns) to the ``deliver`` callback it was given, from whatever thread it reads
them on. The grabber process owns exactly one, chosen in launch.toml (``params.source``):

- ``"sim"``: ``SimCableSource``, the simulated stand's camera cable (ss/sim/camera/NAME);
- ``"opencv"``: ``OpenCVSource``, a device, a video file or a folder of images.

The grabber validates, stamps and publishes what a source delivers; the tracker downstream
is the same whatever the source.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import cv2
import numpy as np

from swingstrike.msgs import Frame
from swingstrike.runtime.topics import FIELDS_KEPT

Deliver = Callable[[np.ndarray, int], None]
Report = Callable[[str, str], None]   # (level, text)


@runtime_checkable
class CameraSource(Protocol):
    """What the grabber reads fields from.

    ``start()`` begins delivering (fields go to the ``deliver`` callback the source was made
    with, each with its exposure time in monotonic ns); ``close()`` stops it; ``status`` is
    "starting", "ok", or what is wrong, in words, for the status table.
    """

    status: str

    def start(self) -> None: ...

    def close(self) -> None: ...


class SourceError(RuntimeError):
    """A source that cannot deliver (device missing, file unreadable); says which and why."""


def to_mono8(image: np.ndarray) -> np.ndarray:
    """Convert a BGR/BGRA/grey uint8 image to grey; raises ValueError for anything else."""
    if not isinstance(image, np.ndarray) or image.size == 0:
        raise ValueError("empty frame")
    if image.dtype != np.uint8:
        raise ValueError(f"frame dtype {image.dtype}, expected uint8")
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    if image.ndim == 3 and image.shape[2] == 1:
        return image[:, :, 0]
    raise ValueError(f"frame shape {image.shape} is not an image")


class SimCableSource:
    """``source = "sim"``: the fields the simulated stand renders, on its camera cable.

    ``subscribe(key, cls, handler, keep=...)`` is the grabber node's subscription (the
    newest field only: a late grabber skips to it); ``count_drops(n)`` is told of the
    fields the cable's sequence numbers say were skipped. A field that is not a mono8
    image of its stated size is a ValueError (the node counts it as rejected).
    """

    def __init__(self, key: str, deliver: Deliver, subscribe: Callable[..., Any],
                 count_drops: Callable[[int], None]) -> None:
        self.key = key
        self.status = "starting"
        self._deliver = deliver
        self._subscribe = subscribe
        self._count_drops = count_drops
        self._seq: int | None = None

    def start(self) -> None:
        self._subscribe(self.key, Frame, self.on_field, keep="latest", depth=FIELDS_KEPT)

    def close(self) -> None:
        pass

    def on_field(self, frame: Frame) -> None:
        h = frame.header
        if self._seq is not None and h.seq > self._seq + 1:
            self._count_drops(h.seq - self._seq - 1)
        self._seq = h.seq
        if frame.encoding != "mono8" or len(frame.data) != h.width * h.height or h.width == 0:
            raise ValueError(f"sim camera field {h.seq}: {len(frame.data)} bytes for "
                             f"{h.width}x{h.height} {frame.encoding!r}")
        self.status = "ok"
        self._deliver(np.frombuffer(frame.data, dtype=np.uint8).reshape(h.height, h.width),
                      h.exposure_ns)


@dataclass(frozen=True)
class OpenCVSourceConfig:
    """``source = "opencv"``: a device index, a video file or a folder of images.

    ``rate_hz`` 0 uses the device's own timing (or the file's fps); otherwise frames are
    paced at that rate. ``exposure_s`` is subtracted from the read time to stamp the middle
    of the exposure for live devices. ``loop`` replays a file or folder from its start when
    it ends. ``retry_s`` / ``max_retries`` reopen a device that disconnects (-1 = forever).
    """

    device: str = "0"
    rate_hz: float = 0.0
    exposure_s: float = 0.004
    loop: bool = False
    retry_s: float = 1.0
    max_retries: int = -1


class ThreadedSource:
    """A source that reads on a thread of its own: ``_run`` (the subclass's) until ``_stop``
    is set; ``close`` sets it and waits up to 2 s for the thread."""

    THREAD_NAME = "source"

    def __init__(self, deliver: Deliver, report: Report) -> None:
        self._deliver = deliver
        self._report = report
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.status = "starting"

    def _run(self) -> None:
        raise NotImplementedError

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name=self.THREAD_NAME, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)


class OpenCVSource(ThreadedSource):
    """Reads frames with cv2.VideoCapture (device or file) or from an image folder."""

    IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm")
    THREAD_NAME = "opencv-source"

    def __init__(self, config: OpenCVSourceConfig, deliver: Deliver, report: Report) -> None:
        super().__init__(deliver, report)
        self.config = config
        self.kind, self._target = self._classify(config.device)

    @classmethod
    def _classify(cls, device: str) -> tuple[str, object]:
        if device.isdigit():
            return "device", int(device)
        path = Path(device)
        if path.is_dir():
            files = sorted(p for p in path.iterdir() if p.suffix.lower() in cls.IMAGE_SUFFIXES)
            if not files:
                raise SourceError(f"image folder {path} holds no images "
                                  f"({', '.join(cls.IMAGE_SUFFIXES)})")
            return "folder", files
        if path.is_file():
            return "file", str(path)
        if device.startswith("/dev/"):
            return "device", device
        raise SourceError(f"opencv source: {device!r} is neither a device index, a device, "
                          "a video file nor an image folder")

    def _pace(self, next_t: float) -> float:
        if self.config.rate_hz > 0:
            while (d := next_t - time.monotonic()) > 0 and not self._stop.is_set():
                time.sleep(min(d, 0.05))
            return next_t + 1.0 / self.config.rate_hz
        return next_t

    def _run(self) -> None:
        try:
            if self.kind == "folder":
                self._run_folder()
            else:
                self._run_capture()
        except Exception as exc:  # noqa: BLE001 - reported, never a crash of the grabber
            self.status = f"source failed: {exc}"
            self._report("error", self.status)

    def _run_folder(self) -> None:
        files: list[Path] = self._target  # type: ignore[assignment]
        next_t = time.monotonic()
        while not self._stop.is_set():
            for f in files:
                if self._stop.is_set():
                    return
                next_t = self._pace(next_t)
                img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
                if img is None:
                    self._report("warning", f"unreadable image {f.name}; skipped")
                    continue
                self.status = "ok"
                self._deliver(img, time.monotonic_ns())
            if not self.config.loop:
                self.status = f"image folder ended after {len(files)} images"
                self._report("warning", self.status)
                return

    def _open(self) -> cv2.VideoCapture | None:
        cap = cv2.VideoCapture(self._target)  # type: ignore[arg-type]
        if not cap.isOpened():
            cap.release()
            return None
        return cap

    def _run_capture(self) -> None:
        retries = 0
        cap = self._open()
        if cap is None and self.kind == "file":
            raise SourceError(f"cannot open video file {self._target}")
        fps = cap.get(cv2.CAP_PROP_FPS) if cap is not None else 0.0
        period = (1.0 / self.config.rate_hz if self.config.rate_hz > 0
                  else (1.0 / fps if self.kind == "file" and fps > 0 else 0.0))
        next_t = time.monotonic()
        while not self._stop.is_set():
            if cap is None:
                if 0 <= self.config.max_retries <= retries:
                    self.status = f"device {self._target} lost; gave up after {retries} retries"
                    self._report("error", self.status)
                    return
                retries += 1
                self.status = f"device {self._target} unavailable; retry {retries} in {self.config.retry_s:g} s"
                self._report("warning", self.status)
                self._stop.wait(self.config.retry_s)
                cap = self._open()
                continue
            if period > 0:
                while (d := next_t - time.monotonic()) > 0 and not self._stop.is_set():
                    time.sleep(min(d, 0.05))
                next_t += period
            ok, img = cap.read()
            t_ns = time.monotonic_ns() - int(self.config.exposure_s * 0.5e9)
            if not ok or img is None:
                if self.kind == "file":
                    if self.config.loop:
                        cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                        continue
                    self.status = "video ended"
                    self._report("warning", f"video {self._target} ended")
                    cap.release()
                    return
                self._report("warning", f"device {self._target} stopped delivering frames")
                cap.release()
                cap = None
                continue
            retries = 0
            self.status = "ok"
            self._deliver(img, t_ns)
        if cap is not None:
            cap.release()
