"""The simulated stand's world: two balls on strings, the racket, the target, and impacts."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swingstrike.sim.config import StandConfig, Vec3
from swingstrike.sim.contact import ball_inverse_mass, closest_on_segment, solve_contact
from swingstrike.sim.events import ImpactEvent, ImpactKind
from swingstrike.sim.pendulum import (
    ballistic_rk4_step,
    project_taut,
    swing_energy_j,
    taut_rk4_step,
)
from swingstrike.sim.racket import Plate, RacketState
from swingstrike.sim.trial import TrialParams, make_trial


RacketFn = Callable[[float], RacketState | None]

_ZERO3: Vec3 = (0.0, 0.0, 0.0)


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


class _Ball:
    """One ball's constants and state (floats, relative to its pivot)."""

    __slots__ = ("name", "string", "px", "py", "pz", "length", "m", "radius", "inertia",
                 "kl", "kq", "beta", "x", "y", "z", "vx", "vy", "vz", "spin", "spin_angle",
                 "taut", "touching_string", "_h", "_decay", "_gain")

    def __init__(self, config: StandConfig, i: int) -> None:
        b = config.balls[i]
        self.name = f"ball{i + 1}"
        self.string = f"string{i + 1}"
        self.px, self.py, self.pz = config.pivot_m(i)
        self.length = config.string_length_m(i)
        self.m = b.mass_kg
        self.radius = b.radius_m
        self.inertia = b.spin_inertia_kg_m2
        self.kl = b.linear_drag_kg_s / b.mass_kg
        self.kq = b.quadratic_drag_kg_m / b.mass_kg
        self.beta = b.spin_damping_per_s
        self._h = -1.0
        self._decay = 1.0
        self._gain = 0.0
        self.set_state(0.0, 0.0, 0.0, 0.0, 0.0)

    def set_state(self, dx: float, dy: float, vdx: float, vdy: float, spin: float) -> None:
        """Put the ball on its sphere at deflection (dx, dy), tangent velocity."""
        d2 = dx * dx + dy * dy
        if not d2 < self.length * self.length:
            raise ValueError(f"{self.name}: deflection {math.sqrt(d2):.3f} m is not below "
                             f"the string length {self.length:.3f} m")
        self.x, self.y = dx, dy
        self.z = -math.sqrt(self.length * self.length - d2)
        self.vx, self.vy = vdx, vdy
        self.vz = -(dx * vdx + dy * vdy) / self.z
        self.spin = spin
        self.spin_angle = 0.0
        self.taut = True
        self.touching_string = False

    def position(self) -> tuple[float, float, float]:
        return self.px + self.x, self.py + self.y, self.pz + self.z

    def velocity(self) -> tuple[float, float, float]:
        return self.vx, self.vy, self.vz

    def axis(self) -> np.ndarray:
        """Unit vector u from the pivot to the ball centre (the spin axis)."""
        r = math.sqrt(self.x * self.x + self.y * self.y + self.z * self.z)
        return np.array((self.x / r, self.y / r, self.z / r))

    def point_velocity(self, q: np.ndarray) -> np.ndarray:
        """Velocity (m/s) of the ball's material point at q: v + spin u x (q - p).

        The ball's rotation about horizontal axes follows its swing (|omega| ~ |v| / l,
        1.5% of |v| at the surface) and is left out of the contact.
        """
        p = np.array(self.position())
        u = self.axis()
        return np.array((self.vx, self.vy, self.vz)) + self.spin * np.cross(u, q - p)

    def inverse_mass(self, q: np.ndarray) -> np.ndarray:
        return ball_inverse_mass(self.m, self.inertia, self.axis(), q - np.array(self.position()))

    def apply_impulse(self, impulse: np.ndarray, q: np.ndarray) -> None:
        """Impulse J (N s) at q on the free ball: dv = J / m, d(spin) = (u x rho) . J / I."""
        self.vx += float(impulse[0]) / self.m
        self.vy += float(impulse[1]) / self.m
        self.vz += float(impulse[2]) / self.m
        rho = q - np.array(self.position())
        self.spin += float(np.cross(self.axis(), rho) @ impulse) / self.inertia

    def drift(self, dt: float, g: float) -> None:
        """Integrate the centre by dt (s, either sign) in the current string mode, with no
        event checks: rewinding to a touch inside a sub-step and replaying after it."""
        if self.taut:
            s, _ = taut_rk4_step(self.x, self.y, self.z, self.vx, self.vy, self.vz, dt, g,
                                 self.kl, self.kq)
            (self.x, self.y, self.z, self.vx, self.vy, self.vz), _ = project_taut(
                *s, self.length)
        else:
            self.x, self.y, self.z, self.vx, self.vy, self.vz = ballistic_rk4_step(
                self.x, self.y, self.z, self.vx, self.vy, self.vz, dt, g, self.kl, self.kq)

    def advance_spin(self, h: float) -> None:
        """Exact solution of spin' = -beta spin over h: angle += spin (1 - e^-bh) / b."""
        if h != self._h:
            self._h = h
            self._decay = math.exp(-self.beta * h)
            self._gain = (1.0 - self._decay) / self.beta if self.beta > 0.0 else h
        self.spin_angle += self.spin * self._gain
        self.spin *= self._decay


