"""The simulated stand: the world's physics in real time, its camera, and the arm's driver.

Nothing of the pipeline runs here. The world (two spherical pendulums, the target, the
racket) steps at the physics rate on the machine's monotonic clock; at every field time the
camera renders a field from the balls' positions over the exposure and sends it on
ss/sim/camera/NAME (the camera "cable" the grabber's sim source reads); the simulated arm
controller follows ss/arm/setpoint and reports ss/arm/state like a real arm driver; the
ground truth goes out on ss/sim/truth for evaluation only.

Trials: an ss/experiment/command with action "reset" draws a new trial of its operation
from its seed. At start the stand hangs the balls (a trial of ``operation``, default
"free", from ``seed``) after ``balls_hung_after_s``, so the grabber's first fields show the
background alone.

params: stand (path to a stand TOML, default the packaged one), camera ("cam0"), seed (1),
operation ("free"), balls_hung_after_s (1.0), truth_rate_hz (25), field_rate_hz (override
the camera's), strings (true: draw the strings), lookahead_s (0.015: how far ahead of the
clock the world is computed, so that rendering a field never makes it late; capped at the
arm's command latency); declared with their ranges in ``PARAMS`` (docs/params.md).
"""

from __future__ import annotations

import bisect
import math
import sys
import time
import tomllib
from collections import deque
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

import zenoh

from swingstrike.arm.stand_arm import ready_configuration
from swingstrike.arm.kernels import warm_up as warm_up_servo
from swingstrike.arm.controller import ArmController, ControllerConfig
from swingstrike.arm.stand_arm import load_arm
from swingstrike.arm.puma560 import RacketState as ArmRacket
from swingstrike.sim.racket import RacketState
from swingstrike.msgs import ArmSetpoint, ArmState, ExperimentCommand, Frame, FrameHeader, SimTruth
from swingstrike.wire import OPERATION_NAMES, trial_start_ns
from swingstrike.msgs.planning_pb2 import Operation
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main
from swingstrike.resources import default_stand
from swingstrike.sim import WORLD_LATE_S, WORLD_VOID_S
from swingstrike.sim.camera import Camera, CameraConfig
from swingstrike.sim.config import StandConfig, load_stand_config
from swingstrike.sim.trial import draw_trial
from swingstrike.sim.world import World

LATE_STATUS_HOLD_S = 10.0   # the heartbeat status says "behind" this long after a late output
MAX_STEPS_PER_TICK = 200    # physics steps caught up in one call at most (then it jumps)
LOOKAHEAD_S = 0.015         # the world is computed this far ahead of the clock (s)
COARSE_STEPS = 5            # steps merged into one while no contact is possible (5 ms)
CONTACT_CHECK_AHEAD = 20    # steps one "no contact possible" check covers (arm at rest)
RENDER_GUARD_MIN_S = 0.0005  # a render is put off when an output is due sooner than the
RENDER_MARGIN = 1.5          # 80th pct of recent renders x RENDER_MARGIN + RENDER_GUARD_MIN_S (s)
RENDER_HISTORY = 25          # renders that estimate how long the next one takes
HISTORY_STEPS = 128         # recent physics steps kept for the camera's exposure samples

PARAMS = ParamSpec(
    "sim_stand",
    Param("stand", str, None, "stand TOML (unset: the packaged one)"),
    Param("camera", str, "cam0", "camera name (topic ss/sim/camera/NAME)"),
    Param("seed", int, 1, "seed of the first trial and of the camera noise", ge=0, le=2**32 - 1),
    Param("operation", str, "free", "the first trial's operation (an [operations.*] of the "
          "stand file)"),
    Param("balls_hung_after_s", float, 1.0, "the balls are hung this long after the start "
          "(the background is captured before), s", ge=0.0, le=3600.0),
    Param("truth_rate_hz", float, 25.0, "ss/sim/truth messages per second, Hz", gt=0.0, le=1000.0),
    Param("arm_state_rate_hz", float, 100.0, "ss/arm/state messages per second, Hz",
          gt=0.0, le=1000.0),
    Param("field_rate_hz", float, None, "camera fields per second (unset: the stand file's), Hz",
          gt=0.0, le=2000.0),
    Param("width_px", int, None, "field width (unset: the stand file's), px", ge=8, le=4096),
    Param("height_px", int, None, "field height (unset: the stand file's), px", ge=8, le=4096),
    Param("noise_sigma_grey", float, None, "sensor noise (unset: the stand file's), grey levels",
          ge=0.0, le=255.0),
    Param("exposure_s", float, None, "exposure time (unset: the stand file's), s", ge=0.0, le=1.0),
    Param("strings", bool, True, "draw the strings"),
    Param("lookahead_s", float, LOOKAHEAD_S, "the world is computed this far ahead of the "
          "clock (capped at the arm's command latency), s", ge=0.0, le=1.0),
)

