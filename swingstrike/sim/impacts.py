"""The impacts of the simulated stand: ball-ball, racket-ball, ball-target, ball-string."""

from __future__ import annotations

import math

import numpy as np

from swingstrike.sim.ball import ZERO3, Ball, as_vec3, string_event
from swingstrike.sim.config import StandConfig, Vec3
from swingstrike.sim.contact import closest_on_segment, solve_contact
from swingstrike.sim.events import ImpactEvent, ImpactKind
from swingstrike.sim.racket import Plate
from swingstrike.sim.trial import TrialParams


class Impacts:
    """Detects and resolves the contacts at the end of a sub-step, and keeps the events.

    A detected touch is rewound (an RK4 step backwards) to the moment of contact estimated
    from the gap and the approach speed, resolved impulsively (``swingstrike.sim.contact``),
    and the rest of the sub-step is integrated again with the new velocities. The only
    randomness (per-impact scatter of the coefficients) comes from ``seed``, re-seeded at
    every :meth:`reset`.
    """

    def __init__(self, config: StandConfig, seed: int) -> None:
        self._config = config
        self._seed = seed
        self._g = config.world.gravity_m_s2
        self._string_r = config.string_radius_m
        self._slack_speed = config.world.gravity_m_s2 * config.world.impact_duration_s
        self._rng = np.random.default_rng(seed)
        self.events: list[ImpactEvent] = []   # every event since the last reset

    def reset(self) -> None:
        """Forget the events and re-seed the scatter (a new trial)."""
        self.events = []
        self._rng = np.random.default_rng(self._seed)

    def coefficients(self, restitution: float, friction: float,
                      scatter: float) -> tuple[float, float]:
        """This impact's (e, mu): the trial's values with the per-impact scatter."""
        if scatter <= 0.0:
            return restitution, friction
        e = restitution * (1.0 + scatter * float(self._rng.uniform(-1.0, 1.0)))
        mu = friction * (1.0 + scatter * float(self._rng.uniform(-1.0, 1.0)))
        return min(1.0, max(0.0, e)), max(0.0, mu)

    def settle_string(self, b: Ball, t: float, out: list[ImpactEvent]) -> float:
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
            out.append(string_event(b, ImpactKind.STRING_SLACK, t, ZERO3, b.velocity()))
            return 0.0
        b.vx -= vr * ux
        b.vy -= vr * uy
        b.vz -= vr * uz
        return b.m * vr

    def impulse(self, kind: ImpactKind, a: Ball | None, a_name: str, b: Ball,
                normal: np.ndarray, point: np.ndarray, v_a_point: np.ndarray | None,
                e: float, mu: float, t_s: float, out: list[ImpactEvent],
                racket_centre_v: Vec3 = ZERO3) -> None:
        """Resolve one contact at ``t_s`` between A (a ball, or the kinematic racket whose
        material point at the contact moves at v_a_point) and ball B, then let the strings
        act."""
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
        s_b = self.settle_string(b, t_s, slack_events)
        s_a = self.settle_string(a, t_s, slack_events) if a is not None else 0.0
        va_after = a.point_velocity(point) if a is not None else va
        v_after = b.point_velocity(point) - va_after
        ev = ImpactEvent(t_s=t_s, kind=kind, bodies=(a_name, b.name), point_m=as_vec3(point),
                         normal=as_vec3(normal), impulse_N_s=as_vec3(j),
                         relative_velocity_before_m_s=as_vec3(v_rel),
                         relative_velocity_after_m_s=as_vec3(v_after), restitution=e,
                         friction=mu, sliding=sol.sliding, string_impulse_N_s=(s_a, s_b),
                         centre_velocities_before_m_s=centres_before,
                         centre_velocities_after_m_s=(
                             a.velocity() if a is not None else racket_centre_v, b.velocity()))
        self.record(ev, out)
        for sev in slack_events:
            self.record(sev, out)

    def record(self, ev: ImpactEvent, out: list[ImpactEvent]) -> None:
        out.append(ev)
        self.events.append(ev)

    def ball_ball(self, balls: tuple[Ball, Ball], trial: TrialParams, t_s: float, h: float,
                  out: list[ImpactEvent]) -> None:
        """The two balls touching at the end of a sub-step of h s ending at t_s."""
        a, b = balls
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
        e, mu = self.coefficients(trial.ball_restitution, trial.ball_friction,
                                  self._config.ball_contact.per_impact_scatter)
        self.impulse(ImpactKind.BALL_BALL, a, a.name, b, n, point, None, e, mu, t_s - back, out)
        a.drift(back, self._g)
        b.drift(back, self._g)

    def racket_ball(self, b: Ball, plate: Plate, trial: TrialParams, t_s: float, h: float,
                    out: list[ImpactEvent]) -> None:
        """Ball b touching the racket's plate at the end of a sub-step of h s ending at t_s."""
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
        e, mu = self.coefficients(trial.racket_restitution, trial.racket_friction,
                                  self._config.racket_contact.per_impact_scatter)
        self.impulse(ImpactKind.RACKET_BALL, None, "racket", b, n, point, v_plate, e, mu,
                     t_s - back, out, (plate.vx, plate.vy, plate.vz))
        b.drift(back, self._g)

    def ball_target(self, b: Ball, target: Vec3, t_s: float, h: float,
                    out: list[ImpactEvent]) -> float | None:
        """Ball b touching the standing target (axis point ``target``) at the end of a
        sub-step of h s ending at t_s; the time it was knocked down (s), else None."""
        cfg = self._config.target
        px, py, pz = b.position()
        z0, z1 = cfg.base_z_m, cfg.base_z_m + cfg.height_m
        qz = z0 if pz < z0 else (z1 if pz > z1 else pz)
        dx, dy, dz = px - target[0], py - target[1], pz - qz
        reach = b.radius + cfg.radius_m
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= reach * reach:
            return None
        dist = math.sqrt(d2)
        vn = (b.vx * dx + b.vy * dy + b.vz * dz) / dist
        if vn >= 0.0:
            return None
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
        t_event = t_s - back
        point = np.array((target[0], target[1], qz)) + cfg.radius_m * n
        impulse = jn * n
        b.apply_impulse(impulse, point)
        slack_events: list[ImpactEvent] = []
        s_b = self.settle_string(b, t_event, slack_events)
        ev = ImpactEvent(t_s=t_event, kind=ImpactKind.BALL_TARGET, bodies=("target", b.name),
                         point_m=as_vec3(point), normal=as_vec3(n), impulse_N_s=as_vec3(impulse),
                         relative_velocity_before_m_s=as_vec3(v),
                         relative_velocity_after_m_s=b.velocity(), restitution=e,
                         friction=0.0, knocked_down=knocked, string_impulse_N_s=(0.0, s_b),
                         centre_velocities_before_m_s=(ZERO3, before),
                         centre_velocities_after_m_s=(ZERO3, b.velocity()))
        self.record(ev, out)
        for sev in slack_events:
            self.record(sev, out)
        b.drift(back, self._g)
        return t_event if knocked else None

    def ball_strings(self, balls: tuple[Ball, Ball], t_s: float,
                     out: list[ImpactEvent]) -> None:
        """Each ball starting to touch the other ball's string at t_s (an event, no impulse)."""
        rs = self._string_r
        for bi, bj in (balls, balls[::-1]):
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
                ev = ImpactEvent(t_s=t_s, kind=ImpactKind.BALL_STRING,
                                 bodies=(bj.string, bi.name), point_m=(cx, cy, cz), normal=n,
                                 impulse_N_s=ZERO3, relative_velocity_before_m_s=rel,
                                 relative_velocity_after_m_s=rel)
                self.record(ev, out)
            bi.touching_string = touching
