"""The supervisor's restart policy: whether a process that ended is started again, and when.

Restarts are a rate, as systemd's StartLimitBurst / StartLimitIntervalSec count them: a
process that ends and whose policy restarts it is restarted (after its backoff) if fewer
than ``max_restarts`` restarts of it were decided within the last ``restart_window_s``;
otherwise it has failed for good (:class:`RestartBudget`). A crash now and then over a long
run is therefore always restarted; a process that keeps crashing is not. The backoff doubles
from ``backoff_s`` up to ``backoff_max_s`` and starts afresh after a stable run
(:func:`next_backoff_s`).
"""

from __future__ import annotations

from collections import deque


def wants_restart(policy: str, failed: bool) -> bool:
    """Whether a launch file's ``restart`` policy restarts a process that ended (``failed``:
    with a status other than 0): "always", "on-failure" or "never"."""
    return policy == "always" or (policy == "on-failure" and failed)


def next_backoff_s(previous_s: float, ran_s: float, *, stable_after_s: float, first_s: float,
                   max_s: float) -> float:
    """The wait before the next start (s): ``first_s`` after a run longer than
    ``stable_after_s`` (or the first time), else the previous wait doubled, at most ``max_s``."""
    if ran_s > stable_after_s:
        previous_s = 0.0  # it ran stably: start the backoff afresh
    return first_s if previous_s == 0.0 else min(previous_s * 2, max_s)


class RestartBudget:
    """At most ``max_restarts`` restarts within any ``window_s`` seconds (a sliding window).

    ``take(now_s)`` is the restart decision: True (and the restart counted at ``now_s``)
    while fewer than ``max_restarts`` restarts were taken in (now_s - window_s, now_s];
    False once that many were, until the oldest of them leaves the window. Times are the
    caller's clock in seconds (the supervisor's: time.monotonic), so a test drives it with
    any numbers.
    """

    def __init__(self, max_restarts: int, window_s: float) -> None:
        if max_restarts < 0 or not window_s > 0.0:
            raise ValueError(f"need max_restarts >= 0 and window_s > 0, got {max_restarts}, "
                             f"{window_s}")
        self.max_restarts = max_restarts
        self.window_s = window_s
        self._taken_s: deque[float] = deque()

    def in_window(self, now_s: float) -> int:
        """How many restarts were taken in the window ending at ``now_s``."""
        while self._taken_s and self._taken_s[0] <= now_s - self.window_s:
            self._taken_s.popleft()
        return len(self._taken_s)

    def take(self, now_s: float) -> bool:
        """Whether to restart now; a True counts the restart."""
        if self.in_window(now_s) >= self.max_restarts:
            return False
        self._taken_s.append(now_s)
        return True
