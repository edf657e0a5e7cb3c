"""Synthetic ball motion for tracker tests and benches: spheres on ellipses, no physics engine."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from swingstrike.sim.camera import Camera

G_M_S2 = 9.81
PIVOT_Z_M = 2.40
STRING_LENGTH_M = 2.20
REST_M = ((-0.25, 0.0, 0.20), (0.25, 0.0, 0.20))   # ball 1 (index 0), ball 2


@dataclass(frozen=True)
class Orbit:
    """A ball centre moving on an ellipse around its rest point, kept on its string's sphere.

    dx = a cos(w t + phase), dy = b sin(w t + phase) (horizontal deflection from the rest
    point), z = pivot_z - sqrt(l^2 - dx^2 - dy^2); w = sqrt(g / l) ~ 2.11 rad/s, so the
    speed peaks at w max(a, b) (about 1 m/s for a 0.47 m swing). Not the pendulum's
    dynamics: just a smooth, realistic path for the camera.
    """

    rest_m: tuple[float, float, float]
    semi_axes_m: tuple[float, float]
    phase_rad: float = 0.0
    omega_rad_s: float = math.sqrt(G_M_S2 / STRING_LENGTH_M)
    string_length_m: float = STRING_LENGTH_M
    pivot_z_m: float = PIVOT_Z_M

    def centre_m(self, t_s: float) -> tuple[float, float, float]:
        """Ball centre (x, y, z) m at time t_s."""
        wt = self.omega_rad_s * t_s + self.phase_rad
        dx = self.semi_axes_m[0] * math.cos(wt)
        dy = self.semi_axes_m[1] * math.sin(wt)
        z = self.pivot_z_m - math.sqrt(self.string_length_m ** 2 - dx * dx - dy * dy)
        return self.rest_m[0] + dx, self.rest_m[1] + dy, z

    def max_speed_m_s(self) -> float:
        """Peak horizontal speed, m/s."""
        return self.omega_rad_s * max(self.semi_axes_m)

    @property
    def pivot_m(self) -> tuple[float, float, float]:
        """The suspension point above the rest position."""
        return self.rest_m[0], self.rest_m[1], self.pivot_z_m


def default_orbits(amplitude_m: float = 0.30) -> tuple[Orbit, Orbit]:
    """Two balls on ellipses around the stand's rest points; ball 1 swings ``amplitude_m`` along x.

    Ball 2's ellipse (0.22 a x 0.55 a) and the phases keep the balls at least 0.2 m apart
    for a = 0.45 m (their images never merge).
    """
    return (Orbit(REST_M[0], (amplitude_m, amplitude_m / 3.0), 0.3),
            Orbit(REST_M[1], (0.22 * amplitude_m, 0.55 * amplitude_m), 1.0))


def centres_at(orbits: Sequence[Orbit], t_s: float) -> np.ndarray:
    """All balls' centres (n_balls, 3) m at t_s."""
    return np.array([o.centre_m(t_s) for o in orbits])


def fields(camera: Camera, orbits: Sequence[Orbit], n_fields: int, rng: np.random.Generator,
           t0_s: float = 0.0,
           strings: bool = False) -> Iterator[tuple[float, np.ndarray, np.ndarray]]:
    """Rendered fields at the camera's rate: (t_s, image, projected true centres (n_balls, 2) px).

    Each field is exposed over ``camera.exposure_s`` around its stamp (with the camera's
    timestamp jitter); the truth is the projection of the centres at the stamp.
    """
    pivots = np.array([o.pivot_m for o in orbits]) if strings else None
    for k in range(n_fields):
        t = t0_s + k * camera.field_period_s
        image = camera.capture(t, lambda s: centres_at(orbits, s), rng, pivots)
        yield t, image, camera.project(centres_at(orbits, t))