def _tup(a: np.ndarray) -> Vec3:
    return (float(a[0]), float(a[1]), float(a[2]))


class World:
    """The stand's physics: ``World(config, seed)``, then ``reset(trial, t0_s)`` and
    ``step``/``advance_to``; every impact is returned as an ``ImpactEvent``.

    Sub-steps of at most ``config.world.dt_max_s`` (RK4 on each ball, projection onto
    the string's sphere, exact spin decay), then contacts in this order: ball-ball,
    racket-ball, ball-target, ball-string. A detected touch is rewound (an RK4 step
    backwards) to the moment of contact estimated from the gap and the approach speed,
    resolved impulsively (``swingstrike.sim.contact``), and the rest of the sub-step is
    integrated again with the new velocities. The only randomness (per-impact scatter of
    the coefficients) comes from ``seed``, re-seeded at every reset: same seed, trial and
    racket inputs give the same trajectory bit for bit. Until the first ``reset`` both
    balls hang at rest with the nominal coefficients and no target.
    """

    def __init__(self, config: StandConfig, seed: int) -> None:
        self._config = config
        self._seed = seed
        self._g = config.world.gravity_m_s2
        self._dt_max = config.world.dt_max_s
        self._balls = (_Ball(config, 0), _Ball(config, 1))
        self._string_r = config.string_radius_m
        self._slack_speed = config.world.gravity_m_s2 * config.world.impact_duration_s
        self._rng = np.random.default_rng(seed)
        self._t = 0.0
        self._events: list[ImpactEvent] = []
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
        self._events = []
        self._rng = np.random.default_rng(self._seed)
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
        return tuple(self._events)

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
            hu, hw = racket.half_size_m
            plate_r = math.sqrt(hu * hu + hw * hw + racket.half_thickness_m ** 2)
            c = tuple(map(float, racket.centre_m))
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
        self._ball_ball(h, out)
        if plate is not None:
            for b in self._balls:
                self._racket_ball(b, plate, h, out)
        if self._standing:
            for b in self._balls:
                self._ball_target(b, h, out)
        self._ball_strings(out)

    def _integrate(self, b: _Ball, h: float, t_start: float, t_end: float,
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
            self._record(self._string_event(b, ImpactKind.STRING_SLACK, t_start, _ZERO3,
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
        self._record(self._string_event(b, ImpactKind.STRING_TAUT, t_end - back,
                                        (-j * ux, -j * uy, -j * uz), before), out)
        b.drift(back, g)

    def _string_event(self, b: _Ball, kind: ImpactKind, t: float, impulse: Vec3,
                      before: Vec3) -> ImpactEvent:
        r = math.sqrt(b.x * b.x + b.y * b.y + b.z * b.z)
        u = (b.x / r, b.y / r, b.z / r)
        s = (r - b.radius) / r
        point = (b.px + s * b.x, b.py + s * b.y, b.pz + s * b.z)
        ev = ImpactEvent(t_s=t, kind=kind, bodies=(b.string, b.name), point_m=point,
                         normal=(-u[0], -u[1], -u[2]), impulse_N_s=impulse,
                         relative_velocity_before_m_s=before,
                         relative_velocity_after_m_s=b.velocity())
        return ev

    # --- impacts -------------------------------------------------------------------------

    def _coefficients(self, restitution: float, friction: float,
                      scatter: float) -> tuple[float, float]:
        """This impact's (e, mu): the trial's values with the per-impact scatter."""
        if scatter <= 0.0:
            return restitution, friction
        e = restitution * (1.0 + scatter * float(self._rng.uniform(-1.0, 1.0)))
        mu = friction * (1.0 + scatter * float(self._rng.uniform(-1.0, 1.0)))
        return min(1.0, max(0.0, e)), max(0.0, mu)

    def _settle_string(self, b: _Ball, t: float, out: list[ImpactEvent]) -> float:
        """After an impact on taut ball b, return the string's impulse along -u (N s).

        An outward radial velocity v_r > 0 is removed by an impulsive tension m v_r. An
        inward one smaller than g * impact_duration_s is cancelled by the standing tension
        (about m g) during the contact, so the string stays taut (returned negative: less
        tension); a faster one slackens the string (0 returned, STRING_SLACK event).
        """
        if not b.taut:
            return 0.0
        r = math.sqrt(b.x * b.x + b.y * b.y + b.z * b.z)
        ux, uy, uz = b.x / r, b.y / r, b.z / r
        vr = b.vx * ux + b.vy * uy + b.vz * uz
        if vr < -self._slack_speed:
            b.taut = False
            out.append(self._string_event(b, ImpactKind.STRING_SLACK, t, _ZERO3, b.velocity()))
            return 0.0
        b.vx -= vr * ux
        b.vy -= vr * uy
        b.vz -= vr * uz
        return b.m * vr

    def _impulse(self, kind: ImpactKind, a: _Ball | None, a_name: str, b: _Ball,
                 normal: np.ndarray, point: np.ndarray, v_a_point: np.ndarray | None,
                 e: float, mu: float, out: list[ImpactEvent],
                 racket_centre_v: Vec3 = _ZERO3) -> None:
        """Resolve one contact between A (a ball, or the kinematic racket whose material
        point at the contact moves at v_a_point) and ball B, then let the strings act."""
        va = a.point_velocity(point) if a is not None else v_a_point
        assert va is not None
        v_rel = b.point_velocity(point) - va
        if float(normal @ v_rel) >= 0.0:
            return
        centres_before = (a.velocity() if a is not None else racket_centre_v, b.velocity())
        k = b.inverse_mass(point)
        if a is not None:
            k = k + a.inverse_mass(point)
        sol = solve_contact(normal, v_rel, k, e, mu)
        j = sol.impulse
        b.apply_impulse(j, point)
        if a is not None:
            a.apply_impulse(-j, point)
        slack_events: list[ImpactEvent] = []
        s_b = self._settle_string(b, self._t, slack_events)
        s_a = self._settle_string(a, self._t, slack_events) if a is not None else 0.0
        va_after = a.point_velocity(point) if a is not None else va
        v_after = b.point_velocity(point) - va_after
        ev = ImpactEvent(t_s=self._t, kind=kind, bodies=(a_name, b.name), point_m=_tup(point),
                         normal=_tup(normal), impulse_N_s=_tup(j),
                         relative_velocity_before_m_s=_tup(v_rel),
                         relative_velocity_after_m_s=_tup(v_after), restitution=e,
                         friction=mu, sliding=sol.sliding, string_impulse_N_s=(s_a, s_b),
                         centre_velocities_before_m_s=centres_before,
                         centre_velocities_after_m_s=(
                             a.velocity() if a is not None else racket_centre_v, b.velocity()))
        self._record(ev, out)
        for sev in slack_events:
            self._record(sev, out)

    def _record(self, ev: ImpactEvent, out: list[ImpactEvent]) -> None:
        out.append(ev)
        self._events.append(ev)

    def _ball_ball(self, h: float, out: list[ImpactEvent]) -> None:
        a, b = self._balls
        ax, ay, az = a.position()
        bx, by, bz = b.position()
        dx, dy, dz = bx - ax, by - ay, bz - az
        d2 = dx * dx + dy * dy + dz * dz
        rsum = a.radius + b.radius
        if d2 >= rsum * rsum:
            return
        dist = math.sqrt(d2)
        vn = ((b.vx - a.vx) * dx + (b.vy - a.vy) * dy + (b.vz - a.vz) * dz) / dist
        if vn >= 0.0:
            return
        back = min(h, (rsum - dist) / -vn)
        a.drift(-back, self._g)
        b.drift(-back, self._g)
        pa, pb = np.array(a.position()), np.array(b.position())
        n = (pb - pa) / np.linalg.norm(pb - pa)
        point = pa + a.radius * n
        trial = self._trial
        assert trial is not None
        e, mu = self._coefficients(trial.ball_restitution, trial.ball_friction,
                                   self._config.ball_contact.per_impact_scatter)
        t_end = self._t
        self._t = t_end - back
        self._impulse(ImpactKind.BALL_BALL, a, a.name, b, n, point, None, e, mu, out)
        self._t = t_end
        a.drift(back, self._g)
        b.drift(back, self._g)

    def _racket_ball(self, b: _Ball, plate: Plate, h: float, out: list[ImpactEvent]) -> None:
        px, py, pz = b.position()
        cx, cy, cz = plate.cx, plate.cy, plate.cz
        dcx, dcy, dcz = px - cx, py - cy, pz - cz
        reach = b.radius + math.sqrt(plate.reach2)
        if dcx * dcx + dcy * dcy + dcz * dcz >= reach * reach:
            return
        qx, qy, qz, sn = plate.closest_point(px, py, pz, cx, cy, cz)
        dx, dy, dz = px - qx, py - qy, pz - qz
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        gap = dist - b.radius
        if gap >= 0.0:
            return
        if dist > 1e-9:
            nx, ny, nz = dx / dist, dy / dist, dz / dist
        else:
            sg = 1.0 if sn >= 0.0 else -1.0
            nx, ny, nz = sg * plate.nx, sg * plate.ny, sg * plate.nz
        wx, wy, wz = plate.point_velocity(qx, qy, qz, cx, cy, cz)
        vn = (b.vx - wx) * nx + (b.vy - wy) * ny + (b.vz - wz) * nz
        if vn >= 0.0:
            return
        back = min(h, gap / vn)
        b.drift(-back, self._g)
        cx, cy, cz = plate.shifted(-plate.vx * back, -plate.vy * back, -plate.vz * back)
        px, py, pz = b.position()
        qx, qy, qz, sn = plate.closest_point(px, py, pz, cx, cy, cz)
        d = np.array((px - qx, py - qy, pz - qz))
        dn = float(np.linalg.norm(d))
        n = d / dn if dn > 1e-9 else np.array((nx, ny, nz))
        point = np.array((qx, qy, qz))
        v_plate = np.array(plate.point_velocity(qx, qy, qz, cx, cy, cz))
        trial = self._trial
        assert trial is not None
        e, mu = self._coefficients(trial.racket_restitution, trial.racket_friction,
                                   self._config.racket_contact.per_impact_scatter)
        t_end = self._t
        self._t = t_end - back
        self._impulse(ImpactKind.RACKET_BALL, None, "racket", b, n, point, v_plate, e, mu, out,
                      (plate.vx, plate.vy, plate.vz))
        self._t = t_end
        b.drift(back, self._g)

    def _ball_target(self, b: _Ball, h: float, out: list[ImpactEvent]) -> None:
        target = self._target
        assert target is not None
        cfg = self._config.target
        px, py, pz = b.position()
        z0, z1 = cfg.base_z_m, cfg.base_z_m + cfg.height_m
        qz = z0 if pz < z0 else (z1 if pz > z1 else pz)
        dx, dy, dz = px - target[0], py - target[1], pz - qz
        reach = b.radius + cfg.radius_m
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= reach * reach:
            return
        dist = math.sqrt(d2)
        vn = (b.vx * dx + b.vy * dy + b.vz * dz) / dist
        if vn >= 0.0:
            return
        back = min(h, (reach - dist) / -vn)
        b.drift(-back, self._g)
        px, py, pz = b.position()
        qz = z0 if pz < z0 else (z1 if pz > z1 else pz)
        d = np.array((px - target[0], py - target[1], pz - qz))
        n = d / np.linalg.norm(d)
        before = b.velocity()
        v = np.array(before)
        vn = float(v @ n)
        e = cfg.restitution
        j_fixed = -(1.0 + e) * vn * b.m  # what a fixed target would take
        knocked = j_fixed >= cfg.knock_impulse_N_s
        jn = -(1.0 + e) * vn / (1.0 / b.m + 1.0 / cfg.mass_kg) if knocked else j_fixed
        t_event = self._t - back
        point = np.array((target[0], target[1], qz)) + cfg.radius_m * n
        impulse = jn * n
        b.apply_impulse(impulse, point)
        if knocked:
            self._standing = False
            self._knocked_t = t_event
        slack_events: list[ImpactEvent] = []
        s_b = self._settle_string(b, t_event, slack_events)
        ev = ImpactEvent(t_s=t_event, kind=ImpactKind.BALL_TARGET, bodies=("target", b.name),
                         point_m=_tup(point), normal=_tup(n), impulse_N_s=_tup(impulse),
                         relative_velocity_before_m_s=_tup(v),
                         relative_velocity_after_m_s=b.velocity(), restitution=e,
                         friction=0.0, knocked_down=knocked, string_impulse_N_s=(0.0, s_b),
                         centre_velocities_before_m_s=(_ZERO3, before),
                         centre_velocities_after_m_s=(_ZERO3, b.velocity()))
        self._record(ev, out)
        for sev in slack_events:
            self._record(sev, out)
        b.drift(back, self._g)

    def _ball_strings(self, out: list[ImpactEvent]) -> None:
        rs = self._string_r
        for bi, bj in (self._balls, self._balls[::-1]):
            px, py, pz = bi.position()
            qx, qy, qz = bj.position()
            hx, hy = px - qx, py - qy
            reach = math.sqrt(bj.x * bj.x + bj.y * bj.y) + bi.radius + rs
            if hx * hx + hy * hy > reach * reach:
                bi.touching_string = False
                continue
            rj = math.sqrt(bj.x * bj.x + bj.y * bj.y + bj.z * bj.z)
            s = (rj - bj.radius) / rj  # the string ends at the top of its ball
            cx, cy, cz, frac = closest_on_segment(px, py, pz, bj.px, bj.py, bj.pz,
                                                  bj.px + s * bj.x, bj.py + s * bj.y,
                                                  bj.pz + s * bj.z)
            dx, dy, dz = px - cx, py - cy, pz - cz
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            touching = dist < bi.radius + rs
            if touching and not bi.touching_string:
                f = frac * s
                sv = (bj.vx * f, bj.vy * f, bj.vz * f)
                n = (dx / dist, dy / dist, dz / dist) if dist > 0.0 else (0.0, 0.0, 1.0)
                rel = (bi.vx - sv[0], bi.vy - sv[1], bi.vz - sv[2])
                ev = ImpactEvent(t_s=self._t, kind=ImpactKind.BALL_STRING,
                                 bodies=(bj.string, bi.name), point_m=(cx, cy, cz), normal=n,
                                 impulse_N_s=_ZERO3, relative_velocity_before_m_s=rel,
                                 relative_velocity_after_m_s=rel)
                self._record(ev, out)
            bi.touching_string = touching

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
                          events=tuple(self._events))