# what the stand hangs for each operation: the paper's three, and "free" (no operation)
OPERATIONS = {**OPERATION_NAMES, Operation.OPERATION_UNKNOWN: "free"}


def camera_config(stand_path: Path | None, overrides: dict[str, Any] | None = None) -> CameraConfig:
    """CameraConfig from the stand file's [camera] table (keys the camera knows) + overrides."""
    path = stand_path or default_stand()
    table = tomllib.loads(path.read_text()).get("camera", {})
    known = {f.name for f in fields(CameraConfig)}
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in table.items() if k in known}
    values.update(overrides or {})
    return CameraConfig(**values)


def sim_racket(arm_racket: ArmRacket) -> RacketState:
    """The arm model's racket (pose and twist, stand frame) as the physics' plate."""
    rot = arm_racket.rotation
    return RacketState(centre_m=arm_racket.position_m, normal=rot[:, 2], axis_u=rot[:, 0],
                       half_size_m=tuple(arm_racket.plate_half_size_m),
                       velocity_m_s=arm_racket.velocity_m_s,
                       angular_velocity_rad_s=arm_racket.angular_velocity_rad_s)


class SimStand:
    """Advances the world to 'now' in fixed physics steps and renders fields on time."""

    def __init__(self, node: Node, params: dict[str, Any]) -> None:
        params = PARAMS.check(params)   # (already checked by process_main; tests build it)
        self.node = node
        stand_path = Path(params["stand"]) if params["stand"] else None
        self.config: StandConfig = load_stand_config(stand_path)
        overrides = {}
        if params["field_rate_hz"] is not None:
            overrides["field_rate_hz"] = params["field_rate_hz"]
        for key in ("width_px", "height_px", "noise_sigma_grey", "exposure_s"):
            if params[key] is not None:
                overrides[key] = params[key]
        self.camera_name = params["camera"]
        self.camera = Camera(camera_config(stand_path, overrides), seed=params["seed"])
        self.seed = params["seed"]
        self.dt = self.config.world.dt_max_s
        self.world = World(self.config, self.seed)
        self.rng = np.random.default_rng(self.seed + 1000)
        self.draw_strings = params["strings"]
        self.pivots = np.array([self.config.pivot_m(i) for i in range(2)])
        now = time.monotonic()
        self.balls_hung_after_s = params["balls_hung_after_s"]
        self.operation = params["operation"]
        self.trial_no = 0
        self.first_trial = draw_trial(self.config, self.operation,
                                      np.random.default_rng(self.seed))
        # the recent physics steps: their times (s) and both balls' centres as 6 floats (m)
        self.history_t: deque[float] = deque(maxlen=HISTORY_STEPS)
        self.history_p: deque[tuple[float, ...]] = deque(maxlen=HISTORY_STEPS)
        self.field_period_s = self.camera.field_period_s
        self.field_seq = 0
        self.truth_period_s = 1.0 / params["truth_rate_hz"]
        self.arm_period_s = 1.0 / params["arm_state_rate_hz"]
        self.clock_started = False
        self._start_clock(now)
        self.pending_events: list = []
        self.pending_trial: tuple[float, Any, ExperimentCommand] | None = None
        # A physical world is never held up by whoever watches it: a camera whose reader
        # falls behind loses fields, it does not stop the balls. So the camera cable and the
        # arm state drop a sample when their link is congested (zenoh would otherwise block
        # the world's put until a slow subscriber, the recorder say, catches up).
        self.cam_pub = node.publisher(topics.SIM_CAMERA.format(camera=self.camera_name), Frame,
                                      shm=True, drop_when_congested=True)
        self.truth_pub = node.publisher(topics.TRUTH, SimTruth)
        node.subscribe(topics.COMMAND, ExperimentCommand, self.on_command)
        # The simulated arm and its controller: the arm driver of this stand.
        self.arm = load_arm(stand_path)
        self.controller = ArmController(ControllerConfig(), ready_configuration(self.arm),
                                        self.arm, t0_s=now)
        warm_up_servo()   # the compiled servo step, loaded now rather than at the first strike
        self.arm_pub = node.publisher(topics.ARM_STATE, ArmState,
                                      priority=zenoh.Priority.REAL_TIME,
                                      drop_when_congested=True)
        self._racket = sim_racket(self.controller.racket_state())
        node.subscribe(topics.SETPOINT, ArmSetpoint, self.on_setpoint)
        self.lag_since_truth_s = 0.0     # worst lag of an output since the last truth (s)
        # Outputs computed ahead, each sent at its due instant: (due_s, publisher, message,
        # data time ns). The world runs lookahead_s ahead of the clock, less than the arm's
        # command latency, so no setpoint that could change what it computed is yet to come.
        self.outbox: deque[tuple[float, Any, Any, int]] = deque()
        self.lookahead_s = min(params["lookahead_s"],
                               self.controller.config.command_latency_s)
        self.late_outputs = 0
        self.setpoints_late = 0          # setpoints that came after their moment (truth)
        self._last_setpoint_sent_s = -math.inf
        self.render_s: deque[float] = deque(maxlen=RENDER_HISTORY)   # recent render times (s)
        self.late_until_s = 0.0
        self.last_late_log_s = -math.inf
        self._racket_at_motion = self.controller.motion_count
        self._contact_free_until_s = -math.inf   # World.contact_free_for held until then
        self._checked_at_motion = -1
        node.at_deadlines(self.tick)
        node.log("info", f"simulated stand: {self.camera.width_px}x{self.camera.height_px} at "
                         f"{1 / self.field_period_s:g} Hz, physics at {1 / self.dt:g} Hz, seed {self.seed}")

    def _start_clock(self, now: float) -> None:
        """Start the world at ``now``: the first trial hung ``balls_hung_after_s`` later,
        the first field at the next multiple of the field period. Called again at the
        first tick, so the time spent setting up the process is not a lag of the world."""
        self.hung_at_s = now + self.balls_hung_after_s
        self.world.reset(self.first_trial, t0_s=now)
        self.history_t.clear()
        self.history_p.clear()
        self._remember_step()
        self.next_field_s = math.ceil(now / self.field_period_s) * self.field_period_s
        # the world's outputs fall due on the physics step grid (fields at the end of their
        # exposure, arm state and truth at their rates, from the same first step), so one
        # wake-up serves all that is due at once
        self.next_truth_s = now + self.dt
        self.next_arm_s = now + self.dt

    # -- experiment --------------------------------------------------------------------------
    def on_command(self, cmd: ExperimentCommand) -> None:
        if cmd.action != "reset":
            return
        op = OPERATIONS.get(cmd.operation)
        if op is None:
            raise ValueError(f"unknown operation {cmd.operation}")
        trial = draw_trial(self.config, op, np.random.default_rng(cmd.seed))
        # the balls are hung at the command's start time (at once for a command without one,
        # or one already past): fields exposed from then on show the new trial
        start_s = max(trial_start_ns(cmd) * 1e-9, self.world.t_s)
        self.pending_trial = (start_s, trial, cmd)

    def _hang_pending_trial(self) -> None:
        start_s, trial, cmd = self.pending_trial  # type: ignore[misc]
        self.pending_trial = None
        self.world.reset(trial, t0_s=self.world.t_s)
        self._contact_free_until_s = -math.inf
        self.history_t.clear()
        self.history_p.clear()
        self._remember_step()
        self.trial_no = cmd.trial
        self.operation = trial.operation
        self.node.log("info", f"trial {cmd.trial}: {trial.operation}, seed {cmd.seed}")

    # -- the clock ---------------------------------------------------------------------------
    def _remember_step(self) -> None:
        w = self.world
        self.history_t.append(w.t_s)
        self.history_p.append(w.ball_position(0) + w.ball_position(1))

    def ball_centres_over(self, times_s: Sequence[float]) -> np.ndarray:
        """Ball centres (n, 2, 3) m at each of ``times_s`` (a field's exposure samples),
        linearly interpolated between the recent physics steps that bracket each (1 ms
        apart near contacts, up to COARSE_STEPS ms in free swing: the chord of a 1 m/s
        swing over 5 ms is 1.4 um off the arc); in plain floats until the one array."""
        return np.reshape(np.array([self._interpolated(float(t)) for t in times_s]),
                          (len(times_s), 2, 3))

    def _interpolated(self, t_s: float) -> tuple[float, ...] | list[float]:
        """Both balls' centres at ``t_s`` as 6 floats (m): see :meth:`ball_centres_over`."""
        times, pos = self.history_t, self.history_p
        k = bisect.bisect_right(times, t_s)
        if k == 0:
            return pos[0]
        if k == len(times):
            return pos[-1]
        ta, tb = times[k - 1], times[k]
        w = min(max((t_s - ta) / (tb - ta), 0.0), 1.0) if tb > ta else 0.0
        return [a + w * (b - a) for a, b in zip(pos[k - 1], pos[k])]

    def _steps_to_take(self, now: float) -> int:
        """How many ``dt`` steps the world may take at once: up to COARSE_STEPS while no
        contact is possible (World.contact_free_for), never past ``now`` nor past the next
        instant something is due (a field's end of exposure, an arm state, a truth
        message, a trial's start), so every output still comes on its 1 ms grid."""
        t, dt = self.world.t_s, self.dt
        k = min(COARSE_STEPS, int((now - t) / dt + 1e-9))
        for d in self._next_instants_s():
            if d > t:
                k = min(k, max(1, math.ceil((d - t) / dt - 1e-9)))
        if k <= 1:
            return 1
        # One check covers CONTACT_CHECK_AHEAD steps while the arm is still (its racket then
        # does not move); a moving arm is checked at every merged step.
        moved = self.controller.motion_count
        if t + k * dt <= self._contact_free_until_s + 1e-9 and moved == self._checked_at_motion:
            return k
        ahead = max(k, CONTACT_CHECK_AHEAD) * dt
        if not self.world.contact_free_for(ahead, self._racket):
            self._contact_free_until_s = -math.inf
            return 1
        self._contact_free_until_s, self._checked_at_motion = t + ahead, moved
        return k

    def _on_step_grid(self, t_s: float) -> float:
        """The first physics step time at or after ``t_s`` (s): when the world reaches it."""
        ahead = t_s - self.world.t_s
        if ahead <= 0.0:
            return self.world.t_s
        return self.world.t_s + self.dt * math.ceil(ahead / self.dt - 1e-9)

    def _field_end_s(self) -> float:
        """When the next field's exposure ends (s): it is complete then."""
        return self.next_field_s + 0.5 * self.camera.exposure_s

    def _next_instants_s(self) -> list[float]:
        """The next instants something falls due (s): the next field's end of exposure, the
        next arm state, the next truth message and a pending trial's start."""
        due = [self._field_end_s(), self.next_arm_s, self.next_truth_s]
        if self.pending_trial is not None:
            due.append(self.pending_trial[0])
        return due

    def _note_lag(self, due_s: float) -> None:
        """One output went out now, ``due_s`` being when the world should have sent it."""
        lag_s = max(time.monotonic() - due_s, 0.0)
        self.lag_since_truth_s = max(self.lag_since_truth_s, lag_s)
        self.node.note_latency(lag_s * 1e6)
        if lag_s > WORLD_LATE_S:
            self.late_outputs += 1
            now = time.monotonic()
            self.late_until_s = now + LATE_STATUS_HOLD_S
            self.node.status = f"world behind real time ({lag_s * 1e3:.0f} ms)"
            if now - self.last_late_log_s >= 1.0:
                self.last_late_log_s = now
                if due_s < self.hung_at_s:   # the stand's processes are still starting
                    self.node.log("warning", f"the simulated world is {lag_s * 1e3:.1f} ms "
                                             "behind real time while the stand starts, before "
                                             "the balls are hung")
                else:
                    self.node.log("error", f"the simulated world is {lag_s * 1e3:.1f} ms "
                                           f"behind real time ({self.late_outputs} late outputs "
                                           f"so far): a trial with an output more than "
                                           f"{WORLD_VOID_S * 1e3:.0f} ms late is void; free a "
                                           "core or lower the field rate")

    def tick(self) -> float:
        """Send what is due, advance the world to ``lookahead_s`` ahead of now (queueing
        the outputs that fall due meanwhile), send what is due; the next deadline.

        The loop sleeps until the earliest instant something is due (the next field's end
        of exposure, the next arm state, the next truth message, a pending trial's start),
        so the stand costs nothing between them; the physics in between runs in one batch,
        in steps of ``dt`` (1 ms) wherever a contact is possible and of up to COARSE_STEPS
        of them where none is (:meth:`_steps_to_take`). The controller follows setpoints
        as they arrive (stamped on receipt) in its own 1 ms servo steps, so the arm's
        motion does not depend on the batch.
        """
        now = time.monotonic()
        t0 = time.monotonic_ns()
        if not self.clock_started:
            self.clock_started = True
            self._start_clock(now)
        horizon = now + self.lookahead_s
        steps = 0
        deferred = False
        while True:
            if self.pending_trial is not None and self.world.t_s >= self.pending_trial[0] - 1e-9:
                self._hang_pending_trial()
            self.flush_due()          # outputs due while the world computes ahead go out
            # a field is complete once its exposure has ended: render it before going on
            if self.world.t_s >= self._field_end_s() - 1e-9:
                if not self._render_when_safe():
                    deferred = True   # the world waits here until that output is out
                    break
                continue
            if self.world.t_s + self.dt > horizon or steps >= MAX_STEPS_PER_TICK:
                break
            k = self._steps_to_take(horizon)
            events = self.world.step(k * self.dt, self.racket_state(), max_substep_s=k * self.dt)
            self.pending_events.extend(events)
            self._remember_step()
            steps += k
            self.after_step()
        if steps >= MAX_STEPS_PER_TICK:
            # Far behind (the machine stalled): jump rather than spiral; counted.
            self.node.extra_dropped += 1
        if steps:
            self.node.note_processing(time.monotonic_ns() - t0)
        self.flush_due()
        if self.late_until_s and time.monotonic() > self.late_until_s:
            self.late_until_s = 0.0
            self.node.status = "ok"
        if deferred:
            return self.outbox[0][0]
        # wake for the next queued output, or in time to compute the next one ahead
        wake = min(map(self._on_step_grid, self._next_instants_s())) - self.lookahead_s
        return min(self.outbox[0][0], wake) if self.outbox else wake

    def _render_when_safe(self) -> bool:
        """Render the field whose exposure the world has just completed, unless another
        output falls due before the render would end (while its own is not yet that
        close): a render takes a few milliseconds, and the world, ahead of the clock, can
        wait for that output to go out first. True if it rendered."""
        now = time.monotonic()
        guard = self._render_guard_s()
        own_due = self.world.t_s
        if self.outbox and self.outbox[0][0] - now < guard and own_due - now > guard:
            return False
        t0 = time.monotonic()
        self.publish_field(self.next_field_s, own_due)
        self.render_s.append(time.monotonic() - t0)
        self.next_field_s += self.field_period_s
        return True

    def _render_guard_s(self) -> float:
        """How long a render may take (s): the 80th percentile of the recent ones, with a
        margin (one render the machine stalled must not make every later one look long)."""
        if not self.render_s:
            return RENDER_GUARD_MIN_S
        recent = sorted(self.render_s)
        return RENDER_MARGIN * recent[int(0.8 * (len(recent) - 1))] + RENDER_GUARD_MIN_S

    def on_setpoint(self, sp: ArmSetpoint) -> None:
        """A setpoint from the sequencer, sent at ``sp.t_ns``; the controller adds its
        command latency to that.

        The world's physics must not depend on when this process got the CPU: a setpoint
        that waited in the inbox (the process was descheduled, the machine busy) still
        takes effect at sent + latency, so the arm moves as it would have. The sender's
        stamp is taken as it is only within [world time - latency, now]: never from the
        future, and never so old that its moment has already been computed, which would
        rewrite the past. A setpoint that arrives after its moment (the world had computed
        beyond it) is counted in ``setpoints_late`` (truth): the physics of that trial
        then did change, and evaluation voids it.
        """
        now = time.monotonic()
        latency = self.controller.config.command_latency_s
        sent = min(sp.t_ns * 1e-9, now)
        earliest = self.world.t_s - latency      # takes effect no earlier than the world's now
        if sent < earliest:
            self.setpoints_late += 1
            self.node.log("warning", f"setpoint {sp.seq} came {(now - sent) * 1e3:.0f} ms after "
                                     f"it was sent, after its moment: the world had computed "
                                     f"beyond it ({self.setpoints_late} so far)")
            sent = earliest
        sent = max(sent, self._last_setpoint_sent_s)
        if not self.controller.command(sent, list(sp.q)):
            raise ValueError(f"setpoint {sp.seq} rejected by the controller: "
                             f"{self.controller.last_rejection}")
        self._last_setpoint_sent_s = sent

    def racket_state(self) -> RacketState:
        return self._racket

    def after_step(self) -> None:
        """The arm controller advances with the physics; the racket follows it.

        The racket's pose and twist (forward kinematics and Jacobian) are recomputed only
        when the joint state changed: an arm at rest keeps its racket state.
        """
        self.controller.advance(self.world.t_s)
        moved = self.controller.motion_count
        if moved != self._racket_at_motion:
            self._racket_at_motion = moved
            self._racket = sim_racket(self.controller.racket_state())
        if self.world.t_s >= self.next_arm_s - 1e-9:
            due = self.world.t_s
            self.next_arm_s += self.arm_period_s
            c = self.controller
            q, dq, ddq = c.joint_lists()
            msg = ArmState(t_ns=int(round(c.t_s * 1e9)), watchdog=c.mode == "watchdog",
                           driver="sim", setpoints_rejected=c.setpoints_rejected, q=q, dq=dq,
                           ddq=ddq)
            self.outbox.append((due, self.arm_pub, msg, msg.t_ns))
        if self.world.t_s >= self.next_truth_s - 1e-9:
            due = self.world.t_s
            self.next_truth_s += self.truth_period_s
            self.publish_truth(due)

    def publish_field(self, t_s: float, due_s: float) -> None:
        """Render the field exposed around ``t_s`` and queue it for ``due_s``, the end of
        its exposure (its header's published_ns is stamped when it goes out)."""
        if t_s < self.hung_at_s:
            centres = np.zeros((1, 0, 3))
            pivots = None
        else:
            times = self.camera.exposure_times(t_s, self.rng)
            centres = self.ball_centres_over(times)
            pivots = self.pivots if self.draw_strings else None
        img = self.camera.render(centres, self.rng, pivots)
        t_ns = int(round(t_s * 1e9))
        h, w = img.shape
        msg = Frame(header=FrameHeader(seq=self.field_seq, exposure_ns=t_ns,
                                       camera=self.camera_name, source="sim", width=w,
                                       height=h),
                    encoding="mono8", data=img.tobytes())
        self.field_seq += 1
        self.outbox.append((due_s, self.cam_pub, msg, t_ns))

    def publish_truth(self, due_s: float) -> None:
        """Queue the ground truth now (world time) for ``due_s``; its world_lag_max_s is
        filled in when it goes out."""
        truth = self.world.truth()
        msg = SimTruth(t_ns=int(round(truth.t_s * 1e9)), trial=self.trial_no,
                       target_standing=truth.target.standing if truth.target else True)
        msg.arm_q.extend(self.controller.joint_lists()[0])
        r = self._racket
        if r is not None:
            msg.racket_position.x, msg.racket_position.y, msg.racket_position.z = map(float, r.centre_m)
            msg.racket_normal.x, msg.racket_normal.y, msg.racket_normal.z = map(float, r.normal)
        for i in range(2):
            b = msg.balls.add()
            b.position.x, b.position.y, b.position.z = map(float, truth.positions_m[i])
            b.velocity.x, b.velocity.y, b.velocity.z = map(float, truth.velocities_m_s[i])
            b.spin_rad_s = float(truth.spin_rad_s[i])
            b.string_taut = bool(truth.string_taut[i])
        for ev in self.pending_events:
            e = msg.events.add()
            e.t_s = ev.t_s
            e.kind = str(getattr(ev.kind, "value", ev.kind))
            e.bodies = "-".join(map(str, ev.bodies))
            e.point.x, e.point.y, e.point.z = map(float, ev.point_m)
            e.normal.x, e.normal.y, e.normal.z = map(float, ev.normal)
            e.impulse_n_s = float(np.linalg.norm(ev.impulse_N_s))
        self.pending_events.clear()
        self.outbox.append((due_s, self.truth_pub, msg, msg.t_ns))

    def flush_due(self) -> None:
        """Send every queued output whose due instant has come, stamping each: a field's
        published_ns, a truth message's world_lag_max_s (the worst lag since the last one,
        its own included)."""
        out = self.outbox
        while out and out[0][0] <= time.monotonic():      # never before its due instant
            due, pub, msg, t_ns = out.popleft()
            if pub is self.cam_pub:
                msg.header.published_ns = time.monotonic_ns()
            self._note_lag(due)
            if pub is self.truth_pub:
                msg.world_lag_max_s = self.lag_since_truth_s
                msg.setpoints_late = self.setpoints_late
                self.lag_since_truth_s = 0.0
            pub.put(msg, t_ns)


def setup(node: Node, params: dict[str, Any]) -> SimStand:
    return SimStand(node, params)


if __name__ == "__main__":
    sys.exit(process_main(setup))
