"""The simulated overhead camera: exact pinhole projection, fast rendering of the balls' fields."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import cv2
import numpy as np

from swingstrike.camera_model import image_plane_mm, pixel_of_image_plane
from swingstrike.sim import render_kernels
from swingstrike.stand import CameraMount, packaged_stand

# Mean of mu = sqrt(1 - (d/rho)^2) over a disc of radius rho: the shading term is
# centred on it so that ``ball_grey`` is the disc's mean grey.
_MEAN_MU = 2.0 / 3.0
# Strings are clipped where they come this close (m, along the optical axis) to the
# camera's plane; their pivots lie in it, i.e. at infinity in the image.
_STRING_MIN_DEPTH_M = 0.3
# The defaults of the mounting fields: the packaged stand's camera.
_MOUNT = packaged_stand().camera


@dataclass(frozen=True)
class CameraConfig:
    """The simulated camera, its mounting and what it sees (docs/conventions.md).

    Every field can be set from the ``[camera]`` TOML table as ``CameraConfig(**table)``;
    the mounting fields (``optical_centre_m``, ``yaw_rad``, ``width_px``, ``height_px``,
    ``pixel_pitch_mm``, ``focal_length_mm``, ``field_rate_hz``) are those of the stand
    description's camera mount (``swingstrike.stand.CameraMount``; :meth:`of` builds one
    from a mount) and default to the packaged stand's, as does the ball diameter.

    Geometry (SI, stand frame Oxyz):
      width_px, height_px: the field (fields of one parity), 350 x 270.
      field_rate_hz: fields per second (25 on the paper's stand; anything up to kHz).
      pixel_pitch_mm: sp (0.017 mm on the paper's stand).
      focal_length_mm: f; f/sp = 659 px, so a 67 mm ball at 2.20 m depth images at
        ~20 px and the field covers ~1.17 m x 0.90 m at rest height.
      optical_centre_m: where the lens really is (nominally (0, 0, 2.40); the real
        mounting is a few mm off).
      yaw_rad: rotation of the camera about the vertical (0.012 rad ~ 0.7 deg).
      tilt_rad: small rotations about the camera's own x (col) and y (row) axes.
      principal_offset_px: where the optical axis meets the field, relative to its
        middle (W/2, H/2), in px.
    Scene:
      ball_diameter_m: 0.067 (tennis ball).
      background_grey: the prepared white background, ~200 grey levels.
      background_texture_grey: std of its static texture (paper grain), seeded.
      vignetting: relative fall-off of the illumination at the field corners; it
        multiplies the whole image (background and balls) like a real lens does.
      ball_grey: mean grey of a ball (contrast ~1/4 of the range: 64 below background).
      ball_shading_grey: the ball is lighter at its middle than at its limb by this much
        (radially symmetric, so it does not move the ball's centroid).
      string_diameter_m, string_grey: the strings, drawn when pivots are passed to
        :meth:`Camera.render` (0 diameter: never).
    Sensor:
      noise_sigma_grey: Gaussian sensor noise, grey levels.
      exposure_s: exposure time; motion during it blurs the balls (limited to the field
        period: a sensor cannot expose longer than it reads out).
      exposure_samples: sub-samples of the motion over the exposure (the caller samples
        the physics at :meth:`Camera.exposure_times`).
      timestamp_jitter_s: std of the true mid-exposure time around the stamped time.
      interlace, field_parity: render only the lines of one parity of a frame of
        2 x height_px lines: field row r then integrates frame line 2r + parity, a strip
        half a field row tall, from r + parity/2 to r + parity/2 + 1/2.
    """

    width_px: int = _MOUNT.width_px
    height_px: int = _MOUNT.height_px
    field_rate_hz: float = _MOUNT.field_rate_hz
    pixel_pitch_mm: float = _MOUNT.pixel_pitch_mm
    focal_length_mm: float = _MOUNT.focal_length_mm
    optical_centre_m: tuple[float, float, float] = _MOUNT.optical_centre_m
    yaw_rad: float = _MOUNT.yaw_rad
    tilt_rad: tuple[float, float] = (0.0, 0.0)
    principal_offset_px: tuple[float, float] = (0.0, 0.0)
    ball_diameter_m: float = packaged_stand().balls[0].diameter_m
    background_grey: float = 200.0
    background_texture_grey: float = 3.0
    vignetting: float = 0.04
    ball_grey: float = 136.0
    ball_shading_grey: float = 10.0
    string_diameter_m: float = 0.001
    string_grey: float = 150.0
    noise_sigma_grey: float = 2.0
    exposure_s: float = 0.004
    exposure_samples: int = 5
    timestamp_jitter_s: float = 1e-4
    interlace: bool = False
    field_parity: int = 0

    @classmethod
    def of(cls, mount: CameraMount, **sensor: Any) -> CameraConfig:
        """The simulated camera of a stand's camera mount, with the sensor and scene settings
        ``sensor`` (any other field of this class; a mounting field there is an error)."""
        mounting = {f.name for f in fields(CameraMount)}
        clash = sorted(mounting & set(sensor))
        if clash:
            raise ValueError(f"CameraConfig.of: {', '.join(clash)} belong to the camera mount")
        return cls(**{name: getattr(mount, name) for name in mounting}, **sensor)

    def mount(self) -> CameraMount:
        """This camera's mounting as the stand description states it."""
        return CameraMount(**{f.name: getattr(self, f.name) for f in fields(CameraMount)})

    def __post_init__(self) -> None:
        # TOML gives lists for arrays: store tuples so the config stays hashable.
        for name, n in (("optical_centre_m", 3), ("tilt_rad", 2), ("principal_offset_px", 2)):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != n or not all(math.isfinite(v) for v in value):
                raise ValueError(f"CameraConfig.{name} must be {n} finite numbers, got "
                                 f"{getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"CameraConfig.{f.name} must be finite, got {v!r}")
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 8:
                raise ValueError(f"CameraConfig.{name} must be an integer >= 8, got {v!r}")
        for name in ("field_rate_hz", "pixel_pitch_mm", "focal_length_mm", "ball_diameter_m"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"CameraConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("background_texture_grey", "ball_shading_grey", "string_diameter_m",
                     "noise_sigma_grey", "exposure_s", "timestamp_jitter_s"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"CameraConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("background_grey", "ball_grey", "string_grey"):
            if not 0.0 <= getattr(self, name) <= 255.0:
                raise ValueError(f"CameraConfig.{name} must be in [0, 255], got "
                                 f"{getattr(self, name)!r}")
        if not 0.0 <= self.vignetting < 1.0:
            raise ValueError(f"CameraConfig.vignetting must be in [0, 1), got {self.vignetting!r}")
        if not isinstance(self.exposure_samples, int) or self.exposure_samples < 1:
            raise ValueError("CameraConfig.exposure_samples must be an integer >= 1, got "
                             f"{self.exposure_samples!r}")
        if self.field_parity not in (0, 1):
            raise ValueError(f"CameraConfig.field_parity must be 0 or 1, got {self.field_parity!r}")
        if self.optical_centre_m[2] <= 0.0:
            raise ValueError("CameraConfig.optical_centre_m must be above the table (z > 0)")


class Camera:
    """A pinhole camera above the stand, looking down, that renders 8-bit grey fields.

    Camera frame: x_c along increasing col, y_c along increasing row, z_c along the
    optical axis (down). With no yaw or tilt x_c = +x, y_c = -y, z_c = -z of the stand
    (a non-reflecting mounting: stand +x to increasing col, +y to decreasing row). A
    stand point p has camera coordinates p_c = R^T (p - C) (C = optical centre, R's
    columns = the camera axes in the stand frame) and the exact pinhole image

        col = W/2 + o_c + (f/sp) x_c / z_c,   row = H/2 + o_r + (f/sp) y_c / z_c

    in the pixel convention of docs/conventions.md (pixel (c, r) covers [c, c+1) x
    [r, r+1); o = principal_offset_px).

    ``seed`` fixes the static background texture and the sensor-noise bank; the noise of
    each field is drawn from the ``rng`` passed to :meth:`render`.
    """

    def __init__(self, config: CameraConfig | None = None, seed: int = 0, *,
                 compiled: bool = True) -> None:
        self.config = cfg = config or CameraConfig()
        # balls and strings composited by the numba kernels (swingstrike.sim.render_kernels)
        # or by the numpy reference they match to the bit
        self.compiled = compiled
        if compiled:
            render_kernels.warm_up()
        self.width_px = cfg.width_px
        self.height_px = cfg.height_px
        self.focal_px = cfg.focal_length_mm / cfg.pixel_pitch_mm
        self.ball_radius_m = 0.5 * cfg.ball_diameter_m
        self.field_period_s = 1.0 / cfg.field_rate_hz
        self.exposure_s = min(cfg.exposure_s, self.field_period_s)
        self._centre = np.asarray(cfg.optical_centre_m, dtype=np.float64)
        self._rot = _camera_rotation(cfg.yaw_rad, cfg.tilt_rad)
        self._centre_f = tuple(map(float, self._centre))
        self._rot_f = tuple(tuple(map(float, row)) for row in self._rot)
        self._axis_px = (0.5 * cfg.width_px + cfg.principal_offset_px[0],
                         0.5 * cfg.height_px + cfg.principal_offset_px[1])
        texture_seq, noise_seq = np.random.SeedSequence(seed).spawn(2)
        self._reflectance, self._gain = self._make_background(np.random.default_rng(texture_seq))
        self._background_f = self._reflectance * self._gain
        # A bank of noise four fields long; a field takes H W consecutive values of it from
        # a random offset, laid out row by row. A fresh full-field Gaussian draw costs
        # ~1.7 ms here (the budget of a whole render is well under 1 ms); a contiguous run
        # adds to the field at memory speed (a 2-D crop of a wider bank is strided, ~2.5x
        # slower); two fields share noise only when their offsets coincide, probability
        # 1 / (3 H W) per pair.
        h, w = cfg.height_px, cfg.width_px
        self._noise_varies = cfg.noise_sigma_grey > 0.0
        if self._noise_varies:
            self._noise = (np.random.default_rng(noise_seq)
                           .standard_normal(4 * h * w, dtype=np.float32)
                           * np.float32(cfg.noise_sigma_grey))
        else:
            self._noise = np.zeros(h * w, dtype=np.float32)
        # Pixel sample positions: centres (c + 0.5, r + 0.5); with interlace the field
        # row integrates the half-row line of its parity, centred at r + p/2 + 1/4.
        self._col_centres = np.arange(w, dtype=np.float32) + np.float32(0.5)
        row_offset = 0.25 + 0.5 * cfg.field_parity if cfg.interlace else 0.5
        self._row_centres = np.arange(h, dtype=np.float32) + np.float32(row_offset)
        self._row_footprint = 0.5 if cfg.interlace else 1.0

    # ---- geometry ---------------------------------------------------------------------

    def camera_coordinates(self, points_m: np.ndarray) -> np.ndarray:
        """Camera-frame coordinates p_c = R^T (p - C) of stand points (n, 3) m."""
        p = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
        return (p - self._centre) @ self._rot

    def _camera_point(self, p: tuple[float, float, float]) -> tuple[float, float, float]:
        """:meth:`camera_coordinates` of one point, in plain floats."""
        d0, d1, d2 = p[0] - self._centre_f[0], p[1] - self._centre_f[1], p[2] - self._centre_f[2]
        r = self._rot_f
        return (d0 * r[0][0] + d1 * r[1][0] + d2 * r[2][0],
                d0 * r[0][1] + d1 * r[1][1] + d2 * r[2][1],
                d0 * r[0][2] + d1 * r[1][2] + d2 * r[2][2])

    def project(self, points_m: np.ndarray) -> np.ndarray:
        """Exact pinhole image (col, row) px of stand points (n, 3) m; NaN behind the camera."""
        return self._image_of(self.camera_coordinates(points_m))[0]

    def unproject(self, pixels_px: np.ndarray, z_m: float | np.ndarray) -> np.ndarray:
        """Stand points (n, 3) m on the planes z = z_m that image at (col, row) px (n, 2).

        The ray through pixel position (col, row) has camera direction
        d_c = ((col - W/2 - o_c) sp/f, (row - H/2 - o_r) sp/f, 1); the point is
        C + s R d_c with s chosen so that its z equals z_m.
        """
        px = np.asarray(pixels_px, dtype=np.float64).reshape(-1, 2)
        dc = np.empty((px.shape[0], 3))
        dc[:, 0] = (px[:, 0] - self._axis_px[0]) / self.focal_px
        dc[:, 1] = (px[:, 1] - self._axis_px[1]) / self.focal_px
        dc[:, 2] = 1.0
        d = dc @ self._rot.T
        s = (np.asarray(z_m, dtype=np.float64) - self._centre[2]) / d[:, 2]
        return self._centre + s[:, None] * d

    def depth_m(self, points_m: np.ndarray) -> np.ndarray:
        """Depth z_c of stand points (n, 3) m along the optical axis, m."""
        return self.camera_coordinates(points_m)[:, 2]

    def image_radius_px(self, points_m: np.ndarray) -> np.ndarray:
        """Image radius (px) of balls centred at stand points (n, 3) m; NaN behind the camera.

        The silhouette of a sphere of radius R at distance D from the optical centre is
        a cone of half-angle asin(R/D). Its image is an ellipse whose half-width across
        the radial direction is exactly (f/sp) R D / (z_c sqrt(D^2 - R^2)) (~ (f/sp) R / z_c):
        the radius of the disc drawn. (Along the radial direction the ellipse is longer by
        1/cos(theta), theta = the off-axis angle: up to 5% at the field corners, and its
        centroid lies up to 0.05 px beyond the projected centre; the disc model leaves
        both out.)
        """
        return self._image_of(self.camera_coordinates(points_m))[1]

    def image_diameter_px(self, point_m: Sequence[float] | np.ndarray) -> float:
        """Image diameter (px) of a ball centred at stand point (x, y, z) m; grows as it rises."""
        return float(2.0 * self.image_radius_px(np.asarray(point_m, dtype=np.float64))[0])

    def pixel_to_mm(self, col_px: float, row_px: float) -> tuple[float, float]:
        """The paper's image-plane (x', y') mm of position (col, row): x' = j1 sp, y' = -j2 sp."""
        return image_plane_mm(col_px, row_px, self.width_px, self.height_px,
                              self.config.pixel_pitch_mm)

    def mm_to_pixel(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """Inverse of :meth:`pixel_to_mm`."""
        return pixel_of_image_plane(x_mm, y_mm, self.width_px, self.height_px,
                                    self.config.pixel_pitch_mm)

    # ---- time -------------------------------------------------------------------------

    def exposure_times(self, t_s: float, rng: np.random.Generator) -> np.ndarray:
        """Times (s) at which to sample the balls for the field stamped ``t_s`` (mid-exposure).

        The true mid-exposure time is t_s + e, e ~ N(0, timestamp_jitter_s^2); the
        n = exposure_samples samples sit at the middles of n equal slices of the exposure
        [t - T/2, t + T/2] (T = exposure time, at most one field period).
        """
        cfg = self.config
        mid = t_s + (rng.normal(0.0, cfg.timestamp_jitter_s) if cfg.timestamp_jitter_s > 0 else 0.0)
        n = cfg.exposure_samples if self.exposure_s > 0.0 else 1
        return mid + self.exposure_s * ((np.arange(n) + 0.5) / n - 0.5)

    def capture(self, t_s: float, ball_centres_at: Callable[[float], np.ndarray],
                rng: np.random.Generator, pivots_m: np.ndarray | None = None) -> np.ndarray:
        """Render the field stamped ``t_s``, sampling ``ball_centres_at(t) -> (n_balls, 3)`` m."""
        times = self.exposure_times(t_s, rng)
        centres = np.stack([np.asarray(ball_centres_at(float(t)), dtype=np.float64) for t in times])
        return self.render(centres, rng, pivots_m)

    # ---- rendering --------------------------------------------------------------------

    def background(self) -> np.ndarray:
        """The noise-free static background, uint8 (H, W): what a background capture tends to."""
        return np.clip(np.rint(self._background_f), 0, 255).astype(np.uint8)

    def render(self, ball_centres_m: np.ndarray, rng: np.random.Generator,
               pivots_m: np.ndarray | None = None) -> np.ndarray:
        """One field, uint8 (H, W), of balls centred at ``ball_centres_m`` (n_sub, n_balls, 3) m.

        The n_sub samples span the exposure (see :meth:`exposure_times`); the field is
        their mean (motion blur). A (n_balls, 3) array is a single sample. Each ball is
        an antialiased disc of the radius of :meth:`image_radius_px` at its projected
        centre, with coverage c = clip(rho - d + 1/2, 0, 1) (d = distance of the pixel's
        sample point from the centre; the ramp is the pixel's footprint across the edge,
        half as tall with interlace), composited over the background in order of depth:

            I = gain (B (1 - c) + c (ball_grey + s (mu - 2/3))),  mu = sqrt(1 - (d/rho)^2)

        Only a bounding box around each ball is touched. ``pivots_m`` (n_balls, 3), when
        given, draws each ball's string from the top of the ball towards its pivot
        (at the exposure's middle sample; strings are not blurred). Then Gaussian noise
        and rounding to uint8.
        """
        centres = np.asarray(ball_centres_m, dtype=np.float64)
        if centres.ndim == 2:
            centres = centres[None]
        if centres.ndim != 3 or centres.shape[2] != 3 or centres.shape[0] < 1:
            raise ValueError("ball_centres_m must be (n_sub, n_balls, 3) or (n_balls, 3), got "
                             f"shape {np.shape(ball_centres_m)}")
        if not np.all(np.isfinite(centres)):
            raise ValueError("ball_centres_m must be finite")
        n_sub, n_balls, _ = centres.shape
        frame = self._background_f.copy()
        if n_balls:
            pc = self.camera_coordinates(centres.reshape(-1, 3))
            uv, rad = self._image_of(pc)
            uv = uv.reshape(n_sub, n_balls, 2)
            rad = rad.reshape(n_sub, n_balls)
            depth = pc[:, 2].reshape(n_sub, n_balls).mean(axis=0)
            for b in np.argsort(-depth):           # far first, near last (occlusion)
                if np.all(np.isfinite(rad[:, b])):
                    self._draw_ball(frame, uv[:, b], rad[:, b])
            if pivots_m is not None and self.config.string_diameter_m > 0.0:
                piv = np.asarray(pivots_m, dtype=np.float64).reshape(-1, 3)
                if piv.shape[0] != n_balls or not np.all(np.isfinite(piv)):
                    raise ValueError(f"pivots_m must be ({n_balls}, 3) finite, got shape "
                                     f"{piv.shape}")
                mid = centres[n_sub // 2]
                for b in range(n_balls):
                    self._draw_string(frame, mid[b], piv[b])
        h, w = self.height_px, self.width_px
        start = int(rng.integers(0, self._noise.size - h * w + 1)) if self._noise_varies else 0
        noise = self._noise[start:start + h * w].reshape(h, w)
        # Float sum, then saturate_cast to uint8 (round half to even, clamp to [0, 255]).
        return cv2.add(frame, noise, dtype=cv2.CV_8U)

    def _image_of(self, pc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Projected centres (n, 2) px and image radii (n,) px of balls at camera coordinates pc."""
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(z > 0.0, self.focal_px / z, np.nan)
            uv = np.empty((pc.shape[0], 2))
            uv[:, 0] = self._axis_px[0] + pc[:, 0] * inv
            uv[:, 1] = self._axis_px[1] + pc[:, 1] * inv
            r = self.ball_radius_m
            dist2 = np.einsum("ij,ij->i", pc, pc)
            rad = inv * r * np.sqrt(dist2 / (dist2 - r * r))
        return uv, np.where(dist2 > r * r, rad, np.nan)

    def _draw_ball(self, frame: np.ndarray, uv: np.ndarray, rad: np.ndarray) -> None:
        """Composite one ball's mean coverage over its exposure samples into ``frame`` in place.

        With C = mean coverage and V = mean of coverage x ball grey over the samples, the
        region becomes gain (B (1 - C) + V) = I_bg (1 - C) + gain V.
        """
        cfg = self.config
        pad = 2.0
        us, vs, rs = uv[:, 0], uv[:, 1], rad
        ul, vl, rl = us.tolist(), vs.tolist(), rs.tolist()     # a few samples: Python is quicker
        c0 = max(math.floor(min(map(float.__sub__, ul, rl)) - pad), 0)
        c1 = min(math.ceil(max(map(float.__add__, ul, rl)) + pad), self.width_px)
        r0 = max(math.floor(min(map(float.__sub__, vl, rl)) - pad), 0)
        r1 = min(math.ceil(max(map(float.__add__, vl, rl)) + pad), self.height_px)
        if c0 >= c1 or r0 >= r1:
            return                                 # wholly outside the field
        if self.compiled:
            render_kernels.draw_ball_kernel(
                frame, self._gain, self._col_centres, self._row_centres,
                us.astype(np.float32), vs.astype(np.float32), rs.astype(np.float32),
                r0, r1, c0, c1, self._row_footprint, np.float32(cfg.ball_shading_grey),
                np.float32(cfg.ball_grey - cfg.ball_shading_grey * _MEAN_MU))
            return
        self._draw_ball_reference(frame, us, vs, rs, r0, r1, c0, c1)

    def _draw_ball_reference(self, frame: np.ndarray, us: np.ndarray, vs: np.ndarray,
                             rs: np.ndarray, r0: int, r1: int, c0: int, c1: int) -> None:
        """The numpy form of the ball's compositing over the box [r0, r1) x [c0, c1)."""
        cfg = self.config
        f32 = np.float32
        n = us.shape[0]
        rho = rs.astype(f32)[:, None, None]
        dx = self._col_centres[c0:c1][None, None, :] - us.astype(f32)[:, None, None]
        dy = self._row_centres[r0:r1][None, :, None] - vs.astype(f32)[:, None, None]
        d2 = dx * dx + dy * dy
        d = np.sqrt(d2)
        if self._row_footprint == 1.0:
            cov = (rho + f32(0.5)) - d
        else:
            # Footprint of the (1 x 1/2) line aperture across the edge, whose normal is (dx, dy)/d.
            with np.errstate(invalid="ignore", divide="ignore"):
                fp = np.sqrt(dx * dx + f32(self._row_footprint ** 2) * dy * dy) / d
            fp[~np.isfinite(fp)] = 1.0
            cov = (rho - d) / fp + f32(0.5)
        np.minimum(cov, f32(1.0), out=cov)
        np.maximum(cov, f32(0.0), out=cov)
        mu = f32(1.0) - d2 / (rho * rho)
        np.maximum(mu, f32(0.0), out=mu)
        np.sqrt(mu, out=mu)
        grey = mu * f32(cfg.ball_shading_grey)
        grey += f32(cfg.ball_grey - cfg.ball_shading_grey * _MEAN_MU)
        grey *= cov
        inv_n = f32(1.0 / n)
        c_mean = cov.sum(axis=0) * inv_n
        v_mean = grey.sum(axis=0) * inv_n
        region = frame[r0:r1, c0:c1]
        region *= f32(1.0) - c_mean
        region += v_mean * self._gain[r0:r1, c0:c1]

    def _draw_string(self, frame: np.ndarray, centre_m: np.ndarray, pivot_m: np.ndarray,
                     band: bool = True) -> None:
        """Composite one string, from the top of its ball towards its pivot, into ``frame``.

        Its image is the segment from the image a of the attachment point A = centre +
        R u (u = unit vector to the pivot) to the image q of the point Q where the string
        comes within _STRING_MIN_DEPTH_M of the camera plane. Its width is
        (f/sp) d_s / z_c, and 1/z_c is affine along an image line, so the width varies
        linearly from a to q. Coverage of a pixel at distance e from the line is the
        overlap of the pixel's 1-px box with the string's width (exact for strings along
        rows or columns). ``band=False`` composites the whole bounding box (the reference
        the band along the line must match bit for bit).
        """
        cfg = self.config
        # plain floats: a handful of 3-vectors, where each numpy call costs more than the maths
        cx, cy, cz = map(float, centre_m)
        px_, py_, pz_ = map(float, pivot_m)
        ux, uy, uz = px_ - cx, py_ - cy, pz_ - cz
        length = math.sqrt(ux * ux + uy * uy + uz * uz)
        if length <= self.ball_radius_m:
            return
        k = self.ball_radius_m / length
        a3 = (cx + k * ux, cy + k * uy, cz + k * uz)
        pa = self._camera_point(a3)
        za = pa[2]
        zp = self._camera_point((px_, py_, pz_))[2]
        if za <= _STRING_MIN_DEPTH_M:
            return
        s = 1.0 if zp >= _STRING_MIN_DEPTH_M else (za - _STRING_MIN_DEPTH_M) / (za - zp)
        q3 = (a3[0] + s * (px_ - a3[0]), a3[1] + s * (py_ - a3[1]), a3[2] + s * (pz_ - a3[2]))
        pq = self._camera_point(q3)
        f, (oc, orow) = self.focal_px, self._axis_px
        ac, ar = oc + pa[0] * f / za, orow + pa[1] * f / za
        qc, qr = oc + pq[0] * f / pq[2], orow + pq[1] * f / pq[2]
        wa = self.focal_px * cfg.string_diameter_m / za
        wq = self.focal_px * cfg.string_diameter_m / pq[2]
        seg = _clip_segment(ac, ar, qc, qr, self.width_px, self.height_px)
        if seg is None:
            return
        pad = 0.5 * max(wa, wq) + 2.0
        c0 = max(int(math.floor(min(seg[0], seg[2]) - pad)), 0)
        c1 = min(int(math.ceil(max(seg[0], seg[2]) + pad)), self.width_px)
        r0 = max(int(math.floor(min(seg[1], seg[3]) - pad)), 0)
        r1 = min(int(math.ceil(max(seg[1], seg[3]) + pad)), self.height_px)
        if c0 >= c1 or r0 >= r1:
            return
        ex, ey = qc - ac, qr - ar
        seg_len = math.hypot(ex, ey)
        if seg_len < 1e-9:
            return
        ex, ey = ex / seg_len, ey / seg_len
        # Only pixels within half the width + 1/2 px of the line are covered. Along the
        # line's major axis each row (or column) of the box holds a short run of them:
        # composite that band, not the whole box (a long diagonal string's box is most of
        # the field). The run is wide enough for every covered pixel, so the field is the
        # same to the bit as compositing the box.
        run = 2 * int(math.ceil(pad / max(abs(ey), abs(ex)))) + 3
        if band and abs(ey) >= abs(ex) and run < c1 - c0:
            lines = np.arange(r0, r1)                 # a run of columns in each row
            centre = ac + (self._row_centres[r0:r1].astype(np.float64) - ar) * (ex / ey)
            starts = np.clip(np.floor(centre).astype(np.intp) - run // 2, c0, c1 - run)
            along_rows = True
        elif band and abs(ex) > abs(ey) and run < r1 - r0:
            lines = np.arange(c0, c1)                 # a run of rows in each column
            centre = ar + (self._col_centres[c0:c1].astype(np.float64) - ac) * (ey / ex)
            starts = np.clip(np.floor(centre).astype(np.intp) - run // 2, r0, r1 - run)
            along_rows = False
        else:                                         # the whole box, row by row
            lines, starts = np.arange(r0, r1), np.full(r1 - r0, c0)
            run, along_rows = c1 - c0, True
        self._composite_string(frame, lines, starts, run, along_rows, ac, ar, ex, ey,
                               seg_len, wa, wq)

    def _composite_string(self, frame: np.ndarray, lines: np.ndarray, starts: np.ndarray,
                          run: int, along_rows: bool, ac: float, ar: float, ex: float,
                          ey: float, seg_len: float, wa: float, wq: float) -> None:
        """Composite the string's coverage into its pixels: ``run`` consecutive ones from
        ``starts[i]`` in row ``lines[i]`` (``along_rows``) or in column ``lines[i]``. The line
        runs from (ac, ar) along the unit (ex, ey) for ``seg_len`` px, ``wa`` px wide at its
        start and ``wq`` at its end."""
        if self.compiled:
            f32 = np.float32
            render_kernels.composite_string_kernel(
                frame, self._gain, self._col_centres, self._row_centres, lines, starts, run,
                along_rows, f32(ac), f32(ar), f32(ex), f32(ey), f32(seg_len), f32(wa), f32(wq),
                f32(self.config.string_grey))
            return
        if along_rows:
            rows, cols = lines[:, None], starts[:, None] + np.arange(run)
        else:
            rows, cols = starts[None, :] + np.arange(run)[:, None], lines[None, :]
        self._composite_string_reference(frame, rows, cols, ac, ar, ex, ey, seg_len, wa, wq)

    def _composite_string_reference(self, frame: np.ndarray, rows: Any, cols: Any, ac: float,
                                    ar: float, ex: float, ey: float, seg_len: float,
                                    wa: float, wq: float) -> None:
        """The numpy form of :meth:`_composite_string`."""
        f32 = np.float32
        if isinstance(rows, slice):
            px = self._col_centres[cols][None, :] - f32(ac)
            py = self._row_centres[rows][:, None] - f32(ar)
        else:
            px = self._col_centres[cols] - f32(ac)
            py = self._row_centres[rows] - f32(ar)
        t = (px * f32(ex) + py * f32(ey)) / f32(seg_len)       # 0 at a, 1 at q
        e = np.abs(py * f32(ex) - px * f32(ey))                # distance from the line, px
        half = f32(0.5) * (f32(wa) + (f32(wq) - f32(wa)) * np.clip(t, 0.0, 1.0))
        cov = np.clip(np.minimum(e + f32(0.5), half) - np.maximum(e - f32(0.5), -half), 0.0, 1.0)
        cov *= (t >= 0.0) & (t <= 1.0)
        region = frame[rows, cols]
        region += cov * (f32(self.config.string_grey) * self._gain[rows, cols] - region)
        if not isinstance(rows, slice):
            frame[rows, cols] = region

    def _make_background(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Static background reflectance (grey levels) and illumination gain, float32 (H, W).

        Texture: white noise low-passed by a Gaussian of sigma 1.2 px, scaled to the
        configured std. Gain: 1 - vignetting (r / r_corner)^2, r from the optical axis.
        """
        cfg = self.config
        h, w = cfg.height_px, cfg.width_px
        texture = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 1.2)
        std = float(texture.std())
        if std > 0:
            texture *= np.float32(cfg.background_texture_grey / std)
        reflectance = (np.float32(cfg.background_grey) + texture).astype(np.float32)
        cols = np.arange(w, dtype=np.float32) + 0.5 - np.float32(self._axis_px[0])
        rows = np.arange(h, dtype=np.float32) + 0.5 - np.float32(self._axis_px[1])
        r2 = cols[None, :] ** 2 + rows[:, None] ** 2
        r2_corner = (0.5 * w) ** 2 + (0.5 * h) ** 2
        gain = (np.float32(1.0) - np.float32(cfg.vignetting / r2_corner) * r2).astype(np.float32)
        return reflectance, gain


def _camera_rotation(yaw_rad: float, tilt_rad: tuple[float, float]) -> np.ndarray:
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


def _clip_segment(x0: float, y0: float, x1: float, y1: float, width: int,
                  height: int) -> tuple[float, float, float, float] | None:
    """The part of segment (x0, y0)-(x1, y1) in [0, width] x [0, height] (Liang-Barsky), or None."""
    t0, t1 = 0.0, 1.0
    dx, dy = x1 - x0, y1 - y0
    for p, q in ((-dx, x0), (dx, width - x0), (-dy, y0), (dy, height - y0)):
        if p == 0.0:
            if q < 0.0:
                return None
            continue
        r = q / p
        if p < 0.0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return None
    return x0 + t0 * dx, y0 + t0 * dy, x0 + t1 * dx, y0 + t1 * dy
