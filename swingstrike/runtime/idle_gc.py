"""Garbage collection in a process's idle time, not in the middle of its work.

CPython's collector runs when allocations pass a threshold, wherever that happens: in the
middle of rendering a field or stepping the arm, which then comes out late (a young
collection costs ~0.5 ms on these machines, an older one several ms). A real-time loop
would rather collect while it waits. :class:`IdleCollector` takes over the collector's own
schedule (the same thresholds and generations, ``gc.get_threshold()``), and the loop runs
it only when nothing is due for at least ``IDLE_GC_MIN_S``. A loop that is never idle still
collects: past ``FORCE_FACTOR`` times the young threshold it collects at once.
"""

from __future__ import annotations

import gc

IDLE_GC_MIN_S = 0.003    # collect only when nothing is due for at least this long (s)
FORCE_FACTOR = 20        # ... or at once, past this many times the young threshold


class IdleCollector:
    """The collector's schedule, run by the loop: :meth:`take_over`, then
    :meth:`collect_if_due` from the loop (``idle_s``: how long until the next work)."""

    def __init__(self) -> None:
        self.thresholds = gc.get_threshold()
        self.collections = [0, 0, 0]     # per generation, since take_over
        self.active = False

    def take_over(self) -> None:
        """Turn the automatic collector off; this object now decides when to collect."""
        self.thresholds = gc.get_threshold()
        gc.disable()
        self.active = True

    def give_back(self) -> None:
        """Turn the automatic collector on again (on the way out)."""
        if self.active:
            gc.enable()
            self.active = False

    def collect_if_due(self, idle_s: float) -> int:
        """Collect the generation CPython would have by now, if the loop is idle for long
        enough (or the young generation is far past its threshold); the generation
        collected, or -1."""
        if not self.active:
            return -1
        t0, t1, t2 = self.thresholds
        c0, c1, c2 = gc.get_count()
        if t0 <= 0 or c0 < t0 or (idle_s < IDLE_GC_MIN_S and c0 < FORCE_FACTOR * t0):
            return -1
        gen = 0
        if c1 >= t1:
            gen = 2 if c2 >= t2 else 1
        gc.collect(gen)
        self.collections[gen] += 1
        return gen
