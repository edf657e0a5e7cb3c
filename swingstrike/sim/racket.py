"""The racket as the sim sees it: the arm's RacketState as a plate in plain floats."""

from __future__ import annotations

import math
from swingstrike.arm.racket import RacketState


def _rotate(vx: float, vy: float, vz: float, ax: float, ay: float, az: float,
            angle: float) -> tuple[float, float, float]:
    """Rodrigues: rotate v by ``angle`` (rad) about the unit axis a."""
    c = math.cos(angle)
    s = math.sin(angle)
    d = (ax * vx + ay * vy + az * vz) * (1.0 - c)
    return (vx * c + (ay * vz - az * vy) * s + ax * d,
            vy * c + (az * vx - ax * vz) * s + ay * d,
            vz * c + (ax * vy - ay * vx) * s + az * d)


class Plate:
    """A RacketState in plain floats, optionally moved rigidly ahead by ``dt_s``
    (centre + v dt, axes rotated by |w| dt about w): the sim's inner-loop form."""

    __slots__ = ("cx", "cy", "cz", "nx", "ny", "nz", "ux", "uy", "uz", "wx", "wy", "wz",
                 "hu", "hw", "hn", "vx", "vy", "vz", "ox", "oy", "oz", "reach2")

    def __init__(self, racket: RacketState, dt_s: float = 0.0) -> None:
        c, n, u = racket.position_m, racket.rotation[:, 2], racket.rotation[:, 0]
        v, o = racket.velocity_m_s, racket.angular_velocity_rad_s
        vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
        ox, oy, oz = float(o[0]), float(o[1]), float(o[2])
        nx, ny, nz = float(n[0]), float(n[1]), float(n[2])
        ux, uy, uz = float(u[0]), float(u[1]), float(u[2])
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        if not nn > 0.0:
            raise ValueError("RacketState.normal must be a non-zero vector")
        nx, ny, nz = nx / nn, ny / nn, nz / nn
        d = ux * nx + uy * ny + uz * nz
        ux, uy, uz = ux - d * nx, uy - d * ny, uz - d * nz
        un = math.sqrt(ux * ux + uy * uy + uz * uz)
        if not un > 1e-9:
            raise ValueError("RacketState.axis_u must not be parallel to the normal")
        ux, uy, uz = ux / un, uy / un, uz / un
        cx, cy, cz = float(c[0]), float(c[1]), float(c[2])
        if dt_s != 0.0:
            cx, cy, cz = cx + vx * dt_s, cy + vy * dt_s, cz + vz * dt_s
            om = math.sqrt(ox * ox + oy * oy + oz * oz)
            if om > 0.0:
                ax, ay, az = ox / om, oy / om, oz / om
                nx, ny, nz = _rotate(nx, ny, nz, ax, ay, az, om * dt_s)
                ux, uy, uz = _rotate(ux, uy, uz, ax, ay, az, om * dt_s)
        self.cx, self.cy, self.cz = cx, cy, cz
        self.nx, self.ny, self.nz = nx, ny, nz
        self.ux, self.uy, self.uz = ux, uy, uz
        self.wx, self.wy, self.wz = ny * uz - nz * uy, nz * ux - nx * uz, nx * uy - ny * ux
        self.hu, self.hw = float(racket.plate_half_size_m[0]), float(racket.plate_half_size_m[1])
        self.hn = float(racket.plate_half_thickness_m)
        self.vx, self.vy, self.vz = vx, vy, vz
        self.ox, self.oy, self.oz = ox, oy, oz
        self.reach2 = self.hu * self.hu + self.hw * self.hw + self.hn * self.hn

    def shifted(self, dx: float, dy: float, dz: float) -> tuple[float, float, float]:
        """Centre moved by (dx, dy, dz) (used to rewind the plate to a touch time)."""
        return self.cx + dx, self.cy + dy, self.cz + dz

    def closest_point(self, px: float, py: float, pz: float,
                      cx: float, cy: float, cz: float) -> tuple[float, float, float, float]:
        """Closest point q of the plate box (centred at c) to p, and the signed
        normal-axis coordinate of p (which face it is on)."""
        dx, dy, dz = px - cx, py - cy, pz - cz
        su = dx * self.ux + dy * self.uy + dz * self.uz
        sw = dx * self.wx + dy * self.wy + dz * self.wz
        sn = dx * self.nx + dy * self.ny + dz * self.nz
        su = -self.hu if su < -self.hu else (self.hu if su > self.hu else su)
        sw = -self.hw if sw < -self.hw else (self.hw if sw > self.hw else sw)
        sc = -self.hn if sn < -self.hn else (self.hn if sn > self.hn else sn)
        return (cx + su * self.ux + sw * self.wx + sc * self.nx,
                cy + su * self.uy + sw * self.wy + sc * self.ny,
                cz + su * self.uz + sw * self.wz + sc * self.nz, sn)

    def point_velocity(self, qx: float, qy: float, qz: float,
                       cx: float, cy: float, cz: float) -> tuple[float, float, float]:
        """Velocity (m/s) of the plate's material point q: v + w x (q - c)."""
        rx, ry, rz = qx - cx, qy - cy, qz - cz
        return (self.vx + self.oy * rz - self.oz * ry,
                self.vy + self.oz * rx - self.ox * rz,
                self.vz + self.ox * ry - self.oy * rx)
