"""The simulated stand's world: two balls on strings, the racket, the target, stepped in time."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swingstrike.sim.ball import ZERO3, Ball, string_event
from swingstrike.sim.config import StandConfig, Vec3
from swingstrike.sim.contact import closest_on_segment
from swingstrike.sim.events import ImpactEvent, ImpactKind
from swingstrike.sim.impacts import Impacts
from swingstrike.sim.pendulum import (
    ballistic_rk4_step,
    project_taut,
    swing_energy_j,
    taut_rk4_step,
)
from swingstrike.arm.racket import RacketState
from swingstrike.sim.racket import Plate
from swingstrike.sim.trial import TrialParams, make_trial


RacketFn = Callable[[float], RacketState | None]


@dataclass(frozen=True)
class TargetTruth:
    """The target's state: axis point at ball-centre height, standing or knocked down."""

    position_m: Vec3
    standing: bool
    knocked_t_s: float | None


@dataclass(frozen=True)
class WorldTruth:
    """A snapshot of the world's ground truth (for evaluation only, never the pipeline).

    Arrays are (2, 3) in the stand frame, row i = ball i + 1; spins are about each
    ball's string (rad/s, right-handed about the pivot-to-ball direction u, i.e.
    positive = clockwise seen from above).
    """

    t_s: float
    positions_m: np.ndarray
    velocities_m_s: np.ndarray
    spin_rad_s: tuple[float, float]
    spin_angle_rad: tuple[float, float]
    string_taut: tuple[bool, bool]
    target: TargetTruth | None
    events: tuple[ImpactEvent, ...]


