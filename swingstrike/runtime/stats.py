"""Rolling counters and percentiles for heartbeats."""

from __future__ import annotations

from collections import deque

import numpy as np


class Window:
    """The last ``n`` samples of a quantity, with percentiles."""

    def __init__(self, n: int = 2048) -> None:
        self._values: deque[float] = deque(maxlen=n)

    def add(self, value: float) -> None:
        self._values.append(value)

    def percentiles(self) -> tuple[float, float, float, float]:
        """(p50, p90, p99, max), zeros when empty."""
        if not self._values:
            return 0.0, 0.0, 0.0, 0.0
        a = np.sort(np.fromiter(self._values, dtype=float))
        # np.percentile's linear interpolation, on the array sorted once
        pos = (a.size - 1) * np.array([0.50, 0.90, 0.99])
        lo = np.floor(pos).astype(int)
        hi = np.minimum(lo + 1, a.size - 1)
        p50, p90, p99 = a[lo] + (pos - lo) * (a[hi] - a[lo])
        return float(p50), float(p90), float(p99), float(a[-1])

    def __len__(self) -> int:
        return len(self._values)
