"""Reading windows of a field against the background: search strips, square window, bands."""

from __future__ import annotations

import math
import re
from operator import mul
from typing import NamedTuple

import cv2
import numpy as np

from swingstrike.vision.config import TrackerConfig, WindowGeometry
from swingstrike.vision.results import FrameError, Window

_RUN = re.compile(rb"[^\x00]+")   # maximal runs of non-zero bytes
_KERNEL3 = np.ones((3, 3), dtype=np.uint8)


class BandHit(NamedTuple):
    """The largest dark component in a predicted band, measured along the band.

    binary: centroid of its binary pixels; subpixel: coverage-weighted centroid over its
    extent plus the subpixel margin (px, field coordinates along the band). extent: its
    length along the band, px. area: its pixel count. touches_window: it reaches an end
    of the band that is not the field's border. n_components: dark components in the band.
    """

    binary: float
    subpixel: float
    extent: int
    area: int
    touches_window: bool
    n_components: int
    subpixel_ok: bool


class SquareHit(NamedTuple):
    """The largest dark (8-connected) component of a square window.

    centre_px: coverage-weighted centroid over the component dilated by the subpixel
    margin; binary_px: the paper's centroid of the component's pixels; area: its pixel
    count; touches_window: its bounding box reaches an edge of the window that is not
    the field's border; recentred: the window was re-read centred on a first result.
    """

    centre_px: tuple[float, float]
    binary_px: tuple[float, float]
    area: int
    touches_window: bool
    n_components: int
    subpixel_ok: bool
    recentred: bool = False


def build_table(threshold_grey: float, ball_grey: float, contrast_grey: float) -> np.ndarray:
    """The (background, pixel) -> weight + 1j * dark table, complex128 (65536,), index 256 B + I."""
    b = np.arange(256, dtype=np.float64)[:, None]
    i = np.arange(256, dtype=np.float64)[None, :]
    darkness = b - i
    denom = np.maximum(b - ball_grey, 0.25 * contrast_grey)
    weight = np.clip(darkness / denom, -1.0, 2.0)
    return (weight + 1j * (darkness >= threshold_grey)).ravel()