class World:
    """The stand's physics: ``World(config, seed)``, then ``reset(trial, t0_s)`` and
    ``step``/``advance_to``; every impact is returned as an ``ImpactEvent``.

    Sub-steps of at most ``config.world.dt_max_s`` (RK4 on each ball, projection onto
    the string's sphere, exact spin decay), then contacts in this order: ball-ball,
    racket-ball, ball-target, ball-string (``swingstrike.sim.impacts``: a detected touch
    is rewound to the moment of contact, resolved impulsively, and the rest of the
    sub-step is integrated again with the new velocities). The only randomness (per-impact scatter of
    the coefficients) comes from ``seed``, re-seeded at every reset: same seed, trial and
    racket inputs give the same trajectory bit for bit. Until the first ``reset`` both
    balls hang at rest with the nominal coefficients and no target.
    """

    def __init__(self, config: StandConfig, seed: int) -> None:
        self._config = config
        self._seed = seed
        self._g = config.world.gravity_m_s2
        self._dt_max = config.world.dt_max_s
        self._balls = (Ball(config, 0), Ball(config, 1))
        self._string_r = config.string_radius_m
        self._impacts = Impacts(config, seed)
        self._t = 0.0
        self._trial: TrialParams | None = None
        self._target: Vec3 | None = None
        self._standing = False
        self._knocked_t: float | None = None
        self._max_projection = 0.0
        self._plate_cache: tuple[RacketState, float, Plate] | None = None
        self.reset(make_trial(config))

    # --- trial ---------------------------------------------------------------------------

    def reset(self, trial: TrialParams, t0_s: float = 0.0) -> None:
        """Start ``trial`` at time t0_s (float seconds of the machine's monotonic clock)."""
        for b, d, v, s in zip(self._balls, trial.deflection_m, trial.deflection_velocity_m_s,
                              trial.spin_rad_s):
            b.set_state(float(d[0]), float(d[1]), float(v[0]), float(v[1]), float(s))
        self._trial = trial
        self._t = float(t0_s)
        self._impacts.reset()
        self._target = trial.target_position_m
        self._standing = self._target is not None
        self._knocked_t = None
        self._max_projection = 0.0

    @property
    def config(self) -> StandConfig:
        return self._config

    @property
    def trial(self) -> TrialParams | None:
        return self._trial

    @property
    def t_s(self) -> float:
        """Current world time (s)."""
        return self._t

    @property
    def events(self) -> tuple[ImpactEvent, ...]:
        """All events since the last reset."""
        return tuple(self._impacts.events)

    @property
    def max_projection_m(self) -> float:
        """Largest | |r| - l | removed by the projection since reset: the integrator's
        per-step constraint drift (m)."""
        return self._max_projection

    # --- stepping ------------------------------------------------------------------------

    def step(self, dt_s: float, racket: RacketState | None = None, *,
             max_substep_s: float | None = None) -> list[ImpactEvent]:
        """Advance by dt_s (in sub-steps of at most dt_max_s, or ``max_substep_s`` when
        :meth:`contact_free_for` has shown that nothing can touch meanwhile). ``racket`` is
        the plate's state at the current time; during the step it moves rigidly with its
        velocities."""
        if not dt_s >= 0.0:
            raise ValueError(f"dt_s must be >= 0, got {dt_s}")
        if dt_s == 0.0:
            return []
        sub = self._dt_max if max_substep_s is None else float(max_substep_s)
        n = max(1, math.ceil(dt_s / sub - 1e-9))
        h = dt_s / n
        t0 = self._t
        out: list[ImpactEvent] = []
        for k in range(n):
            plate = self._plate(racket, (k + 1) * h) if racket is not None else None
            self._substep(h, t0 + (k + 1) * h, plate, out)
        self._t = t0 + dt_s
        return out

    def contact_free_for(self, h_s: float, racket: RacketState | None = None) -> bool:
        """True when no impact and no string event can happen within the next ``h_s``
        seconds, by conservative bounds: each pair of bodies (ball-ball, racket-ball,
        ball-target, ball and the other ball's string) is farther apart than twice what
        their speeds could close in ``h_s``, plus 5 mm; both strings are taut with
        tension to spare (each ball less than 60 degrees from its pivot's vertical) and no
        ball is touching a string. Then the balls may be integrated in one longer RK4 step
        (the free pendulum's error at 5 ms is ~1e-10 of the swing) without changing what
        happens; near any contact the physics keeps its ``dt_max_s`` steps.
        """
        slack = 0.005
        b1, b2 = self._balls
        speeds = []
        for b in (b1, b2):
            if not b.taut or b.touching_string or -b.z < 0.5 * b.length:
                return False
            speeds.append(math.sqrt(b.vx * b.vx + b.vy * b.vy + b.vz * b.vz))
        p1, p2 = b1.position(), b2.position()
        reach = 2.0 * h_s * (speeds[0] + speeds[1]) + slack
        if math.dist(p1, p2) - b1.radius - b2.radius <= reach:
            return False
        rs = self._string_r
        for (bi, pi, si), (bj, pj, sj) in (((b1, p1, speeds[0]), (b2, p2, speeds[1])),
                                           ((b2, p2, speeds[1]), (b1, p1, speeds[0]))):
            # the string of bj: from its pivot to its ball; its points move at most as fast
            cx, cy, cz, _ = closest_on_segment(*pi, bj.px, bj.py, bj.pz, *pj)
            gap = math.dist(pi, (cx, cy, cz)) - bi.radius - rs
            if gap <= 2.0 * h_s * (si + sj) + slack:
                return False
        if self._standing and self._target is not None:
            cfg = self._config.target
            tx, ty, _ = self._target
            for b, p, v in ((b1, p1, speeds[0]), (b2, p2, speeds[1])):
                qz = min(max(p[2], cfg.base_z_m), cfg.base_z_m + cfg.height_m)
                gap = math.dist(p, (tx, ty, qz)) - b.radius - cfg.radius_m
                if gap <= 2.0 * h_s * v + slack:
                    return False
        if racket is not None:
            # the plate lies within its half-diagonal of its centre; its points move at
            # most at |v| + |omega| x that
            hu, hw = racket.plate_half_size_m
            plate_r = math.sqrt(hu * hu + hw * hw + racket.plate_half_thickness_m ** 2)
            c = tuple(map(float, racket.position_m))
            v_plate = (math.hypot(*map(float, racket.velocity_m_s))
                       + math.hypot(*map(float, racket.angular_velocity_rad_s)) * plate_r)
            for b, p, v in ((b1, p1, speeds[0]), (b2, p2, speeds[1])):
                gap = math.dist(p, c) - b.radius - plate_r
                if gap <= 2.0 * h_s * (v + v_plate) + slack:
                    return False
        return True

    def _plate(self, racket: RacketState, ahead_s: float) -> Plate:
        """The plate of ``racket`` moved ``ahead_s`` along its twist. The same racket state
        asked again with the same ``ahead_s`` (an arm at rest, stepped at a fixed rate) gives
        the plate already built: a Plate is immutable once made."""
        cached = self._plate_cache
        if cached is not None and cached[0] is racket and cached[1] == ahead_s:
            return cached[2]
        plate = Plate(racket, ahead_s)
        self._plate_cache = (racket, ahead_s, plate)   # holds racket: its id stays unique
        return plate

    def advance_to(self, t_s: float, racket_fn: RacketFn | None = None) -> list[ImpactEvent]:
        """Advance to time t_s, asking ``racket_fn(t)`` for the plate at the start of each
        sub-step (None: no racket)."""
        if t_s < self._t:
            raise ValueError(f"cannot go back in time: t_s={t_s} < now={self._t}")
        out: list[ImpactEvent] = []
        t0 = self._t
        n = math.ceil((t_s - t0) / self._dt_max - 1e-9)
        if n <= 0:  # closer than a nanosecond of a sub-step: nothing to integrate
            self._t = t_s
            return out
        h = (t_s - t0) / n  # equal sub-steps, none longer than dt_max_s
        for k in range(n):
            t = t0 + k * h
            racket = racket_fn(t) if racket_fn is not None else None
            plate = Plate(racket, h) if racket is not None else None
            self._t = t
            self._substep(h, t_s if k == n - 1 else t0 + (k + 1) * h, plate, out)
        self._t = t_s
        return out

    def _substep(self, h: float, t_end: float, plate: Plate | None,
                 out: list[ImpactEvent]) -> None:
        t_start = self._t
        for b in self._balls:
            self._integrate(b, h, t_start, t_end, out)
        self._t = t_end
        impacts, trial = self._impacts, self._trial
        assert trial is not None
        impacts.ball_ball(self._balls, trial, t_end, h, out)
        if plate is not None:
            for b in self._balls:
                impacts.racket_ball(b, plate, trial, t_end, h, out)
        if self._standing:
            target = self._target
            assert target is not None
            for b in self._balls:
                knocked_t = impacts.ball_target(b, target, t_end, h, out)
                if knocked_t is not None:
                    self._standing = False
                    self._knocked_t = knocked_t
        impacts.ball_strings(self._balls, t_end, out)

    def _integrate(self, b: Ball, h: float, t_start: float, t_end: float,
                   out: list[ImpactEvent]) -> None:
        g = self._g
        if b.taut:
            s, lam = taut_rk4_step(b.x, b.y, b.z, b.vx, b.vy, b.vz, h, g, b.kl, b.kq)
            if lam >= 0.0:
                (b.x, b.y, b.z, b.vx, b.vy, b.vz), corr = project_taut(*s, b.length)
                corr = abs(corr)
                if corr > self._max_projection:
                    self._max_projection = corr
                b.advance_spin(h)
                return
            b.taut = False  # the string would have to push: it goes slack
            self._impacts.record(string_event(b, ImpactKind.STRING_SLACK, t_start, ZERO3,
                                              b.velocity()), out)
        b.x, b.y, b.z, b.vx, b.vy, b.vz = ballistic_rk4_step(b.x, b.y, b.z, b.vx, b.vy, b.vz,
                                                              h, g, b.kl, b.kq)
        b.advance_spin(h)
        r2 = b.x * b.x + b.y * b.y + b.z * b.z
        if r2 < b.length * b.length:
            return
        r = math.sqrt(r2)
        vr = (b.vx * b.x + b.vy * b.y + b.vz * b.z) / r
        if vr <= 0.0:  # grazing the sphere on the way back in: stay slack, on the sphere
            b.x, b.y, b.z = b.x * b.length / r, b.y * b.length / r, b.z * b.length / r
            return
        back = min(h, (r - b.length) / vr)
        b.drift(-back, g)  # back to the moment the string becomes taut
        r = math.sqrt(b.x * b.x + b.y * b.y + b.z * b.z)
        ux, uy, uz = b.x / r, b.y / r, b.z / r
        b.x, b.y, b.z = ux * b.length, uy * b.length, uz * b.length
        vr = b.vx * ux + b.vy * uy + b.vz * uz
        before = b.velocity()
        if vr > 0.0:  # the inelastic jerk removes the radial velocity
            b.vx -= vr * ux
            b.vy -= vr * uy
            b.vz -= vr * uz
        b.taut = True
        j = b.m * max(vr, 0.0)
        self._impacts.record(string_event(b, ImpactKind.STRING_TAUT, t_end - back,
                                          (-j * ux, -j * uy, -j * uz), before), out)
        b.drift(back, g)

    # --- observation ---------------------------------------------------------------------

    def ball_position(self, i: int) -> tuple[float, float, float]:
        """Centre of ball i (0 or 1) in the stand frame (m), as plain floats."""
        return self._balls[i].position()

    def ball_positions(self) -> np.ndarray:
        """Ball centres in the stand frame, (2, 3) array (m)."""
        return np.array([b.position() for b in self._balls])

    def ball_velocities(self) -> np.ndarray:
        """Ball velocities, (2, 3) array (m/s)."""
        return np.array([b.velocity() for b in self._balls])

    def swing_energies_j(self) -> tuple[float, float]:
        """Each ball's mechanical energy above its rest position (J)."""
        g = self._g
        a, b = (swing_energy_j(x.z, x.vx, x.vy, x.vz, x.m, x.length, g) for x in self._balls)
        return a, b

    def constraint_errors_m(self) -> tuple[float, float]:
        """|r| - l of each ball now (m): 0 to rounding when taut, < 0 when slack."""
        a, b = (math.sqrt(x.x * x.x + x.y * x.y + x.z * x.z) - x.length for x in self._balls)
        return a, b

    def truth(self) -> WorldTruth:
        """A snapshot of the ground truth."""
        pos = self.ball_positions()
        vel = self.ball_velocities()
        pos.flags.writeable = False
        vel.flags.writeable = False
        b1, b2 = self._balls
        target = None
        if self._target is not None:
            target = TargetTruth(position_m=self._target, standing=self._standing,
                                 knocked_t_s=self._knocked_t)
        return WorldTruth(t_s=self._t, positions_m=pos, velocities_m_s=vel,
                          spin_rad_s=(b1.spin, b2.spin),
                          spin_angle_rad=(b1.spin_angle, b2.spin_angle),
                          string_taut=(b1.taut, b2.taut), target=target,
                          events=tuple(self._impacts.events))
