"""The simulated overhead camera: its configuration and the Camera that projects and renders.

The exact pinhole projection is swingstrike.sim.projection, the compositing of the fields
swingstrike.sim.render (its numba kernels swingstrike.sim.render_kernels).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from swingstrike.camera_model import image_plane_mm, pixel_of_image_plane
from swingstrike.sim.projection import PinholeProjection
from swingstrike.sim.render import FieldRenderer
from swingstrike.stand import CameraMount, packaged_stand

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

    Geometry: :attr:`projection`, the exact pinhole of the mounting
    (swingstrike.sim.projection.PinholeProjection: camera frame, p_c = R^T (p - C), col =
    W/2 + o_c + (f/sp) x_c / z_c, row = H/2 + o_r + (f/sp) y_c / z_c in the pixel
    convention of docs/conventions.md). Rendering: :attr:`renderer`
    (swingstrike.sim.render.FieldRenderer).

    ``seed`` fixes the static background texture and the sensor-noise bank; the noise of
    each field is drawn from the ``rng`` passed to :meth:`render`. ``compiled``: the balls'
    projection, and balls and strings composited, by the numba kernels
    (swingstrike.sim.render_kernels), or by the numpy reference they match to the bit.
    """

    def __init__(self, config: CameraConfig | None = None, seed: int = 0, *,
                 compiled: bool = True) -> None:
        self.config = cfg = config or CameraConfig()
        self.compiled = compiled
        self.width_px = cfg.width_px
        self.height_px = cfg.height_px
        self.focal_px = cfg.focal_length_mm / cfg.pixel_pitch_mm
        self.ball_radius_m = 0.5 * cfg.ball_diameter_m
        self.field_period_s = 1.0 / cfg.field_rate_hz
        self.exposure_s = min(cfg.exposure_s, self.field_period_s)
        n = cfg.exposure_samples if self.exposure_s > 0.0 else 1
        # the exposure samples' offsets from its middle, s (see exposure_times)
        self._exposure_offsets_s = self.exposure_s * ((np.arange(n) + 0.5) / n - 0.5)
        self.projection = PinholeProjection(
            cfg.optical_centre_m, cfg.yaw_rad, cfg.tilt_rad, self.focal_px,
            (0.5 * cfg.width_px + cfg.principal_offset_px[0],
             0.5 * cfg.height_px + cfg.principal_offset_px[1]),
            self.ball_radius_m)
        self.renderer = FieldRenderer(cfg, self.projection, seed, compiled=compiled)

    # ---- geometry ---------------------------------------------------------------------

    def camera_coordinates(self, points_m: np.ndarray) -> np.ndarray:
        """Camera-frame coordinates p_c = R^T (p - C) of stand points (n, 3) m."""
        return self.projection.camera_coordinates(points_m)

    def project(self, points_m: np.ndarray) -> np.ndarray:
        """Exact pinhole image (col, row) px of stand points (n, 3) m; NaN behind the camera."""
        return self.projection.image_of(self.camera_coordinates(points_m))[0]

    def unproject(self, pixels_px: np.ndarray, z_m: float | np.ndarray) -> np.ndarray:
        """Stand points (n, 3) m on the planes z = z_m that image at (col, row) px (n, 2)
        (the ray through the pixel: swingstrike.sim.projection.PinholeProjection.unproject)."""
        return self.projection.unproject(pixels_px, z_m)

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
        return self.projection.image_of(self.camera_coordinates(points_m))[1]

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
        return mid + self._exposure_offsets_s

    def capture(self, t_s: float, ball_centres_at: Callable[[float], np.ndarray],
                rng: np.random.Generator, pivots_m: np.ndarray | None = None) -> np.ndarray:
        """Render the field stamped ``t_s``, sampling ``ball_centres_at(t) -> (n_balls, 3)`` m."""
        times = self.exposure_times(t_s, rng)
        centres = np.stack([np.asarray(ball_centres_at(float(t)), dtype=np.float64) for t in times])
        return self.render(centres, rng, pivots_m)

    # ---- rendering --------------------------------------------------------------------

    def background(self) -> np.ndarray:
        """The noise-free static background, uint8 (H, W): what a background capture tends to."""
        return self.renderer.background()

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
        frame = self.renderer.background_f32.copy()
        if n_balls:
            uv, rad, z = self.projection.project(centres.reshape(-1, 3), self.compiled)
            uv = uv.reshape(n_sub, n_balls, 2)
            rad = rad.reshape(n_sub, n_balls)
            depth = z.reshape(n_sub, n_balls).mean(axis=0)
            in_view = np.isfinite(rad).all(axis=0)
            for b in np.argsort(-depth):           # far first, near last (occlusion)
                if in_view[b]:
                    self.renderer.draw_ball(frame, uv[:, b], rad[:, b])
            if pivots_m is not None and self.config.string_diameter_m > 0.0:
                piv = np.asarray(pivots_m, dtype=np.float64).reshape(-1, 3)
                if piv.shape[0] != n_balls or not np.all(np.isfinite(piv)):
                    raise ValueError(f"pivots_m must be ({n_balls}, 3) finite, got shape "
                                     f"{piv.shape}")
                mid = centres[n_sub // 2]
                for b in range(n_balls):
                    self.renderer.draw_string(frame, mid[b], piv[b])
        return self.renderer.sensor_field(frame, rng)
