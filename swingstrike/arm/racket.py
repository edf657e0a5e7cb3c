"""The racket's state at one instant: the plate's pose, twist and size (the one racket state).

The arm model fills it from the joints (``Puma560.racket_state``), the arm driver reports
it, and the simulated world takes it as the moving plate it collides balls with
(``swingstrike.sim.racket.Plate`` is its inner-loop float form).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

FloatArray = np.ndarray


@dataclass(frozen=True, eq=False)
class RacketState:
    """The racket plate at one instant.

    ``position_m``: the centre of the striking face (m); ``rotation``: 3x3, columns the
    racket frame's x, y, z axes, z being the face's unit normal and x the axis along which
    ``plate_half_size_m[0]`` is measured (``plate_half_size_m[1]`` along y);
    ``plate_half_thickness_m`` along the normal. ``velocity_m_s`` is the face centre's
    velocity and ``angular_velocity_rad_s`` the plate's, so a point q of the plate moves
    at v + w x (q - position). All in one frame, the stand's unless the arm model was asked
    for its base frame. The plate is kinematic: the position-controlled arm is infinitely
    stiff for the ball.
    """

    position_m: FloatArray
    rotation: FloatArray
    velocity_m_s: FloatArray
    angular_velocity_rad_s: FloatArray
    plate_half_size_m: tuple[float, ...]
    plate_half_thickness_m: float

    @property
    def normal(self) -> FloatArray:
        """Unit plate normal (racket z axis)."""
        return self.rotation[:, 2].copy()

    @property
    def axis_u(self) -> FloatArray:
        """The plate's first in-plane axis (racket x axis), along ``plate_half_size_m[0]``."""
        return self.rotation[:, 0].copy()

    @classmethod
    def plate(cls, centre_m: Sequence[float], normal: Sequence[float],
              half_size_m: Sequence[float], half_thickness_m: float,
              axis_u: Sequence[float] = (1.0, 0.0, 0.0),
              velocity_m_s: Sequence[float] = (0.0, 0.0, 0.0),
              angular_velocity_rad_s: Sequence[float] = (0.0, 0.0, 0.0)) -> RacketState:
        """A plate given by its centre, face normal and an in-plane axis (``axis_u`` is made
        orthogonal to the normal); ValueError for a zero normal or an axis along it."""
        n = np.asarray(normal, dtype=float)
        nn = float(np.linalg.norm(n))
        if not nn > 0.0:
            raise ValueError("RacketState.plate: the normal must be a non-zero vector")
        n = n / nn
        u = np.asarray(axis_u, dtype=float)
        u = u - float(u @ n) * n
        un = float(np.linalg.norm(u))
        if not un > 1e-9:
            raise ValueError("RacketState.plate: axis_u must not be parallel to the normal")
        u = u / un
        return cls(position_m=np.asarray(centre_m, dtype=float),
                   rotation=np.column_stack((u, np.cross(n, u), n)),
                   velocity_m_s=np.asarray(velocity_m_s, dtype=float),
                   angular_velocity_rad_s=np.asarray(angular_velocity_rad_s, dtype=float),
                   plate_half_size_m=tuple(float(h) for h in half_size_m),
                   plate_half_thickness_m=float(half_thickness_m))
