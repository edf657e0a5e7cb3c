"""The simulated stand in real time: the world stepped ahead of the clock, outputs on time."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol

import numpy as np

from swingstrike.arm.driver import ArmDriver
from swingstrike.msgs import ArmSetpoint, ExperimentCommand
from swingstrike.msgs.planning_pb2 import Operation
from swingstrike.sim.camera import Camera
from swingstrike.sim.clock import (MAX_STEPS_PER_TICK, SETPOINT_WAIT_S, LagMonitor, StepBatcher,
                                   on_step_grid)
from swingstrike.sim.config import StandConfig
from swingstrike.sim.events import ImpactEvent
from swingstrike.sim.fields import OutputSchedule, RenderGuard
from swingstrike.arm.racket import RacketState
from swingstrike.sim.stand_messages import arm_state_message, field_message, truth_message
from swingstrike.sim.step_history import StepHistory
from swingstrike.sim.trial import TrialParams, draw_trial
from swingstrike.sim.world import World
from swingstrike.wire import OPERATION_NAMES, trial_start_ns

# what the stand hangs for each operation: the paper's three, and "free" (no operation)
OPERATIONS = {**OPERATION_NAMES, Operation.OPERATION_UNKNOWN: "free"}


class Cable(Enum):
    """What an output of the stand is sent on."""

    FIELD = "field"            # ss/sim/camera/NAME
    ARM_STATE = "arm_state"    # ss/arm/state
    TRUTH = "truth"            # ss/sim/truth


@dataclass(frozen=True)
class Output:
    """An output computed ahead: sent at ``due_s`` (s, monotonic) on ``cable``, with its
    data time ``t_ns`` (the field's exposure, the arm state's or truth's world time)."""

    due_s: float
    cable: Cable
    msg: Any
    t_ns: int


@dataclass(frozen=True)
class PendingTrial:
    """A trial drawn on an ss/experiment/command, hung when the world reaches ``start_s``."""

    start_s: float
    trial: TrialParams
    number: int
    seed: int


@dataclass(frozen=True)
class StandSettings:
    """The stand's process parameters, in the units the loop uses."""

    camera_name: str
    seed: int
    operation: str              # the first trial's
    balls_hung_after_s: float   # the first trial is hung this long after the start
    truth_period_s: float
    arm_period_s: float
    lookahead_s: float          # capped at the command latency less SETPOINT_WAIT_S
    draw_strings: bool


class Publisher(Protocol):
    def put(self, msg: Any, t_ns: int) -> None: ...


class StandHost(Protocol):
    """What the loop needs of its process (a runtime Node): log, status and counters."""

    status: str
    extra_dropped: int

    def log(self, level: str, text: str) -> None: ...

    def note_latency(self, latency_us: float) -> None: ...

    def note_processing(self, processing_ns: int) -> None: ...


class SimulatedStand:
    """Advances the world to 'now' in fixed physics steps and renders fields on time.

    ``clock_s``/``clock_ns`` read the machine's monotonic clock (s, ns): the loop reads no
    other, so a test drives it with a fake one. ``now_s``: the start (the arm driver's
    ``t0``); the clock starts again at the first :meth:`tick`, so the time spent setting
    up the process is not a lag of the world.
    """

    def __init__(self, config: StandConfig, camera: Camera, driver: ArmDriver,
                 settings: StandSettings, host: StandHost, publishers: Mapping[Cable, Publisher],
                 *, clock_s: Callable[[], float], clock_ns: Callable[[], int],
                 now_s: float) -> None:
        self.config = config
        self.camera = camera
        self.driver = driver
        self.settings = settings
        self.host = host
        self._publishers = publishers
        self._clock_s = clock_s
        self._clock_ns = clock_ns
        self.dt = config.world.dt_max_s
        self.world = World(config, settings.seed)
        self.rng = np.random.default_rng(settings.seed + 1000)
        self.pivots = np.array([config.pivot_m(i) for i in range(2)])
        self.operation = settings.operation
        self.trial_no = 0
        self.first_trial = draw_trial(config, settings.operation,
                                      np.random.default_rng(settings.seed))
        self.history = StepHistory()
        self.schedule = OutputSchedule(field_period_s=camera.field_period_s,
                                       exposure_s=camera.exposure_s,
                                       arm_period_s=settings.arm_period_s,
                                       truth_period_s=settings.truth_period_s, dt_s=self.dt)
        self.field_seq = 0
        self.hung_at_s = 0.0
        self.clock_started = False
        self._start_clock(now_s)
        self.pending_events: list[ImpactEvent] = []
        self.pending_trial: PendingTrial | None = None
        self._racket = driver.racket_state()
        self._racket_at_motion = driver.motion_count
        # Outputs computed ahead, each sent at its due instant. The world runs lookahead_s
        # ahead of the clock, less than the arm's command latency, so no setpoint that
        # could change what it computed is yet to come.
        self.outbox: deque[Output] = deque()
        self.lookahead_s = max(0.0, min(settings.lookahead_s,
                                        driver.command_latency_s - SETPOINT_WAIT_S))
        self.lag = LagMonitor(host, clock_s)
        self.batcher = StepBatcher(self.dt)
        self.render_guard = RenderGuard()
        self.setpoints_late = 0          # setpoints that came after their moment (truth)
        self._last_setpoint_sent_s = -math.inf

    def _start_clock(self, now_s: float) -> None:
        """Start the world at ``now_s``: the first trial hung ``balls_hung_after_s`` later,
        the first field at the next multiple of the field period."""
        self.hung_at_s = now_s + self.settings.balls_hung_after_s
        self.world.reset(self.first_trial, t0_s=now_s)
        self.history.clear()
        self._remember_step()
        self.schedule.start(now_s)

    def _remember_step(self) -> None:
        w = self.world
        self.history.remember(w.t_s, w.ball_position(0) + w.ball_position(1))

    def _next_instants_s(self) -> list[float]:
        pending = self.pending_trial
        return self.schedule.next_instants_s(pending.start_s if pending is not None else None)

    # -- experiment --------------------------------------------------------------------------
    def on_command(self, cmd: ExperimentCommand) -> None:
        """A "reset" draws a new trial of its operation from its seed, hung at its start."""
        if cmd.action != "reset":
            return
        op = OPERATIONS.get(cmd.operation)
        if op is None:
            raise ValueError(f"unknown operation {cmd.operation}")
        trial = draw_trial(self.config, op, np.random.default_rng(cmd.seed))
        # the balls are hung at the command's start time (at once for a command without one,
        # or one already past): fields exposed from then on show the new trial
        start_s = max(trial_start_ns(cmd) * 1e-9, self.world.t_s)
        self.pending_trial = PendingTrial(start_s, trial, cmd.trial, cmd.seed)

    def _hang_pending_trial(self) -> None:
        pending = self.pending_trial
        assert pending is not None
        self.pending_trial = None
        self.world.reset(pending.trial, t0_s=self.world.t_s)
        self.batcher.forget()
        self.history.clear()
        self._remember_step()
        self.trial_no = pending.number
        self.operation = pending.trial.operation
        self.host.log("info", f"trial {pending.number}: {pending.trial.operation}, "
                              f"seed {pending.seed}")

    # -- the clock ---------------------------------------------------------------------------
    def tick(self) -> float:
        """Send what is due, advance the world to ``lookahead_s`` ahead of now (queueing
        the outputs that fall due meanwhile), send what is due; the next deadline.

        The loop sleeps until the earliest instant something is due (the next field's end
        of exposure, the next arm state, the next truth message, a pending trial's start),
        so the stand costs nothing between them; the physics in between runs in one batch,
        in steps of ``dt`` (1 ms) wherever a contact is possible and of up to COARSE_STEPS
        of them where none is (:meth:`StepBatcher.steps_to_take`). The driver follows
        setpoints as they arrive (stamped on receipt) in its own 1 ms servo steps, so the
        arm's motion does not depend on the batch.
        """
        now = self._clock_s()
        t0 = self._clock_ns()
        if not self.clock_started:
            self.clock_started = True
            self._start_clock(now)
        horizon = now + self.lookahead_s
        steps = 0
        deferred = False
        world, schedule = self.world, self.schedule
        while True:
            pending = self.pending_trial
            if pending is not None and world.t_s >= pending.start_s - 1e-9:
                self._hang_pending_trial()
            self.flush_due()          # outputs due while the world computes ahead go out
            # a field is complete once its exposure has ended: render it before going on
            if world.t_s >= schedule.field_end_s() - 1e-9:
                if not self._render_when_safe():
                    deferred = True   # the world waits here until that output is out
                    break
                continue
            if world.t_s + self.dt > horizon or steps >= MAX_STEPS_PER_TICK:
                break
            k = self.batcher.steps_to_take(world, horizon, self._next_instants_s(),
                                           self._racket, self.driver.motion_count)
            events = world.step(k * self.dt, self._racket, max_substep_s=k * self.dt)
            self.pending_events.extend(events)
            self._remember_step()
            steps += k
            self.after_step()
        if steps >= MAX_STEPS_PER_TICK:
            # Far behind (the machine stalled): jump rather than spiral; counted.
            self.host.extra_dropped += 1
        if steps:
            self.host.note_processing(self._clock_ns() - t0)
        self.flush_due()
        self.lag.clear_status_if_over()
        if deferred:
            return self.outbox[0].due_s
        # wake for the next queued output, or in time to compute the next one ahead
        wake = min(on_step_grid(world.t_s, d, self.dt)
                   for d in self._next_instants_s()) - self.lookahead_s
        return min(self.outbox[0].due_s, wake) if self.outbox else wake

    def _render_when_safe(self) -> bool:
        """Render the field whose exposure the world has just completed, unless another
        output falls due before the render would end (while its own is not yet that
        close): the world, ahead of the clock, can wait for that output to go out first.
        True if it rendered."""
        now = self._clock_s()
        own_due = self.world.t_s
        next_due = self.outbox[0].due_s if self.outbox else None
        if self.render_guard.should_wait(now, own_due, next_due):
            return False
        t0 = self._clock_s()
        self.publish_field(self.schedule.next_field_s, own_due)
        self.render_guard.note(self._clock_s() - t0)
        self.schedule.field_rendered()
        return True

    # -- the arm -----------------------------------------------------------------------------
    def racket_state(self) -> RacketState:
        """The racket as the physics has it now (follows the driver's joints)."""
        return self._racket

    def on_setpoint(self, sp: ArmSetpoint) -> None:
        """A setpoint from the sequencer, sent at ``sp.t_ns``; the driver adds its command
        latency to that.

        The world's physics must not depend on when this process got the CPU: a setpoint
        that waited in the inbox (the process was descheduled, the machine busy) still
        takes effect at sent + latency, so the arm moves as it would have. The sender's
        stamp is taken as it is only within [world time - latency, now]: never from the
        future, and never so old that its moment has already been computed, which would
        rewrite the past. A setpoint that arrives after its moment (the world had computed
        beyond it) is counted in ``setpoints_late`` (truth): the physics of that trial
        then did change, and evaluation voids it.
        """
        now = self._clock_s()
        latency = self.driver.command_latency_s
        sent = min(sp.t_ns * 1e-9, now)
        earliest = self.world.t_s - latency      # takes effect no earlier than the world's now
        if sent < earliest:
            self.setpoints_late += 1
            self.host.log("warning", f"setpoint {sp.seq} came {(now - sent) * 1e3:.0f} ms "
                                     f"after it was sent, after its moment: the world had "
                                     f"computed beyond it ({self.setpoints_late} so far)")
            sent = earliest
        sent = max(sent, self._last_setpoint_sent_s)
        if not self.driver.command(sent, sp.q):
            raise ValueError(f"setpoint {sp.seq} rejected by the controller: "
                             f"{self.driver.last_rejection}")
        self._last_setpoint_sent_s = sent

    def after_step(self) -> None:
        """The arm driver advances with the physics; the racket follows it.

        The racket's pose and twist (forward kinematics and Jacobian) are recomputed only
        when the joint state changed: an arm at rest keeps its racket state.
        """
        t = self.world.t_s
        self.driver.advance(t)
        moved = self.driver.motion_count
        if moved != self._racket_at_motion:
            self._racket_at_motion = moved
            self._racket = self.driver.racket_state()
        if self.schedule.arm_state_due(t):
            msg = arm_state_message(self.driver.state(), self.driver.name)
            self.outbox.append(Output(t, Cable.ARM_STATE, msg, msg.t_ns))
        if self.schedule.truth_due(t):
            self.publish_truth(t)

    # -- outputs -----------------------------------------------------------------------------
    def publish_field(self, t_s: float, due_s: float) -> None:
        """Render the field exposed around ``t_s`` and queue it for ``due_s``, the end of
        its exposure (its header's published_ns is stamped when it goes out)."""
        if t_s < self.hung_at_s:
            centres = np.zeros((1, 0, 3))
            pivots = None
        else:
            times = self.camera.exposure_times(t_s, self.rng)
            centres = self.history.ball_centres_over(times)
            pivots = self.pivots if self.settings.draw_strings else None
        img = self.camera.render(centres, self.rng, pivots)
        t_ns = int(round(t_s * 1e9))
        msg = field_message(self.field_seq, t_ns, self.settings.camera_name, img)
        self.field_seq += 1
        self.outbox.append(Output(due_s, Cable.FIELD, msg, t_ns))

    def publish_truth(self, due_s: float) -> None:
        """Queue the ground truth now (world time) for ``due_s``; its world_lag_max_s is
        filled in when it goes out."""
        msg = truth_message(self.world.truth(), self.trial_no, self.driver.state().q,
                            self._racket, self.pending_events)
        self.pending_events.clear()
        self.outbox.append(Output(due_s, Cable.TRUTH, msg, msg.t_ns))

    def flush_due(self) -> None:
        """Send every queued output whose due instant has come, stamping each: a field's
        published_ns, a truth message's world_lag_max_s (the worst lag since the last one,
        its own included)."""
        out = self.outbox
        while out and out[0].due_s <= self._clock_s():      # never before its due instant
            o = out.popleft()
            if o.cable is Cable.FIELD:
                o.msg.header.published_ns = self._clock_ns()
            self.lag.note(o.due_s, self.hung_at_s)
            if o.cable is Cable.TRUTH:
                o.msg.world_lag_max_s = self.lag.take_since_truth_s()
                o.msg.setpoints_late = self.setpoints_late
            self._publishers[o.cable].put(o.msg, o.t_ns)
