"""The background image the tracker subtracts: the median of the first fields.

The paper's operator captures the background with the balls away; the grabber takes the
median of its first ``n_fields`` fields (the simulated stand hangs the balls only after
``balls_hung_after_s``), or a stored image instead. Here too: finding a stored one,
saving a captured one, and the message the background queryable answers with.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from swingstrike.grabber.sources import Report
from swingstrike.msgs import Frame, FrameHeader


class BackgroundCapture:
    """The median of the first ``n_fields`` fields (8-bit grey), or a stored ``image``."""

    def __init__(self, n_fields: int, image: np.ndarray | None = None) -> None:
        self.n_fields = max(1, int(n_fields))       # 0 counts as 1
        self.image = image
        self._fields: list[np.ndarray] = []

    @property
    def done(self) -> bool:
        """Whether the background is there (captured or stored)."""
        return self.image is not None

    def add(self, grey: np.ndarray) -> bool:
        """Take one field while capturing (a copy: the caller's buffer may be reused);
        True when it completed the background, False otherwise (and once done)."""
        if self.image is not None:
            return False
        self._fields.append(grey.copy())
        if len(self._fields) < self.n_fields:
            return False
        self.image = np.median(np.stack(self._fields), axis=0).astype(np.uint8)
        self._fields.clear()
        return True


def stored_background(stored: str | None, saved: Path, report: Report) -> np.ndarray | None:
    """The background given (``stored``, a PNG path) or saved by an earlier grabber of this
    run (``saved``), 8-bit grey; None when neither is there (capture it). A ``stored`` path
    that is missing is a FileNotFoundError, an unreadable image a ValueError."""
    for candidate in ([Path(stored)] if stored else []) + [saved]:
        if candidate.is_file():
            img = cv2.imread(str(candidate), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise ValueError(f"background image {candidate} is unreadable")
            report("info", f"background from {candidate}")
            return img
        if stored and candidate == Path(stored):
            raise FileNotFoundError(f"background image {stored} not found")
    return None


def save_background(path: Path, capture: BackgroundCapture, report: Report) -> None:
    """Save a just captured background beside the run's log (a restarted grabber serves
    it again); a failure to write is a warning, not an error: the run goes on."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), capture.image)
    except OSError as exc:
        report("warning", f"could not save the background: {exc}")
    report("info", f"background captured from {capture.n_fields} fields")


def background_msg(image: np.ndarray, camera: str, source: str) -> Frame:
    """The Frame the grabber's background queryable answers with (header without a time)."""
    return Frame(header=FrameHeader(camera=camera, width=image.shape[1], height=image.shape[0],
                                    background=True, source=source),
                 encoding="mono8", data=image.tobytes())
