"""Simulated arm controller (the Sfera-36 stand-in): delayed servo tracking within limits."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from swingstrike.arm.puma560 import FloatArray, Puma560
from swingstrike.arm.racket import RacketState
from swingstrike.arm.puma560_config import N_JOINTS


@dataclass(frozen=True)
class ControllerConfig:
    """Timing and servo of the simulated controller.

    ``command_latency_s``: a setpoint sent at t takes effect at t + latency (transport plus
    the controller's input cycle). ``servo_omega_rad_s``: natural frequency omega of the
    critically damped position servo ddq = omega^2 (r - q) - 2 omega dq, whose ramp-tracking
    lag is 2 / omega. ``servo_rate_hz``: integration and control rate. ``watchdog_timeout_s``:
    when no new setpoint has taken effect for this long the controller brakes to a hold.
    ``max_pending``: setpoints in flight (sent, not yet effective) beyond this are rejected.

    Defaults (docs/arm.md, "Controller"): latency 0.23 s plus servo lag 2 / 50 = 0.04 s make
    the 0.27 s communication and response delay read from the paper's time budget
    (0.74 s = 0.27 s + a 0.47 s move; 0.51 s = 0.27 s + 0.47 s / 2).
    """

    command_latency_s: float = 0.23
    servo_omega_rad_s: float = 50.0
    servo_rate_hz: float = 1000.0
    watchdog_timeout_s: float = 0.1
    max_pending: int = 8192

    def __post_init__(self) -> None:
        for name in ("command_latency_s", "servo_omega_rad_s", "servo_rate_hz",
                     "watchdog_timeout_s"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0 or (v == 0.0 and name != "command_latency_s"):
                raise ValueError(f"ControllerConfig.{name} must be finite and > 0 "
                                 f"(latency >= 0), got {v}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "max_pending", int(self.max_pending))

    @property
    def servo_lag_s(self) -> float:
        """Steady ramp-tracking lag of the servo, 2 / omega (s)."""
        return 2.0 / self.servo_omega_rad_s

    @property
    def effective_delay_s(self) -> float:
        """Latency plus servo lag: how much earlier a smooth setpoint stream must be sent
        for the arm to follow it on time (add half the streaming period)."""
        return self.command_latency_s + self.servo_lag_s


@dataclass(frozen=True, eq=False)
class ArmState:
    """Simulated arm state at ``t_s``: q (rad), dq (rad/s), ddq (rad/s^2, the acceleration
    applied over the last servo step); ``watchdog`` True while holding because setpoints
    stopped; ``mode`` is "idle" (no setpoint yet), "tracking" or "watchdog";
    ``setpoints_rejected`` counts refused commands."""

    t_s: float
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    watchdog: bool
    mode: str
    setpoints_accepted: int
    setpoints_rejected: int


class ArmController:
    """Simulated joint-position controller.

    ``command(t_sent, q)`` queues a setpoint that becomes the servo reference at
    t_sent + latency (clamped into the position limits; non-finite, mis-shaped or
    out-of-order commands are rejected and the previous reference is held).
    ``step(t_to)`` integrates the servo up to t_to in steps of at most 1 / servo_rate:
    a_des = omega^2 (r - q) - 2 omega dq, then a is clamped per joint to the set that keeps
    |ddq| <= A, |dq| <= V after the step, and q inside [q_min, q_max] even when braking
    at A from the new state: q1 + max(dq1, 0)^2 / (2 A) <= q_max (and the mirror image),
    with q1 = q + dq h + a h^2 / 2, dq1 = dq + a h. Braking at -A always satisfies that
    set, so the limits hold whatever arrives. With no effective setpoint for
    ``watchdog_timeout_s`` it brakes (at up to A) to a stop and holds there.
    """

    def __init__(self, config: ControllerConfig | None, q0: ArrayLike,
                 arm: Puma560 | None = None, t0_s: float = 0.0, compiled: bool = True) -> None:
        """``compiled``: take servo steps with the compiled kernel (the default) or with
        the numpy reference it is tested against."""
        self.config = config if config is not None else ControllerConfig()
        self.arm = arm if arm is not None else Puma560()
        lim = self.arm.limits
        as_f64 = np.ascontiguousarray
        self._q_min, self._q_max = as_f64(lim.q_min, float), as_f64(lim.q_max, float)
        self._v_max, self._a_max = as_f64(lim.dq_max, float), as_f64(lim.ddq_max, float)
        # the compiled servo step, imported here: only a process that simulates an arm pays
        # for numba (~0.5 s to import)
        from swingstrike.arm.kernels import servo_step_kernel
        self._kernel = servo_step_kernel
        self._servo = self._servo_step if compiled else self._servo_step_reference
        q = np.asarray(q0, dtype=float).reshape(-1)
        if q.shape != (N_JOINTS,) or not np.all(np.isfinite(q)):
            raise ValueError("q0 must be 6 finite joint angles")
        if np.any(q < self._q_min) or np.any(q > self._q_max):
            raise ValueError("q0 is outside the joint limits")
        if not math.isfinite(t0_s):
            raise ValueError("t0_s must be finite")
        self._t = float(t0_s)
        self._q = q.copy()
        self._dq = np.zeros(N_JOINTS)
        self._ddq = np.zeros(N_JOINTS)
        self._ref = q.copy()
        self._pending: deque[tuple[float, FloatArray]] = deque()
        self._last_sent_t = -math.inf
        self._last_effective_t = -math.inf
        self._mode = "idle"
        self._accepted = 0
        self._rejected = 0
        self._servo_steps = 0
        self._ref_changes = 0
        self._rest_key: tuple[int, int, str] | None = None
        self._rest = False
        self._last_step_settled = True   # did the latest servo step settle the joints
        self.last_rejection = ""

    # ------------------------------------------------------------------ inputs
    def command(self, t_sent_s: float, q_setpoint: ArrayLike) -> bool:
        """Send a joint position setpoint at time t_sent_s; True if accepted.

        Rejected (counted, ``last_rejection`` says why, nothing else changes): a
        non-finite time, a time earlier than the previous command's, anything but 6
        finite numbers, a full queue. Accepted setpoints are clamped into the position
        limits and take effect at t_sent_s + latency.
        """
        reason = ""
        try:
            t = float(t_sent_s)
            q = np.asarray(q_setpoint, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            t, q, reason = math.nan, np.empty(0), "setpoint is not numeric"
        if not reason:
            if not math.isfinite(t):
                reason = "non-finite time"
            elif t < self._last_sent_t:
                reason = "time earlier than the previous setpoint's"
            elif q.shape != (N_JOINTS,):
                reason = f"expected 6 joint angles, got {q.size}"
            elif not np.all(np.isfinite(q)):
                reason = "non-finite joint angle"
            elif len(self._pending) >= self.config.max_pending:
                reason = "too many setpoints in flight"
        if reason:
            self._rejected += 1
            self.last_rejection = reason
            return False
        self._last_sent_t = t
        self._pending.append((t + self.config.command_latency_s,
                              np.clip(q, self._q_min, self._q_max)))
        self._accepted += 1
        return True

    def hold(self) -> None:
        """Stop: drop the setpoints in flight and brake (at up to A) to a stop, holding
        there as the watchdog does; a later setpoint resumes tracking."""
        self._pending.clear()
        if self._mode == "tracking":
            self._mode = "watchdog"

    # ------------------------------------------------------------------ dynamics
    def _accel_bounds(self, h: float) -> tuple[FloatArray, FloatArray]:
        """Per-joint [lo, hi] of admissible accelerations for a step of h seconds."""
        q, v, a_max = self._q, self._dq, self._a_max
        lo = np.maximum(-a_max, (-self._v_max - v) / h)
        hi = np.minimum(a_max, (self._v_max - v) / h)
        hi = np.minimum(hi, self._brake_bound(self._q_max - q, v, h, a_max))
        lo = np.maximum(lo, -self._brake_bound(q - self._q_min, -v, h, a_max))
        return lo, hi

    @staticmethod
    def _brake_bound(room: FloatArray, v: FloatArray, h: float,
                     a_max: FloatArray) -> FloatArray:
        """Largest a with d(a) = v h + a h^2 / 2 + max(v + a h, 0)^2 / (2 A) <= room.

        d is increasing in a. Where v + a h > 0 at the root it is the positive root of
        (h^2 / 2A) a^2 + (h^2 / 2 + v h / A) a + (v h + v^2 / 2A - room) = 0; otherwise the
        linear part gives a = 2 (room - v h) / h^2.
        """
        qa = h * h / (2.0 * a_max)
        qb = 0.5 * h * h + v * h / a_max
        qc = v * h + v * v / (2.0 * a_max) - room
        disc = qb * qb - 4.0 * qa * qc
        a_quad = (-qb + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * qa)
        a_lin = 2.0 * (room - v * h) / (h * h)
        use_quad = (disc >= 0.0) & (v + a_quad * h > 0.0)
        return np.where(use_quad, a_quad, a_lin)

    def _servo_step(self, h: float) -> None:
        """One servo step of ``h`` s: the compiled kernel (swingstrike.arm.kernels), the
        same arithmetic as :meth:`_servo_step_reference` joint by joint."""
        tracking = self._mode == "tracking"
        settled = self._kernel(self._q, self._dq, self._ddq, self._ref, tracking,
                               self.config.servo_omega_rad_s, h, self._q_min, self._q_max,
                               self._v_max, self._a_max)
        self._last_step_settled = settled
        if settled:
            if tracking:
                self._q = self._ref.copy()
                self._ddq = np.zeros(N_JOINTS)
            self._dq = np.zeros(N_JOINTS)

    def _servo_step_reference(self, h: float) -> None:
        """The servo step in numpy, the readable form of the kernel (tested against it)."""
        if self._mode == "tracking":
            w = self.config.servo_omega_rad_s
            a_des = w * w * (self._ref - self._q) - 2.0 * w * self._dq
        else:
            a_des = -self._dq / h
        lo, hi = self._accel_bounds(h)
        a = np.minimum(np.maximum(a_des, lo), hi)
        bad = lo > hi
        if np.any(bad):
            a = np.where(bad, np.clip(-self._dq / h, -self._a_max, self._a_max), a)
        q_new = self._q + self._dq * h + 0.5 * a * h * h
        dq_new = self._dq + a * h
        self._q = np.minimum(np.maximum(q_new, self._q_min), self._q_max)
        self._dq = np.minimum(np.maximum(dq_new, -self._v_max), self._v_max)
        self._ddq = a
        if self._mode == "tracking":
            settled = bool(np.all(np.abs(self._ref - self._q) < 1e-10)
                           and np.all(np.abs(self._dq) < 1e-9))
            if settled:
                self._q = self._ref.copy()
                self._dq = np.zeros(N_JOINTS)
                self._ddq = np.zeros(N_JOINTS)
        else:
            settled = bool(np.all(np.abs(self._dq) < 1e-12))
            if settled:
                self._dq = np.zeros(N_JOINTS)
        self._last_step_settled = settled

    def _take_effective(self) -> None:
        while self._pending and self._pending[0][0] <= self._t:
            t_eff, q = self._pending.popleft()
            self._ref = q
            self._ref_changes += 1
            self._last_effective_t = t_eff
            self._mode = "tracking"
        if (self._mode == "tracking"
                and self._t - self._last_effective_t > self.config.watchdog_timeout_s):
            self._mode = "watchdog"

    def _at_rest(self) -> bool:
        # Asked before every servo step (1 kHz); the answer changes only when the joints
        # moved, the reference changed or the mode did, so it is kept until one of them does.
        key = (self._servo_steps, self._ref_changes, self._mode)
        if key != self._rest_key:
            only_stepped = (self._rest_key is not None and key[1:] == self._rest_key[1:])
            self._rest_key = key
            if only_stepped and not self._last_step_settled:
                # a servo step that did not settle leaves a joint moving (|dq| above the
                # settling bound) or off its reference: not at rest, no need to look
                self._rest = False
            else:
                self._rest = (not (self._dq.any() or self._ddq.any())
                              and (self._mode != "tracking" or not (self._ref != self._q).any()))
        return self._rest

    def step(self, t_to_s: float) -> ArmState:
        """Advance the simulation to t_to_s (no-op if not later than now); the new state."""
        self.advance(t_to_s)
        return self.state

    @property
    def motion_count(self) -> int:
        """How many servo steps have moved the joints so far: unchanged means q and dq are
        exactly as they were (an arm at rest), so anything computed from them still holds."""
        return self._servo_steps

    def advance(self, t_to_s: float) -> None:
        """:meth:`step` without building the state (the 1 kHz physics loop)."""
        t_to = float(t_to_s)
        if not math.isfinite(t_to):
            raise ValueError("t_to_s must be finite")
        dt_max = 1.0 / self.config.servo_rate_hz
        while self._t < t_to:
            self._take_effective()
            if self._at_rest():
                # nothing moves until the next setpoint acts or the watchdog fires
                nxt = t_to
                if self._pending:
                    nxt = min(nxt, self._pending[0][0])
                if self._mode == "tracking":
                    nxt = min(nxt, self._last_effective_t + self.config.watchdog_timeout_s
                              + 1e-12)
                if nxt > self._t:
                    self._t = nxt
                    continue
            h = min(dt_max, t_to - self._t)
            if h < 1e-9:
                # a sliver of time (irregular callers): nothing measurable moves
                self._t = t_to
                break
            self._servo(h)
            self._servo_steps += 1
            self._t += h
        self._take_effective()

    # ------------------------------------------------------------------ outputs
    def joint_lists(self) -> tuple[list[float], list[float], list[float]]:
        """(q, dq, ddq) now as plain float lists (rad, rad/s, rad/s^2): :attr:`state`'s
        joints without building arrays (for the 100 Hz arm state)."""
        return self._q.tolist(), self._dq.tolist(), self._ddq.tolist()

    @property
    def state(self) -> ArmState:
        """The current state (copies)."""
        return ArmState(t_s=self._t, q=self._q.copy(), dq=self._dq.copy(),
                        ddq=self._ddq.copy(), watchdog=self._mode == "watchdog",
                        mode=self._mode, setpoints_accepted=self._accepted,
                        setpoints_rejected=self._rejected)

    @property
    def t_s(self) -> float:
        """Current simulation time (s)."""
        return self._t

    @property
    def mode(self) -> str:
        """"tracking", "watchdog" (braking: no setpoint for the watchdog timeout) or the
        mode before the first setpoint (as :attr:`state`'s ``mode``)."""
        return self._mode

    @property
    def setpoints_rejected(self) -> int:
        """Setpoints refused so far (as :attr:`state`'s ``setpoints_rejected``)."""
        return self._rejected

    def racket_state(self) -> RacketState:
        """Racket pose and twist in the stand frame from the current joint state."""
        return self.arm.racket_state(self._q, self._dq, "stand")
