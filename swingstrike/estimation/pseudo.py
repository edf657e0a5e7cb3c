"""Pixel <-> pseudo-measurement map of the paper's (4.1), with a perspective correction."""

from __future__ import annotations

from dataclasses import dataclass
from math import atan2, cos, hypot, sin, sqrt

import numpy as np

from swingstrike.camera_model import CameraGeometry


@dataclass(frozen=True)
class BallCalibration:
    """Everything the estimator knows about one ball (paper sections 4.1 and 7).

    a_mm, b_mm: image (x', y') of the ball's rest position, image-plane mm.
    k_m_per_mm: stand metres per image millimetre at the rest plane (about 0.197).
    phi_rad: rotation of the image axes relative to the stand axes, as in (4.1).
    string_length_m: l, pivot to ball centre.
    rest_x_m, rest_y_m: the rest position in the stand frame.
    alpha_per_s: linear damping alpha of (3) (about 0.005 1/s).
    omega_rad_s: small-amplitude damped frequency omega = sqrt(g/l - alpha^2) (about 2.1).
    depth_m: vertical distance from the camera's optical centre down to the rest
      position (D0, 2.20 m on the default stand); used only by the perspective correction.
    quad_drag_per_m: beta of the quadratic air drag -beta |v| v per unit mass (1/m),
      rho Cd A / (2 m): about 0.02 for a tennis ball (0: linear drag only, as the paper);
      used by the nonlinear model. alpha is then the linear part alone (see calibrate).
    """

    a_mm: float
    b_mm: float
    k_m_per_mm: float
    phi_rad: float
    string_length_m: float
    rest_x_m: float
    rest_y_m: float
    alpha_per_s: float
    omega_rad_s: float
    depth_m: float = 2.20
    quad_drag_per_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("a_mm", "b_mm", "k_m_per_mm", "phi_rad", "string_length_m", "rest_x_m",
                     "rest_y_m", "alpha_per_s", "omega_rad_s", "depth_m", "quad_drag_per_m"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise ValueError(f"BallCalibration.{name} must be finite, got {v!r}")
        for name in ("k_m_per_mm", "string_length_m", "omega_rad_s", "depth_m"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"BallCalibration.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("alpha_per_s", "quad_drag_per_m"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"BallCalibration.{name} must be >= 0, "
                                 f"got {getattr(self, name)!r}")


@dataclass(frozen=True)
class PseudoConfig:
    """Options of the pseudo-measurement map.

    perspective: False is the paper's linear (4.1). True corrects for the ball rising on
    its sphere (closer to the camera, so imaged further from the axis); see
    :meth:`PseudoMap.deflection`.
    iterations: Newton iterations of the correction (quadratic convergence: 3 reach
    1e-12 m at 75 cm deflection).
    """

    perspective: bool = True
    iterations: int = 3


class PseudoMap:
    """The map between a ball's pixel centre and its pseudo-measurement (deflection dx, dy in m).

    Linear map (4.1), with (x', y') the image-plane mm of the pixel:

        dx = k [ (x' - a) cos phi + (y' - b) sin phi ]
        dy = k [-(x' - a) sin phi + (y' - b) cos phi ]

    It assumes the ball stays at the rest depth D0. On its sphere the ball rises by
    dz = l - sqrt(l^2 - dx^2 - dy^2) and is imaged at depth D0 - dz, so a pinhole camera
    looking straight down images the horizontal position relative to the optical axis,
    r + d (r = rest - axis), scaled by D0 / (D0 - dz). The perspective-corrected map
    undoes that:

        q = r + d_lin                                  (what the linear map believes)
        d = q s - r,   s = 1 - dz(d) / D0,   dz(d) = l - sqrt(l^2 - |d|^2)

    a fixed point in the single scale factor s, solved by Newton's method on
    f(s) = s - 1 + (l - sqrt(l^2 - |q s - r|^2)) / D0 from s = 1
    (f'(s) = 1 + q.(q s - r) / (D0 sqrt(l^2 - |q s - r|^2))): quadratic convergence, 3
    iterations reach 1e-12 m. At 50 cm deflection dz/D0 = 2.6%: the linear map is wrong by
    2.6% of |r + d|, up to 2 cm.
    """

    def __init__(self, calibration: BallCalibration, camera: CameraGeometry | None = None,
                 config: PseudoConfig | None = None) -> None:
        self.calibration = calibration
        self.camera = camera or CameraGeometry.packaged()
        self.config = config or PseudoConfig()
        c = calibration
        self._k = c.k_m_per_mm
        self._cos = cos(c.phi_rad)
        self._sin = sin(c.phi_rad)
        self._a = c.a_mm
        self._b = c.b_mm
        self._rx = c.rest_x_m - self.camera.axis_x_m
        self._ry = c.rest_y_m - self.camera.axis_y_m
        self._l = c.string_length_m
        self._l2 = c.string_length_m ** 2
        self._inv_d0 = 1.0 / c.depth_m
        self._persp = self.config.perspective
        self._iters = self.config.iterations

    # ---- scalar paths (tracker and estimator hot paths) -------------------------------

    def image_mm(self, col_px: float, row_px: float) -> tuple[float, float]:
        """Image-plane mm of pixel centre (col, row): x' = (col - W/2) sp, y' = -(row - H/2) sp."""
        return self.camera.image_plane_mm(col_px, row_px)

    def pixel_of_image_mm(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """Pixel centre (col, row) of image-plane mm (x', y'); inverse of :meth:`image_mm`."""
        return self.camera.pixel_of_image_plane(x_mm, y_mm)

    def deflection_of_image_mm(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """Pseudo-measurement (dx, dy) m of image point (x', y') mm: (4.1), then perspective."""
        ex = x_mm - self._a
        ey = y_mm - self._b
        k = self._k
        dx = k * (ex * self._cos + ey * self._sin)
        dy = k * (-ex * self._sin + ey * self._cos)
        if not self._persp:
            return dx, dy
        rx, ry = self._rx, self._ry
        qx = rx + dx
        qy = ry + dy
        l, l2, inv_d0 = self._l, self._l2, self._inv_d0
        s = 1.0
        for _ in range(self._iters):
            rho2 = dx * dx + dy * dy
            if rho2 >= l2:
                rho2 = 0.999999 * l2
            zr = sqrt(l2 - rho2)
            f = s - 1.0 + (l - zr) * inv_d0
            s -= f / (1.0 + (qx * dx + qy * dy) * inv_d0 / zr)
            dx = qx * s - rx
            dy = qy * s - ry
        return dx, dy

    def deflection(self, col_px: float, row_px: float) -> tuple[float, float]:
        """Pseudo-measurement (dx, dy) m (deflection from rest) of a ball centre (col, row) px."""
        x_mm, y_mm = self.image_mm(col_px, row_px)
        return self.deflection_of_image_mm(x_mm, y_mm)

    def image_mm_of_deflection(self, dx_m: float, dy_m: float) -> tuple[float, float]:
        """Image point (x', y') mm of a ball at deflection (dx, dy) m on its sphere (closed form).

        Linear: (x' - a, y' - b) = R(phi) (dx, dy) / k. Perspective: the linear map applied
        to q - r with q = (r + d) / (1 - dz / D0).
        """
        if self._persp:
            rho2 = dx_m * dx_m + dy_m * dy_m
            if rho2 >= self._l2:
                rho2 = 0.999999 * self._l2
            s = 1.0 / (1.0 - (self._l - sqrt(self._l2 - rho2)) * self._inv_d0)
            dx_m = (self._rx + dx_m) * s - self._rx
            dy_m = (self._ry + dy_m) * s - self._ry
        inv_k = 1.0 / self._k
        return (self._a + inv_k * (dx_m * self._cos - dy_m * self._sin),
                self._b + inv_k * (dx_m * self._sin + dy_m * self._cos))

    def pixel(self, dx_m: float, dy_m: float) -> tuple[float, float]:
        """Pixel centre (col, row) where a ball at deflection (dx, dy) m is seen (for windows)."""
        x_mm, y_mm = self.image_mm_of_deflection(dx_m, dy_m)
        return self.pixel_of_image_mm(x_mm, y_mm)

    def position(self, col_px: float, row_px: float) -> tuple[float, float]:
        """Absolute stand-frame (x, y) m of a ball centre (col, row): rest position + deflection."""
        dx, dy = self.deflection(col_px, row_px)
        return self.calibration.rest_x_m + dx, self.calibration.rest_y_m + dy

    # ---- array paths (tools, tests, calibration) --------------------------------------

    def deflections(self, col_px: np.ndarray, row_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`deflection`: arrays of col, row px -> arrays dx, dy m."""
        x_mm, y_mm = self.camera.image_plane_mm(np.asarray(col_px, dtype=float),
                                                np.asarray(row_px, dtype=float))
        ex = x_mm - self._a
        ey = y_mm - self._b
        dx = self._k * (ex * self._cos + ey * self._sin)
        dy = self._k * (-ex * self._sin + ey * self._cos)
        if self._persp:
            qx = self._rx + dx
            qy = self._ry + dy
            s = np.ones_like(dx)
            for _ in range(self._iters):
                rho2 = np.minimum(dx * dx + dy * dy, 0.999999 * self._l2)
                zr = np.sqrt(self._l2 - rho2)
                f = s - 1.0 + (self._l - zr) * self._inv_d0
                s = s - f / (1.0 + (qx * dx + qy * dy) * self._inv_d0 / zr)
                dx = qx * s - self._rx
                dy = qy * s - self._ry
        return dx, dy

    def pixels(self, dx_m: np.ndarray, dy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`pixel`: arrays dx, dy m -> arrays col, row px."""
        dx = np.asarray(dx_m, dtype=float)
        dy = np.asarray(dy_m, dtype=float)
        if self._persp:
            rho2 = np.minimum(dx * dx + dy * dy, 0.999999 * self._l2)
            s = 1.0 / (1.0 - (self._l - np.sqrt(self._l2 - rho2)) * self._inv_d0)
            dx = (self._rx + dx) * s - self._rx
            dy = (self._ry + dy) * s - self._ry
        x_mm = self._a + (dx * self._cos - dy * self._sin) / self._k
        y_mm = self._b + (dx * self._sin + dy * self._cos) / self._k
        return self.camera.pixel_of_image_plane(x_mm, y_mm)


def k_phi_from_rest_images(a1_mm: float, b1_mm: float, a2_mm: float, b2_mm: float,
                           distance_m: float) -> tuple[float, float]:
    """k (m per image mm) and phi (rad) from the images of two rest positions D apart.

    The stand vector from ball 1's rest position to ball 2's is (D, 0) (the stand x axis
    is defined along it). By (4.1), (D, 0) = k R(-phi) s with s = (a2 - a1, b2 - b1), so
    k = D / |s| and phi = atan2(s_y, s_x).
    """
    sx = a2_mm - a1_mm
    sy = b2_mm - b1_mm
    sep = hypot(sx, sy)
    if not sep > 0.0:
        raise ValueError("the two rest images coincide: cannot determine k and phi")
    return distance_m / sep, atan2(sy, sx)
