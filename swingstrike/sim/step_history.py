"""The world's recent physics steps, interpolated at a field's exposure samples."""

from __future__ import annotations

import bisect
from collections import deque
from collections.abc import Sequence

import numpy as np

HISTORY_STEPS = 128         # recent physics steps kept for the camera's exposure samples


class StepHistory:
    """The times (s) of the recent physics steps and both balls' centres then, as 6 floats
    (m): ball 1's x, y, z then ball 2's. Steps are remembered in time order."""

    def __init__(self, maxlen: int = HISTORY_STEPS) -> None:
        self.times_s: deque[float] = deque(maxlen=maxlen)
        self.centres_m: deque[tuple[float, ...]] = deque(maxlen=maxlen)

    def clear(self) -> None:
        """Forget every step (a new trial: the balls jumped)."""
        self.times_s.clear()
        self.centres_m.clear()

    def remember(self, t_s: float, centres_m: tuple[float, ...]) -> None:
        """The step at ``t_s``: both balls' centres as 6 floats (m)."""
        self.times_s.append(t_s)
        self.centres_m.append(centres_m)

    def ball_centres_over(self, times_s: Sequence[float]) -> np.ndarray:
        """Ball centres (n, 2, 3) m at each of ``times_s`` (a field's exposure samples),
        linearly interpolated between the recent physics steps that bracket each (1 ms
        apart near contacts, up to ``clock.COARSE_STEPS`` ms in free swing: the chord of a 1 m/s
        swing over 5 ms is 1.4 um off the arc); in plain floats until the one array."""
        return np.reshape(np.array([self.interpolated(float(t)) for t in times_s]),
                          (len(times_s), 2, 3))

    def interpolated(self, t_s: float) -> tuple[float, ...] | list[float]:
        """Both balls' centres at ``t_s`` as 6 floats (m): see :meth:`ball_centres_over`;
        before the first step the first, after the last the last."""
        times, pos = self.times_s, self.centres_m
        k = bisect.bisect_right(times, t_s)
        if k == 0:
            return pos[0]
        if k == len(times):
            return pos[-1]
        ta, tb = times[k - 1], times[k]
        w = min(max((t_s - ta) / (tb - ta), 0.0), 1.0) if tb > ta else 0.0
        return [a + w * (b - a) for a, b in zip(pos[k - 1], pos[k])]
