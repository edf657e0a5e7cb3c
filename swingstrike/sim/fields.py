"""When the simulated stand's outputs fall due (fields, arm states, truth), and renders."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

RENDER_GUARD_MIN_S = 0.0005  # a render is put off when an output is due sooner than the
RENDER_MARGIN = 1.5          # 80th pct of recent renders x RENDER_MARGIN + RENDER_GUARD_MIN_S (s)
RENDER_HISTORY = 25          # renders that estimate how long the next one takes


@dataclass
class OutputSchedule:
    """The next instant each output of the world falls due (s, monotonic).

    Fields at the end of their exposure (the field exposed around ``next_field_s`` is
    complete half an exposure later), arm states and truth messages at their periods, all
    from the same first physics step: on the step grid, so one wake-up serves all that is
    due at once.
    """

    field_period_s: float
    exposure_s: float
    arm_period_s: float
    truth_period_s: float
    dt_s: float
    next_field_s: float = 0.0
    next_arm_s: float = 0.0
    next_truth_s: float = 0.0

    def start(self, now_s: float) -> None:
        """The world starts at ``now_s``: the first field at the next multiple of the field
        period, the first arm state and truth message one physics step later."""
        self.next_field_s = math.ceil(now_s / self.field_period_s) * self.field_period_s
        self.next_truth_s = now_s + self.dt_s
        self.next_arm_s = now_s + self.dt_s

    def field_end_s(self) -> float:
        """When the next field's exposure ends (s): it is complete then."""
        return self.next_field_s + 0.5 * self.exposure_s

    def next_instants_s(self, trial_start_s: float | None) -> list[float]:
        """The next instants something falls due (s): the next field's end of exposure, the
        next arm state, the next truth message and a pending trial's start (if any)."""
        due = [self.field_end_s(), self.next_arm_s, self.next_truth_s]
        if trial_start_s is not None:
            due.append(trial_start_s)
        return due

    def field_rendered(self) -> None:
        """The next field was rendered: the one after is next."""
        self.next_field_s += self.field_period_s

    def arm_state_due(self, t_s: float) -> bool:
        """True (and the next one scheduled) if an arm state is due at world time ``t_s``."""
        if t_s >= self.next_arm_s - 1e-9:
            self.next_arm_s += self.arm_period_s
            return True
        return False

    def truth_due(self, t_s: float) -> bool:
        """True (and the next one scheduled) if a truth message is due at world time ``t_s``."""
        if t_s >= self.next_truth_s - 1e-9:
            self.next_truth_s += self.truth_period_s
            return True
        return False


class RenderGuard:
    """How long a render may take, from the recent ones: a render takes a few
    milliseconds, and the world, ahead of the clock, can let another output go out first."""

    def __init__(self) -> None:
        self.render_s: deque[float] = deque(maxlen=RENDER_HISTORY)   # recent render times (s)

    def note(self, render_s: float) -> None:
        """A render took ``render_s`` (s)."""
        self.render_s.append(render_s)

    def guard_s(self) -> float:
        """How long a render may take (s): the 80th percentile of the recent ones, with a
        margin (one render the machine stalled must not make every later one look long)."""
        if not self.render_s:
            return RENDER_GUARD_MIN_S
        recent = sorted(self.render_s)
        return RENDER_MARGIN * recent[int(0.8 * (len(recent) - 1))] + RENDER_GUARD_MIN_S

    def should_wait(self, now_s: float, own_due_s: float, next_due_s: float | None) -> bool:
        """Put off the render of a field due at ``own_due_s``: another output falls due
        (``next_due_s``, None if none is queued) before the render would end, while the
        field's own is not yet that close."""
        guard = self.guard_s()
        return (next_due_s is not None and next_due_s - now_s < guard
                and own_due_s - now_s > guard)
