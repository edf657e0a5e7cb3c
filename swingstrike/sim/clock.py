"""The simulated world on the machine's clock: its step grid, merged steps, and its lag."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Protocol

from swingstrike.sim import WORLD_LATE_S, WORLD_VOID_S
from swingstrike.arm.racket import RacketState
from swingstrike.sim.world import World

LATE_STATUS_HOLD_S = 10.0   # the heartbeat status says "behind" this long after a late output
MAX_STEPS_PER_TICK = 200    # physics steps caught up in one call at most (then it jumps)
LOOKAHEAD_S = 0.015         # the world is computed this far ahead of the clock (s)
#: The longest a setpoint may wait in the stand's inbox before the loop applies it (setpoints
#: do not wake the loop; it wakes at least this often: the node's IDLE_WAKE_S). The world
#: computes ahead at most the command latency less this, so no setpoint comes too late for
#: what was computed.
SETPOINT_WAIT_S = 0.05
COARSE_STEPS = 5            # steps merged into one while no contact is possible (5 ms)
CONTACT_CHECK_AHEAD = 20    # steps one "no contact possible" check covers (arm at rest)


class LagHost(Protocol):
    """Where the world's lag shows: the process's heartbeat and log (a runtime Node)."""

    status: str

    def log(self, level: str, text: str) -> None: ...

    def note_latency(self, latency_us: float) -> None: ...


def on_step_grid(world_t_s: float, t_s: float, dt_s: float) -> float:
    """The first physics step time at or after ``t_s`` (s), for a world now at
    ``world_t_s`` stepping by ``dt_s``: when the world reaches it."""
    ahead = t_s - world_t_s
    if ahead <= 0.0:
        return world_t_s
    return world_t_s + dt_s * math.ceil(ahead / dt_s - 1e-9)


def steps_until(world_t_s: float, now_s: float, dt_s: float, due_s: Iterable[float]) -> int:
    """How many ``dt_s`` steps fit from ``world_t_s``: up to COARSE_STEPS, never past
    ``now_s`` nor past the next of the instants ``due_s`` (one step at least to reach one);
    0 or less when not even one step fits before ``now_s``."""
    t, dt = world_t_s, dt_s
    k = min(COARSE_STEPS, int((now_s - t) / dt + 1e-9))
    for d in due_s:
        if d > t:
            k = min(k, max(1, math.ceil((d - t) / dt - 1e-9)))
    return k


class StepBatcher:
    """Merges physics steps where no contact is possible (``World.contact_free_for``),
    remembering how far one check covers while the arm does not move."""

    def __init__(self, dt_s: float) -> None:
        self.dt_s = dt_s
        self._contact_free_until_s = -math.inf   # World.contact_free_for held until then
        self._checked_at_motion = -1             # the arm's motion count at that check

    def forget(self) -> None:
        """The world was reset (a new trial): the last check no longer holds."""
        self._contact_free_until_s = -math.inf

    def steps_to_take(self, world: World, now_s: float, due_s: Iterable[float],
                      racket: RacketState | None, motion_count: int) -> int:
        """How many ``dt_s`` steps the world may take at once: up to COARSE_STEPS while no
        contact is possible, never past ``now_s`` nor past the next instant something is
        due (``due_s``: a field's end of exposure, an arm state, a truth message, a
        trial's start), so every output still comes on its 1 ms grid. ``motion_count``:
        the arm driver's (unchanged, its racket did not move)."""
        t, dt = world.t_s, self.dt_s
        k = steps_until(t, now_s, dt, due_s)
        if k <= 1:
            return 1
        # One check covers CONTACT_CHECK_AHEAD steps while the arm is still (its racket then
        # does not move); a moving arm is checked at every merged step.
        moved = motion_count
        if t + k * dt <= self._contact_free_until_s + 1e-9 and moved == self._checked_at_motion:
            return k
        ahead = max(k, CONTACT_CHECK_AHEAD) * dt
        if not world.contact_free_for(ahead, racket):
            self._contact_free_until_s = -math.inf
            return 1
        self._contact_free_until_s, self._checked_at_motion = t + ahead, moved
        return k


class LagMonitor:
    """How late the world's outputs go out: the worst since the last truth message, the
    latency samples and the "behind real time" status and log lines."""

    def __init__(self, host: LagHost, clock_s: Callable[[], float]) -> None:
        self._host = host
        self._clock_s = clock_s
        self.since_truth_s = 0.0      # worst lag of an output since the last truth (s)
        self.late_outputs = 0
        self.late_until_s = 0.0       # the status says "behind" until then (0: it says "ok")
        self.last_late_log_s = -math.inf

    def note(self, due_s: float, hung_at_s: float) -> None:
        """One output went out now, ``due_s`` being when the world should have sent it;
        ``hung_at_s``: when the balls are hung (before, the stand is still starting)."""
        host = self._host
        lag_s = max(self._clock_s() - due_s, 0.0)
        self.since_truth_s = max(self.since_truth_s, lag_s)
        host.note_latency(lag_s * 1e6)
        if lag_s > WORLD_LATE_S:
            self.late_outputs += 1
            now = self._clock_s()
            self.late_until_s = now + LATE_STATUS_HOLD_S
            host.status = f"world behind real time ({lag_s * 1e3:.0f} ms)"
            if now - self.last_late_log_s >= 1.0:
                self.last_late_log_s = now
                if due_s < hung_at_s:   # the stand's processes are still starting
                    host.log("warning", f"the simulated world is {lag_s * 1e3:.1f} ms "
                                        "behind real time while the stand starts, before "
                                        "the balls are hung")
                else:
                    host.log("error", f"the simulated world is {lag_s * 1e3:.1f} ms "
                                      f"behind real time ({self.late_outputs} late outputs "
                                      f"so far): a trial with an output more than "
                                      f"{WORLD_VOID_S * 1e3:.0f} ms late is void; free a "
                                      "core or lower the field rate")

    def take_since_truth_s(self) -> float:
        """The worst lag since the last truth message (s), for this one; starts anew."""
        lag_s, self.since_truth_s = self.since_truth_s, 0.0
        return lag_s

    def clear_status_if_over(self) -> None:
        """Say "ok" again once LATE_STATUS_HOLD_S have passed without a late output."""
        if self.late_until_s and self._clock_s() > self.late_until_s:
            self.late_until_s = 0.0
            self._host.status = "ok"