class WindowReader:
    """Reads and measures windows of fields against one captured background.

    Background subtraction happens as a window is read, as on the paper's grabber. Each pixel
    p of a window is looked up in a table indexed by (background B_p, pixel I_p), built once
    per background capture; the table holds, as one complex number,

        real: the coverage weight  w = (B - I) / (B - g)   (clipped to [-1, 2])
        imag: the binary darkness  b = [B - I >= threshold]

    where g is the balls' expected grey (median background minus the expected contrast).
    w is the fraction of the pixel a ball of grey g covers, whatever the background's texture
    behind it (plain darkness B - I would weigh the ball's pixels by that texture); b is the
    paper's binarisation. One table look-up per pixel then gives both, and the sums along a
    window give the binary and the weighted moments together. (A field is never read whole.)

    Built by ``Tracker.set_background``; holds the look-up table, the background as
    table keys (256 B, uint16), the strip layout and the band offsets. Every method
    appends the rectangles it reads to ``log``.
    """

    def __init__(self, background: np.ndarray, config: TrackerConfig) -> None:
        if not isinstance(background, np.ndarray) or background.dtype != np.uint8 \
                or background.ndim != 2 or background.size == 0:
            raise FrameError("background must be a non-empty 2-D uint8 image, got "
                             f"{_describe(background)}")
        geo = WindowGeometry.from_diameter(config.ball_diameter_px)
        h, w = background.shape
        need = max(geo.square, geo.band_length)
        if w < need or h < need:
            raise FrameError(f"field {w} x {h} px is smaller than the {need} px windows of a "
                             f"{config.ball_diameter_px} px ball")
        self.config = config
        self.geometry = geo
        self.width_px = w
        self.height_px = h
        self.ball_grey = float(np.median(background)) - config.ball_contrast_grey
        self._table = build_table(config.threshold_grey, self.ball_grey, config.ball_contrast_grey)
        self._key = np.ascontiguousarray(background, dtype=np.uint16) * np.uint16(256)
        self._key_flat = self._key.reshape(-1)
        d = config.ball_diameter_px
        self._subpixel = config.subpixel
        self._margin = geo.subpixel_margin
        # Predicted bands: offsets (band_width, band_length) from the window's first pixel,
        # the second axis running along the band.
        across = np.arange(geo.band_width)[:, None]
        along = np.arange(geo.band_length)[None, :]
        # [0]: 32 x 3, along a row; [1]: 3 x 32, along a column.
        self._band_offsets = np.stack([across * w + along, along * w + across])
        self._offsets_cache: dict[tuple[int, ...], np.ndarray] = {}
        # The compiled kernels (numba), imported here: only a process that reads fields pays
        # for numba's import (~0.5 s), not every importer of swingstrike.vision.
        from swingstrike.vision import kernels
        self._kernels = kernels
        # The same look-up table and geometry for the compiled bands (kernels).
        self._weight_table = np.ascontiguousarray(self._table.real)
        self._dark_table = self._table.imag.astype(np.uint8)
        self._kernel_geometry = np.array([w, h, geo.band_length, geo.band_width,
                                          geo.subpixel_margin, int(config.subpixel)],
                                         dtype=np.int64)
        n_bands = 2 * config.n_balls                    # the most bands read in one pass
        self._kernel_int = np.zeros((n_bands, kernels.N_INT), dtype=np.int64)
        self._kernel_float = np.zeros((n_bands, kernels.N_FLOAT), dtype=np.float64)
        self._band_length = geo.band_length
        self._band_width = geo.band_width
        self._half_along = 0.5 * geo.band_length - 0.5        # first = floor(x - L/2 + 1/2)
        self._half_across = 0.5 * geo.band_width - 0.5
        # Largest first pixel (along, across the band) that keeps a band inside the field.
        self._row_band_max = (w - geo.band_length, h - geo.band_width)
        self._col_band_max = (h - geo.band_length, w - geo.band_width)
        # Search strips: from the field's middle outward, alternating sides (left first).
        length = min(geo.strip_length, h)
        r0 = (h - length) // 2
        strips = []
        k = 0
        while True:
            added = False
            for offset in ((0,) if k == 0 else (-k, k)):
                middle = 0.5 * w + offset * geo.strip_spacing
                c0 = int(math.floor(middle - 0.5 * geo.strip_width + 0.5))
                if 0 <= c0 <= w - geo.strip_width:
                    strips.append(Window(c0, r0, geo.strip_width, length, "strip"))
                    added = True
            if not added:
                break
            k += 1
        self.strips: tuple[Window, ...] = tuple(strips)
        self._strip_need = (geo.strip_width + 1) // 2      # dark pixels of a strip row
        lo, hi = config.strip_run_fraction
        self._run_min = lo * d
        self._run_max = hi * d
        self._square_x = np.arange(geo.square, dtype=np.float64) + 0.5
        # The strips and run limits for the compiled search (kernels.scan_strips_kernel).
        self._strip_table = np.array([(s.col0, s.row0, s.width, s.height) for s in strips],
                                     dtype=np.int64).reshape(-1, 4)
        self._run_limits = np.array([self._run_min, self._run_max], dtype=np.float64)
        self._strip_segments = np.zeros((length // 2 + 1, 2), dtype=np.float64)

    # ---- search -----------------------------------------------------------------------

    def scan_strips(self, image_flat: np.ndarray, first_strip: int, total_weight: float,
                    log: list[Window]) -> tuple[int, list[tuple[float, float]], float]:
        """The search strips from ``first_strip`` on, read until one holds a segment (compiled).

        Each strip is :meth:`scan_strip`'s segment test, done by
        ``kernels.scan_strips_kernel``; strips without a segment change nothing but the
        frame-level weight. Returns (strips read so far, the segments of the last strip
        read, ``total_weight`` plus each strip's mean coverage weight, added in order).
        """
        end, n_found, total_weight = self._kernels.scan_strips_kernel(
            self._key_flat, image_flat, self._weight_table, self._dark_table,
            self._strip_table, first_strip, total_weight, self._run_limits,
            self._strip_need, self.width_px, self._strip_segments)
        log.extend(self.strips[first_strip:end])
        found = self._strip_segments[:n_found].tolist() if n_found else []
        return end, [(col, row) for col, row in found], total_weight

    def scan_strip(self, image: np.ndarray, strip: Window,
                   log: list[Window]) -> tuple[list[tuple[float, float]], float]:
        """The paper's segment test on one search strip (readable; the reference of
        :meth:`scan_strips`).

        Returns the middles (col, row) of the runs of dark rows whose length is plausible
        for a ball (strip_run_fraction x D; shorter allowed where a run is cut by an end
        of the strip), and the mean coverage weight of the strip (a frame-level check).
        """
        log.append(strip)
        c0, r0, sw, length = strip.col0, strip.row0, strip.width, strip.height
        key = self._key[r0:r0 + length, c0:c0 + sw] + image[r0:r0 + length, c0:c0 + sw]
        prof = self._table.take(key).sum(axis=1)
        dark_rows = (prof.imag >= self._strip_need).tobytes()
        found = []
        col = c0 + 0.5 * sw
        for m in _RUN.finditer(dark_rows):
            a, b = m.span()
            n = b - a
            cut = a == 0 or b == length
            if n <= self._run_max and (n >= self._run_min or (cut and n >= 0.5 * self._run_min)):
                found.append((col, r0 + 0.5 * (a + b)))
        return found, float(prof.real.sum()) / (sw * length)

    def measure_square(self, image: np.ndarray, centre: tuple[float, float],
                       log: list[Window]) -> SquareHit | None:
        """The paper's square window: binarise, largest 8-connected dark component, its centroid.

        The window (32 x 32 scaled) is centred on ``centre`` and shifted inside the field
        at its borders. Also the coverage-weighted centroid over the component dilated by
        the subpixel margin: x = sum w_p x_p / sum w_p (x_p = pixel centres).
        """
        s = self.geometry.square
        w, h = self.width_px, self.height_px
        c0 = min(max(int(math.floor(centre[0] - 0.5 * s + 0.5)), 0), w - s)
        r0 = min(max(int(math.floor(centre[1] - 0.5 * s + 0.5)), 0), h - s)
        log.append(Window(c0, r0, s, s, "square"))
        e = self._table.take(self._key[r0:r0 + s, c0:c0 + s] + image[r0:r0 + s, c0:c0 + s])
        binary = e.imag.astype(np.uint8)
        n, labels, stats, cents = cv2.connectedComponentsWithStats(binary, connectivity=8)
        if n <= 1:
            return None
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        x, y, bw, bh, area = (int(v) for v in stats[k])
        touches = ((x == 0 and c0 > 0) or (y == 0 and r0 > 0)
                   or (x + bw == s and c0 + s < w) or (y + bh == s and r0 + s < h))
        binary_px = (c0 + float(cents[k, 0]) + 0.5, r0 + float(cents[k, 1]) + 0.5)
        centre_px, ok = binary_px, True
        if self._subpixel:
            mask = cv2.dilate((labels == k).astype(np.uint8), _KERNEL3, iterations=self._margin)
            wts = e.real * mask
            total = float(wts.sum())
            if total > 0.25 * area:
                centre_px = (c0 + float(wts.sum(axis=0) @ self._square_x) / total,
                             r0 + float(wts.sum(axis=1) @ self._square_x) / total)
            else:
                ok = False
        return SquareHit(centre_px, binary_px, area, touches, n - 1, ok)

    # ---- predicted windows ------------------------------------------------------------

    def measure_bands(self, image_flat: np.ndarray, requests: list[tuple[float, float, bool]],
                      log: list[Window]) -> list[BandHit | None]:
        """The paper's predicted windows, measured by the compiled kernel (the hot path).

        The same windows, hits and log as :meth:`measure_bands_reference`, which says what
        is measured; ``swingstrike.vision.kernels`` does it in one compiled call.
        """
        n = len(requests)
        kernels = self._kernels
        if n > len(self._kernel_int):
            self._kernel_int = np.zeros((n, kernels.N_INT), dtype=np.int64)
            self._kernel_float = np.zeros((n, kernels.N_FLOAT), dtype=np.float64)
        out_int, out_float = self._kernel_int, self._kernel_float
        kernels.measure_bands_kernel(self._key_flat, image_flat, self._weight_table,
                                     self._dark_table, np.array(requests, dtype=np.float64),
                                     self._kernel_geometry, out_int, out_float)
        ints = out_int.tolist()
        floats = out_float.tolist()
        length, width = self._band_length, self._band_width
        hits: list[BandHit | None] = []
        new = _new_tuple
        for k in range(n):
            origin, across, first, end, area, n_runs, touches, ok = ints[k]
            if requests[k][2]:
                log.append(new(Window, (origin, across, length, width, "row_band")))
            else:
                log.append(new(Window, (across, origin, width, length, "col_band")))
            if n_runs == 0:
                hits.append(None)
            else:
                binary, sub = floats[k]
                hits.append(new(BandHit, (binary, sub, end - first, area, touches == 1,
                                          n_runs, ok == 1)))
        return hits

    def measure_bands_reference(self, image_flat: np.ndarray,
                                requests: list[tuple[float, float, bool]],
                                log: list[Window]) -> list[BandHit | None]:
        """The paper's predicted windows, any number of them in one numpy pass (readable).

        Each request (col, row, along_rows): along_rows True reads the 32 x 3 window (32
        columns, 3 rows) centred at (col, row), which gives the horizontal coordinate;
        False the 3 x 32 window, which gives the vertical one. A window is shifted inside
        the field at its borders. For each: binarise, take the largest dark component
        along the band (components = runs of columns, resp. rows, holding a dark pixel:
        the 8-connected components of a 3-wide band except for a diagonal touch of its
        two outer lines only), its binary centroid and its coverage-weighted centroid
        over its extent plus the subpixel margin.

        10 numpy calls whatever the number of windows, and Python written flat; the
        reference that the compiled :meth:`measure_bands` is tested against.
        """
        floor = math.floor
        w = self.width_px
        length, width = self._band_length, self._band_width
        half_along, half_across = self._half_along, self._half_across
        starts = []
        kinds = []
        origins = []
        lo_free = []
        hi_free = []
        for col, row, along_rows in requests:
            if along_rows:
                a, c = col, row
                along_max, across_max = self._row_band_max
            else:
                a, c = row, col
                along_max, across_max = self._col_band_max
            a0 = floor(a - half_along)
            if a0 < 0:
                a0 = 0
            elif a0 > along_max:
                a0 = along_max
            x0 = floor(c - half_across)
            if x0 < 0:
                x0 = 0
            elif x0 > across_max:
                x0 = across_max
            if along_rows:
                log.append(_new_tuple(Window, (a0, x0, length, width, "row_band")))
                starts.append(x0 * w + a0)
                kinds.append(0)
            else:
                log.append(_new_tuple(Window, (x0, a0, width, length, "col_band")))
                starts.append(a0 * w + x0)
                kinds.append(1)
            origins.append(a0)
            lo_free.append(a0 > 0)
            hi_free.append(a0 < along_max)
        kinds_key = tuple(kinds)
        offsets = self._offsets_cache.get(kinds_key)
        if offsets is None:
            offsets = self._offsets_cache[kinds_key] = self._band_offsets[kinds]
        idx = offsets + np.array(starts)[:, None, None]
        key = self._key_flat.take(idx)
        np.add(key, image_flat.take(idx), out=key)
        prof = self._table.take(key).sum(axis=1)            # (n, length): weight + 1j count
        counts = prof.imag.astype(np.uint8).tobytes()
        weights = prof.real.tolist() if self._subpixel else None
        hits: list[BandHit | None] = []
        append = hits.append
        margin = self._margin
        _sum, _map, _range, _mul, new = sum, map, range, mul, _new_tuple   # local names: faster
        for k in _range(len(starts)):
            line = counts[k * length:(k + 1) * length]
            first = length - len(line.lstrip(b"\x00"))
            if first == length:
                append(None)
                continue
            end = len(line.rstrip(b"\x00"))
            n_runs = 1
            if b"\x00" in line[first:end]:
                first, end, n_runs = _largest_run(line)
            seg = line[first:end]
            area = _sum(seg)
            origin = origins[k] + 0.5                       # pixel j's centre is origin + j + 1/2
            binary = origin + _sum(_map(_mul, seg, _range(first, end))) / area
            sub = binary
            ok = True
            if weights is not None:
                lo = first - margin if first > margin else 0
                hi = end + margin if end + margin < length else length
                wk = weights[k][lo:hi]
                total = _sum(wk)
                if total > 0.25 * area:
                    sub = origin + _sum(_map(_mul, wk, _range(lo, hi))) / total
                else:
                    ok = False
            touches = (first == 0 and lo_free[k]) or (end == length and hi_free[k])
            append(new(BandHit, (binary, sub, end - first, area, touches, n_runs, ok)))
        return hits


def _largest_run(counts: bytes) -> tuple[int, int, int]:
    """(first, end, number of runs) of the run of non-zero counts with the largest sum.

    counts[j] = dark pixels in line j of a band: the run with most dark pixels is the
    component of maximum area.
    """
    best = -1
    first = end = n_runs = 0
    for m in _RUN.finditer(counts):
        n_runs += 1
        a, b = m.span()
        s = sum(counts[a:b])
        if s > best:
            best, first, end = s, a, b
    return first, end, n_runs


_new_tuple = tuple.__new__   # builds a NamedTuple without its Python-level __new__


def _describe(image: object) -> str:
    if isinstance(image, np.ndarray):
        return f"array of shape {image.shape} and dtype {image.dtype}"
    return type(image).__name__
