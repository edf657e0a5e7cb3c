"""What the tracker reports for a field: per-ball centres, modes, quality flags, windows read."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Literal, NamedTuple

from swingstrike.camera_model import centred_px, image_plane_mm

Mode = Literal["search", "predicted", "lost", "out_of_view"]
"""How a ball was handled in a field (the bus's TrackMode):

- ``"search"``: found by the search without prediction (strips, then a square window);
- ``"predicted"``: found in the predicted windows (32 x 3, then 3 x 32);
- ``"lost"``: looked for (predicted windows and/or the search) and not found;
- ``"out_of_view"``: the prediction puts its centre outside the field: not looked for.
"""


class FrameError(ValueError):
    """An image the tracker cannot use (wrong size, type, shape, empty); says what was expected."""


class NoBackgroundError(RuntimeError):
    """``Tracker.process`` called before ``Tracker.set_background``."""


class Flag(enum.IntFlag):
    """Quality flags of one ball in one field (``BallResult.flags``; bus: BallObservation.flags).

    The first four make a measurement unusable for estimation (see ``BallResult.usable``);
    the others say what the tracker did.
    """

    WINDOW_EDGE = 1 << 0          # the component touches the window's edge: centre may be biased
    FIELD_EDGE = 1 << 1           # the ball image touches the field's border: partly outside
    AREA_IMPLAUSIBLE = 1 << 2     # component too small or too large for one ball
    MERGED = 1 << 3               # its image runs into the other ball's
    RECENTRED = 1 << 4            # a window was re-read centred on its first result
    PREDICTION_MISSED = 1 << 5    # the predicted windows found nothing plausible
    SEARCHED = 1 << 6             # the strip search ran for this ball in this field
    NOT_FOUND = 1 << 7            # searched the whole field without finding it
    OWN_PREDICTION = 1 << 8       # windows placed by the tracker's own short-horizon predictor
    BAD_PREDICTION = 1 << 9       # the given predictor returned something unusable: ignored
    MULTIPLE_COMPONENTS = 1 << 10  # the window held several dark components: the largest taken
    BINARY_FALLBACK = 1 << 11     # the coverage weights summed to nothing: binary centre reported
    MODEL_OVERRULED = 1 << 12     # the given prediction contradicted the ball's last fields: own used


UNUSABLE = Flag.WINDOW_EDGE | Flag.FIELD_EDGE | Flag.AREA_IMPLAUSIBLE | Flag.MERGED
_UNUSABLE = int(UNUSABLE)


class FieldFlag(enum.IntFlag):
    """Flags of a whole field (``FieldResult.flags``)."""

    TOO_DARK = 1 << 0             # the strips read were far darker than the background
    TOO_BRIGHT = 1 << 1           # ... far brighter (all white, overexposed, lights changed)
    TIME_REWIND = 1 << 2          # t_s went backwards: the tracker's own history was dropped
    COPIED_INPUT = 1 << 3         # the image was not C-contiguous and was copied whole


class Window(NamedTuple):
    """A rectangle the tracker read: columns col0 .. col0+width-1, rows row0 .. row0+height-1.

    kind: ``"strip"`` (search), ``"square"`` (32 x 32 around a segment), ``"row_band"``
    (32 x 3, gives the horizontal coordinate), ``"col_band"`` (3 x 32, the vertical one).
    """

    col0: int
    row0: int
    width: int
    height: int
    kind: str


@dataclass(slots=True)
class BallResult:
    """One ball in one field.

    index: 0 = ball 1 (the struck ball, at -x on the stand), 1 = ball 2.
    found: a centre was measured (see ``flags`` / ``usable`` for its quality).
    centre_px: (col, row) px, float, in the pixel convention of docs/conventions.md: the
      coverage-weighted centroid, or the binary one if ``TrackerConfig.subpixel`` is off.
    centre_binary_px: the paper's centroid of the binarised component.
    area_px: pixel count of the dark component in the window that gave the centre (the
      32 x 32 window: ~pi D^2/4; the last predicted band: ~3 D).
    predicted_px: where the predicted windows were centred, if they were used.
    """

    index: int
    found: bool
    mode: Mode
    centre_px: tuple[float, float] | None = None
    centre_binary_px: tuple[float, float] | None = None
    area_px: int = 0
    flags: int = 0
    predicted_px: tuple[float, float] | None = None

    @property
    def usable(self) -> bool:
        """Found, and none of the flags that bias a centre (edges, implausible area, merged)."""
        return self.found and not (self.flags & _UNUSABLE)

    def flag_names(self) -> list[str]:
        """The names of the flags set, for logs and tests."""
        return [f.name for f in Flag if self.flags & f and f.name is not None]


@dataclass(slots=True)
class FieldResult:
    """What the tracker saw in one field stamped ``t_s``.

    balls: one BallResult per ball, in index order. windows: every rectangle read, in
    order. pixels_read: their total area (the paper's grabber cost was proportional
    to it). flags: FieldFlag bits. width_px, height_px: the field.
    """

    t_s: float
    balls: tuple[BallResult, ...]
    windows: list[Window]
    pixels_read: int
    flags: int
    width_px: int
    height_px: int

    def centred_px(self, index: int) -> tuple[float, float] | None:
        """The paper's centred (j1, j2) of ball ``index``: j1 = col - W/2, j2 = row - H/2."""
        c = self.balls[index].centre_px
        return None if c is None else centred_px(c[0], c[1], self.width_px, self.height_px)

    def image_plane_mm(self, index: int, pixel_pitch_mm: float) -> tuple[float, float] | None:
        """The paper's image-plane (x', y') mm of ball ``index``: x' = j1 sp, y' = -j2 sp."""
        c = self.balls[index].centre_px
        if c is None:
            return None
        return image_plane_mm(c[0], c[1], self.width_px, self.height_px, pixel_pitch_mm)
