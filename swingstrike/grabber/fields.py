"""The grabber's field bookkeeping: check each field, feed the background, stamp and number it.

A source delivers fields of any thread; ``FieldStamper`` (called under the grabber's lock)
converts each to grey, learns the field size from the first one when none was given, feeds
the background capture while it runs (saving the background once captured) and makes the
Frame payload: sequence number +1 per field published (so gaps are drops), the node's drop
count, the time it was published. A field it refuses is counted and raised as
``RejectedField``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from swingstrike.grabber.background import BackgroundCapture, save_background
from swingstrike.grabber.sources import Report, to_mono8
from swingstrike.msgs import FrameHeader
from swingstrike.wire import frame_payload


class RejectedField(ValueError):
    """A field the grabber does not publish (not an 8-bit image, not the field size): why."""


def pixels(grey: np.ndarray) -> memoryview | bytes:
    """The field's bytes, row-major: a view when the array already is (no copy)."""
    return memoryview(grey).cast("B") if grey.flags.c_contiguous else grey.tobytes()


class FieldStamper:
    """Makes each field's Frame payload (see module docstring); not thread-safe by itself.

    ``width_px`` x ``height_px`` is the expected field size (0 x 0: the first field's);
    ``dropped()`` is the node's drop count, read as each header is made; ``report(level,
    text)`` logs.
    """

    def __init__(self, camera: str, source: str, width_px: int, height_px: int,
                 background: BackgroundCapture, background_path: Path,
                 dropped: Callable[[], int], report: Report) -> None:
        self.camera = camera
        self.source = source
        self.width_px = width_px
        self.height_px = height_px
        self.background = background
        self.background_path = background_path
        self.seq = 0                    # of the next field published
        self.rejected_frames = 0
        self._dropped = dropped
        self._report = report

    def payload(self, image: np.ndarray, exposure_ns: int) -> bytes:
        """The serialised swingstrike.Frame of one field exposed at ``exposure_ns``
        (monotonic ns); RejectedField (counted in ``rejected_frames``) for a field that is not
        a grey, BGR or BGRA uint8 image of the field size."""
        try:
            grey = to_mono8(image)
            if self.width_px == 0:
                self.height_px, self.width_px = grey.shape
                self._report("info", f"field size {self.width_px}x{self.height_px}")
            if grey.shape != (self.height_px, self.width_px):
                raise ValueError(f"field of {grey.shape[1]}x{grey.shape[0]}, expected "
                                 f"{self.width_px}x{self.height_px}")
        except ValueError as exc:
            self.rejected_frames += 1
            raise RejectedField(str(exc)) from None
        is_bg = not self.background.done
        if is_bg and self.background.add(grey):
            save_background(self.background_path, self.background, self._report)
        header = FrameHeader(seq=self.seq, exposure_ns=exposure_ns,
                             published_ns=time.monotonic_ns(), camera=self.camera,
                             source=self.source, width=self.width_px, height=self.height_px,
                             dropped=self._dropped(), background=is_bg)
        self.seq += 1
        return frame_payload(header, "mono8", pixels(grey))

    def status(self, source_status: str, current: str) -> str:
        """The grabber's status given its source's and the ``current`` one: what is wrong
        with the source; else a "bad frames" status stays once fields were refused; else
        "ok" once the background is there, "capturing background" until then."""
        if source_status not in ("ok", "starting"):
            return source_status
        if self.rejected_frames and current.startswith("bad frames"):
            return current
        return "ok" if self.background.done else "capturing background"
