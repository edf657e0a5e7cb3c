"""The camera model: pixel (col, row) <-> centred (j1, j2) <-> image-plane mm (x', y').

The one place where a pixel becomes an image-plane millimetre and back, for the simulated
camera (which renders through it), the tracker (which reports through it) and the
estimator (whose pseudo-measurement (4.1) starts from it: swingstrike.estimation.pseudo
goes on from image-plane mm to the deflection from rest). The field size and the pixel
pitch are the stand description's camera mount (swingstrike.stand.CameraMount).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from swingstrike.stand import CameraMount, packaged_stand

# A scalar or an array of them: every function here is plain arithmetic, so both work.
Coord = TypeVar("Coord", float, np.ndarray)


def centred_px(col_px: Coord, row_px: Coord, width_px: int, height_px: int) -> tuple[Coord, Coord]:
    """The paper's centred indices of a pixel position (docs/conventions.md).

    j1 = col - W/2,  j2 = row - H/2, with (col, row) the float position whose pixel (c, r)
    covers [c, c+1) x [r, r+1); for 350 x 270 the pixel centres span
    -174.5 <= j1 <= 174.5, -134.5 <= j2 <= 134.5.
    """
    return col_px - 0.5 * width_px, row_px - 0.5 * height_px


def pixel_of_centred(j1: Coord, j2: Coord, width_px: int, height_px: int) -> tuple[Coord, Coord]:
    """Inverse of :func:`centred_px`: (col, row) = (j1 + W/2, j2 + H/2)."""
    return j1 + 0.5 * width_px, j2 + 0.5 * height_px


def image_plane_mm(col_px: Coord, row_px: Coord, width_px: int, height_px: int,
                   pixel_pitch_mm: float) -> tuple[Coord, Coord]:
    """The paper's image-plane millimetres (x', y') of a pixel position.

    x' = j1 sp,  y' = -j2 sp  (sp = the pixel pitch, CameraMount.pixel_pitch_mm), so x' grows to the
    right of the field and y' upwards, like the stand's x and y.
    """
    j1, j2 = centred_px(col_px, row_px, width_px, height_px)
    return j1 * pixel_pitch_mm, -j2 * pixel_pitch_mm


def pixel_of_image_plane(x_mm: Coord, y_mm: Coord, width_px: int, height_px: int,
                         pixel_pitch_mm: float) -> tuple[Coord, Coord]:
    """Inverse of :func:`image_plane_mm`: col = x'/sp + W/2, row = -y'/sp + H/2."""
    return pixel_of_centred(x_mm / pixel_pitch_mm, -y_mm / pixel_pitch_mm, width_px, height_px)


@dataclass(frozen=True)
class CameraGeometry:
    """The image field and where the optical axis meets the stand (docs/conventions.md).

    Pixel (col, row) floats, row 0 at the top; centred indices j1 = col - W/2,
    j2 = row - H/2; image-plane millimetres x' = j1 sp, y' = -j2 sp. ``axis_x_m``,
    ``axis_y_m``: stand-frame horizontal position of the optical axis (the stand origin is
    defined directly below the optical centre, so 0, 0 unless calibration found an offset).
    Build it from the stand's camera mount: :meth:`of` (or :meth:`packaged`).
    """

    width_px: int
    height_px: int
    pixel_pitch_mm: float
    axis_x_m: float = 0.0
    axis_y_m: float = 0.0

    @classmethod
    def of(cls, mount: CameraMount, axis_x_m: float = 0.0, axis_y_m: float = 0.0,
           width_px: int | None = None, height_px: int | None = None) -> CameraGeometry:
        """The geometry of a mounted camera; ``width_px``/``height_px`` give the size of the
        fields it actually sends when that is known (default: the mount's)."""
        return cls(width_px=mount.width_px if width_px is None else width_px,
                   height_px=mount.height_px if height_px is None else height_px,
                   pixel_pitch_mm=mount.pixel_pitch_mm, axis_x_m=axis_x_m, axis_y_m=axis_y_m)

    @classmethod
    def packaged(cls, axis_x_m: float = 0.0, axis_y_m: float = 0.0) -> CameraGeometry:
        """The geometry of the packaged stand's camera."""
        return cls.of(packaged_stand().camera, axis_x_m, axis_y_m)

    def image_plane_mm(self, col_px: float, row_px: float) -> tuple[float, float]:
        """Image-plane mm (x', y') of a pixel position: :func:`image_plane_mm` of this field."""
        return image_plane_mm(col_px, row_px, self.width_px, self.height_px, self.pixel_pitch_mm)

    def pixel_of_image_plane(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """Pixel position (col, row) of image-plane mm: :func:`pixel_of_image_plane`."""
        return pixel_of_image_plane(x_mm, y_mm, self.width_px, self.height_px,
                                    self.pixel_pitch_mm)
