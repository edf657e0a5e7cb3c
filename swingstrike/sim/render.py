"""The simulated camera's rendering: background, antialiased balls and strings, blur and noise."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from swingstrike.sim import render_kernels
from swingstrike.sim.projection import PinholeProjection

if TYPE_CHECKING:   # camera.py builds the renderer: the config's type only, no import cycle
    from swingstrike.sim.camera import CameraConfig

# Mean of mu = sqrt(1 - (d/rho)^2) over a disc of radius rho: the shading term is
# centred on it so that ``ball_grey`` is the disc's mean grey.
_MEAN_MU = 2.0 / 3.0
# Strings are clipped where they come this close (m, along the optical axis) to the
# camera's plane; their pivots lie in it, i.e. at infinity in the image.
_STRING_MIN_DEPTH_M = 0.3


class FieldRenderer:
    """Composites balls and strings into float32 fields over a static background, then adds
    sensor noise and rounds to 8-bit grey (the compositing of ``Camera.render``).

    ``seed`` fixes the static background texture and the sensor-noise bank. With
    ``compiled`` the balls and strings are composited by the numba kernels
    (swingstrike.sim.render_kernels), else by the numpy reference they match to the bit
    (:meth:`draw_ball_reference`, :meth:`composite_string_reference`).

    Attributes the kernels read: ``background_f32`` (the noise-free background, grey
    levels, float32 (H, W)), ``gain`` (the illumination, vignetting included, float32
    (H, W)), ``col_centres_px`` / ``row_centres_px`` (each column's / row's sample
    position, float32) and ``row_footprint`` (a pixel's height in rows: 1/2 with interlace).
    """

    def __init__(self, config: CameraConfig, projection: PinholeProjection, seed: int, *,
                 compiled: bool) -> None:
        self.config = cfg = config
        self.projection = projection
        self.compiled = compiled
        if compiled:
            render_kernels.warm_up()
        self.width_px = cfg.width_px
        self.height_px = cfg.height_px
        texture_seq, noise_seq = np.random.SeedSequence(seed).spawn(2)
        self._reflectance, self.gain = self._make_background(np.random.default_rng(texture_seq))
        self.background_f32 = self._reflectance * self.gain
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
        self.col_centres_px = np.arange(w, dtype=np.float32) + np.float32(0.5)
        row_offset = 0.25 + 0.5 * cfg.field_parity if cfg.interlace else 0.5
        self.row_centres_px = np.arange(h, dtype=np.float32) + np.float32(row_offset)
        self.row_footprint = 0.5 if cfg.interlace else 1.0

    def background(self) -> np.ndarray:
        """The noise-free static background, uint8 (H, W): what a background capture tends to."""
        return np.clip(np.rint(self.background_f32), 0, 255).astype(np.uint8)

    def sensor_field(self, frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The composited float32 ``frame`` as the sensor reads it out: plus Gaussian noise
        (H W consecutive values of the bank from an offset drawn from ``rng``), uint8."""
        h, w = self.height_px, self.width_px
        start = int(rng.integers(0, self._noise.size - h * w + 1)) if self._noise_varies else 0
        noise = self._noise[start:start + h * w].reshape(h, w)
        # Float sum, then saturate_cast to uint8 (round half to even, clamp to [0, 255]).
        return cv2.add(frame, noise, dtype=cv2.CV_8U)

    def draw_ball(self, frame: np.ndarray, uv: np.ndarray, rad: np.ndarray) -> None:
        """Composite one ball's mean coverage over its exposure samples into ``frame`` in place.

        With C = mean coverage and V = mean of coverage x ball grey over the samples, the
        region becomes gain (B (1 - C) + V) = I_bg (1 - C) + gain V.
        """
        cfg = self.config
        pad = 2.0
        us, vs, rs = uv[:, 0], uv[:, 1], rad
        if self.compiled:            # the box and the compositing in one call
            render_kernels.draw_ball_box_kernel(
                frame, self.gain, self.col_centres_px, self.row_centres_px,
                np.ascontiguousarray(us, dtype=np.float64),
                np.ascontiguousarray(vs, dtype=np.float64),
                np.ascontiguousarray(rs, dtype=np.float64), self.width_px, self.height_px, pad,
                self.row_footprint, np.float32(cfg.ball_shading_grey),
                np.float32(cfg.ball_grey - cfg.ball_shading_grey * _MEAN_MU))
            return
        ul, vl, rl = us.tolist(), vs.tolist(), rs.tolist()     # a few samples: Python is quicker
        c0 = max(math.floor(min(map(float.__sub__, ul, rl)) - pad), 0)
        c1 = min(math.ceil(max(map(float.__add__, ul, rl)) + pad), self.width_px)
        r0 = max(math.floor(min(map(float.__sub__, vl, rl)) - pad), 0)
        r1 = min(math.ceil(max(map(float.__add__, vl, rl)) + pad), self.height_px)
        if c0 >= c1 or r0 >= r1:
            return                                 # wholly outside the field
        self.draw_ball_reference(frame, us, vs, rs, r0, r1, c0, c1)

    def draw_ball_reference(self, frame: np.ndarray, us: np.ndarray, vs: np.ndarray,
                            rs: np.ndarray, r0: int, r1: int, c0: int, c1: int) -> None:
        """The numpy form of the ball's compositing over the box [r0, r1) x [c0, c1)."""
        cfg = self.config
        f32 = np.float32
        n = us.shape[0]
        rho = rs.astype(f32)[:, None, None]
        dx = self.col_centres_px[c0:c1][None, None, :] - us.astype(f32)[:, None, None]
        dy = self.row_centres_px[r0:r1][None, :, None] - vs.astype(f32)[:, None, None]
        d2 = dx * dx + dy * dy
        d = np.sqrt(d2)
        if self.row_footprint == 1.0:
            cov = (rho + f32(0.5)) - d
        else:
            # Footprint of the (1 x 1/2) line aperture across the edge, whose normal is (dx, dy)/d.
            with np.errstate(invalid="ignore", divide="ignore"):
                fp = np.sqrt(dx * dx + f32(self.row_footprint ** 2) * dy * dy) / d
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
        region += v_mean * self.gain[r0:r1, c0:c1]

    def draw_string(self, frame: np.ndarray, centre_m: np.ndarray, pivot_m: np.ndarray,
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
        if self.compiled and band:   # these steps and the compositing in one call
            proj = self.projection
            render_kernels.draw_string_kernel(
                frame, self.gain, self.col_centres_px, self.row_centres_px,
                np.ascontiguousarray(centre_m, dtype=np.float64),
                np.ascontiguousarray(pivot_m, dtype=np.float64), proj.centre_m, proj.rotation,
                float(proj.focal_px), float(proj.axis_px[0]), float(proj.axis_px[1]),
                float(proj.ball_radius_m), float(cfg.string_diameter_m), _STRING_MIN_DEPTH_M,
                self.width_px, self.height_px, np.float32(cfg.string_grey))
            return
        # plain floats: a handful of 3-vectors, where each numpy call costs more than the maths
        cx, cy, cz = map(float, centre_m)
        px_, py_, pz_ = map(float, pivot_m)
        ux, uy, uz = px_ - cx, py_ - cy, pz_ - cz
        length = math.sqrt(ux * ux + uy * uy + uz * uz)
        if length <= self.projection.ball_radius_m:
            return
        k = self.projection.ball_radius_m / length
        a3 = (cx + k * ux, cy + k * uy, cz + k * uz)
        pa = self.projection.camera_point(a3)
        za = pa[2]
        zp = self.projection.camera_point((px_, py_, pz_))[2]
        if za <= _STRING_MIN_DEPTH_M:
            return
        s = 1.0 if zp >= _STRING_MIN_DEPTH_M else (za - _STRING_MIN_DEPTH_M) / (za - zp)
        q3 = (a3[0] + s * (px_ - a3[0]), a3[1] + s * (py_ - a3[1]), a3[2] + s * (pz_ - a3[2]))
        pq = self.projection.camera_point(q3)
        f, (oc, orow) = self.projection.focal_px, self.projection.axis_px
        ac, ar = oc + pa[0] * f / za, orow + pa[1] * f / za
        qc, qr = oc + pq[0] * f / pq[2], orow + pq[1] * f / pq[2]
        wa = self.projection.focal_px * cfg.string_diameter_m / za
        wq = self.projection.focal_px * cfg.string_diameter_m / pq[2]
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
            centre = ac + (self.row_centres_px[r0:r1].astype(np.float64) - ar) * (ex / ey)
            starts = np.clip(np.floor(centre).astype(np.intp) - run // 2, c0, c1 - run)
            along_rows = True
        elif band and abs(ex) > abs(ey) and run < r1 - r0:
            lines = np.arange(c0, c1)                 # a run of rows in each column
            centre = ar + (self.col_centres_px[c0:c1].astype(np.float64) - ac) * (ey / ex)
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
                frame, self.gain, self.col_centres_px, self.row_centres_px, lines, starts, run,
                along_rows, f32(ac), f32(ar), f32(ex), f32(ey), f32(seg_len), f32(wa), f32(wq),
                f32(self.config.string_grey))
            return
        if along_rows:
            rows, cols = lines[:, None], starts[:, None] + np.arange(run)
        else:
            rows, cols = starts[None, :] + np.arange(run)[:, None], lines[None, :]
        self.composite_string_reference(frame, rows, cols, ac, ar, ex, ey, seg_len, wa, wq)

    def composite_string_reference(self, frame: np.ndarray, rows: Any, cols: Any, ac: float,
                                   ar: float, ex: float, ey: float, seg_len: float,
                                   wa: float, wq: float) -> None:
        """The numpy form of :meth:`_composite_string`."""
        f32 = np.float32
        if isinstance(rows, slice):
            px = self.col_centres_px[cols][None, :] - f32(ac)
            py = self.row_centres_px[rows][:, None] - f32(ar)
        else:
            px = self.col_centres_px[cols] - f32(ac)
            py = self.row_centres_px[rows] - f32(ar)
        t = (px * f32(ex) + py * f32(ey)) / f32(seg_len)       # 0 at a, 1 at q
        e = np.abs(py * f32(ex) - px * f32(ey))                # distance from the line, px
        half = f32(0.5) * (f32(wa) + (f32(wq) - f32(wa)) * np.clip(t, 0.0, 1.0))
        cov = np.clip(np.minimum(e + f32(0.5), half) - np.maximum(e - f32(0.5), -half), 0.0, 1.0)
        cov *= (t >= 0.0) & (t <= 1.0)
        region = frame[rows, cols]
        region += cov * (f32(self.config.string_grey) * self.gain[rows, cols] - region)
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
        cols = np.arange(w, dtype=np.float32) + 0.5 - np.float32(self.projection.axis_px[0])
        rows = np.arange(h, dtype=np.float32) + 0.5 - np.float32(self.projection.axis_px[1])
        r2 = cols[None, :] ** 2 + rows[:, None] ** 2
        r2_corner = (0.5 * w) ** 2 + (0.5 * h) ** 2
        gain = (np.float32(1.0) - np.float32(cfg.vignetting / r2_corner) * r2).astype(np.float32)
        return reflectance, gain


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
