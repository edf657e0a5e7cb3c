"""The background image the tracker subtracts: the median of the first fields.

The paper's operator captures the background with the balls away; the grabber takes the
median of its first ``n_fields`` fields (the simulated stand hangs the balls only after
``balls_hung_after_s``), or a stored image instead.
"""

from __future__ import annotations

import numpy as np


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
