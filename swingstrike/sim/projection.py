"""The simulated camera's exact pinhole projection: stand points (m) to pixel positions (px)."""

from __future__ import annotations

import math

import numpy as np

from swingstrike.sim import render_kernels


class PinholeProjection:
    """An exact pinhole above the stand, looking down (docs/conventions.md).

    Camera frame: x_c along increasing col, y_c along increasing row, z_c along the
    optical axis (down). With no yaw or tilt x_c = +x, y_c = -y, z_c = -z of the stand
    (a non-reflecting mounting: stand +x to increasing col, +y to decreasing row). A
    stand point p has camera coordinates p_c = R^T (p - C) (C = optical centre, R's
    columns = the camera axes in the stand frame, :func:`camera_rotation`) and the exact
    pinhole image

        col = W/2 + o_c + (f/sp) x_c / z_c,   row = H/2 + o_r + (f/sp) y_c / z_c

    in the pixel convention of docs/conventions.md (pixel (c, r) covers [c, c+1) x
    [r, r+1); o = the principal offset). ``axis_px`` is (W/2 + o_c, H/2 + o_r), where the
    optical axis meets the field; ``focal_px`` is f/sp; ``ball_radius_m`` the radius of the
    balls whose image radii :meth:`image_of` gives.
    """

    def __init__(self, optical_centre_m: tuple[float, float, float], yaw_rad: float,
                 tilt_rad: tuple[float, float], focal_px: float, axis_px: tuple[float, float],
                 ball_radius_m: float) -> None:
        self.focal_px = focal_px
        self.axis_px = axis_px
        self.ball_radius_m = ball_radius_m
        self.centre_m = np.asarray(optical_centre_m, dtype=np.float64)
        self.rotation = camera_rotation(yaw_rad, tilt_rad)
        # plain-float copies for :meth:`camera_point` (a handful of 3-vectors per string)
        self._centre_f = tuple(map(float, self.centre_m))
        self._rot_f = tuple(tuple(map(float, row)) for row in self.rotation)

    def camera_coordinates(self, points_m: np.ndarray) -> np.ndarray:
        """Camera-frame coordinates p_c = R^T (p - C) of stand points (n, 3) m.

        Written out term by term, (d0 R0j + d1 R1j) + d2 R2j, as :meth:`camera_point` and
        the compiled projection (swingstrike.sim.render_kernels.project_kernel) do, so all
        three give the same bits (a matrix product may fuse multiply-adds)."""
        d = np.asarray(points_m, dtype=np.float64).reshape(-1, 3) - self.centre_m
        r = self.rotation
        return d[:, 0:1] * r[0] + d[:, 1:2] * r[1] + d[:, 2:3] * r[2]

    def camera_point(self, p: tuple[float, float, float]) -> tuple[float, float, float]:
        """:meth:`camera_coordinates` of one point, in plain floats."""
        d0, d1, d2 = p[0] - self._centre_f[0], p[1] - self._centre_f[1], p[2] - self._centre_f[2]
        r = self._rot_f
        return (d0 * r[0][0] + d1 * r[1][0] + d2 * r[2][0],
                d0 * r[0][1] + d1 * r[1][1] + d2 * r[2][1],
                d0 * r[0][2] + d1 * r[1][2] + d2 * r[2][2])

    def image_of(self, pc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Projected centres (n, 2) px and image radii (n,) px of balls at camera coordinates pc
        (NaN behind the camera); the radii are those of ``Camera.image_radius_px``."""
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(z > 0.0, self.focal_px / z, np.nan)
            uv = np.empty((pc.shape[0], 2))
            uv[:, 0] = self.axis_px[0] + pc[:, 0] * inv
            uv[:, 1] = self.axis_px[1] + pc[:, 1] * inv
            r = self.ball_radius_m
            dist2 = pc[:, 0] * pc[:, 0] + pc[:, 1] * pc[:, 1] + pc[:, 2] * pc[:, 2]
            rad = inv * r * np.sqrt(dist2 / (dist2 - r * r))
        return uv, np.where(dist2 > r * r, rad, np.nan)

    def project(self, points_m: np.ndarray, compiled: bool
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Image centres (n, 2) px, image radii (n,) px and depths z_c (n,) m of balls at stand
        points (n, 3) m: :meth:`image_of` of :meth:`camera_coordinates`, by the compiled
        kernel (swingstrike.sim.render_kernels.project_kernel, the same bits) or in numpy."""
        if compiled:
            return render_kernels.project_kernel(
                np.ascontiguousarray(points_m, dtype=np.float64), self.centre_m, self.rotation,
                float(self.focal_px), float(self.axis_px[0]), float(self.axis_px[1]),
                float(self.ball_radius_m))
        pc = self.camera_coordinates(points_m)
        uv, rad = self.image_of(pc)
        return uv, rad, pc[:, 2]

    def unproject(self, pixels_px: np.ndarray, z_m: float | np.ndarray) -> np.ndarray:
        """Stand points (n, 3) m on the planes z = z_m that image at (col, row) px (n, 2).

        The ray through pixel position (col, row) has camera direction
        d_c = ((col - W/2 - o_c) sp/f, (row - H/2 - o_r) sp/f, 1); the point is
        C + s R d_c with s chosen so that its z equals z_m.
        """
        px = np.asarray(pixels_px, dtype=np.float64).reshape(-1, 2)
        dc = np.empty((px.shape[0], 3))
        dc[:, 0] = (px[:, 0] - self.axis_px[0]) / self.focal_px
        dc[:, 1] = (px[:, 1] - self.axis_px[1]) / self.focal_px
        dc[:, 2] = 1.0
        d = dc @ self.rotation.T
        s = (np.asarray(z_m, dtype=np.float64) - self.centre_m[2]) / d[:, 2]
        return self.centre_m + s[:, None] * d


def camera_rotation(yaw_rad: float, tilt_rad: tuple[float, float]) -> np.ndarray:
    """R: columns = camera axes (x_c, y_c, z_c) in the stand frame.

    R = Rz(yaw) B Rx(tilt_x) Ry(tilt_y), B = [[1, 0, 0], [0, -1, 0], [0, 0, -1]] (looking
    straight down, image rows towards -y).
    """
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    base = np.diag([1.0, -1.0, -1.0])
    ca, sa = math.cos(tilt_rad[0]), math.sin(tilt_rad[0])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    cb, sb = math.cos(tilt_rad[1]), math.sin(tilt_rad[1])
    ry = np.array([[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]])
    return rz @ base @ rx @ ry
