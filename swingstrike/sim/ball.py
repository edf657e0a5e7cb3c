"""One ball on its string: its constants, state and the moves of its centre and spin."""

from __future__ import annotations

import math

import numpy as np

from swingstrike.sim.config import StandConfig, Vec3
from swingstrike.sim.contact import ball_inverse_mass
from swingstrike.sim.events import ImpactEvent, ImpactKind
from swingstrike.sim.pendulum import ballistic_rk4_step, project_taut, taut_rk4_step

ZERO3: Vec3 = (0.0, 0.0, 0.0)


class Ball:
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


def string_event(b: Ball, kind: ImpactKind, t: float, impulse: Vec3, before: Vec3) -> ImpactEvent:
    """The event of ball b's string going slack or taut at t (s): at the top of the ball."""
    r = math.sqrt(b.x * b.x + b.y * b.y + b.z * b.z)
    u = (b.x / r, b.y / r, b.z / r)
    s = (r - b.radius) / r
    point = (b.px + s * b.x, b.py + s * b.y, b.pz + s * b.z)
    ev = ImpactEvent(t_s=t, kind=kind, bodies=(b.string, b.name), point_m=point,
                     normal=(-u[0], -u[1], -u[2]), impulse_N_s=impulse,
                     relative_velocity_before_m_s=before,
                     relative_velocity_after_m_s=b.velocity())
    return ev


def as_vec3(a: np.ndarray) -> Vec3:
    """A 3-vector as plain floats."""
    return (float(a[0]), float(a[1]), float(a[2]))
