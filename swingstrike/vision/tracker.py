"""The paper's section 2 tracker: strip search, predicted 32x3 / 3x32 windows, identification."""

from __future__ import annotations

import math
from collections.abc import Callable
from itertools import permutations

import numpy as np

from swingstrike.vision.config import TrackerConfig, WindowGeometry
from swingstrike.vision.predictor import ShortHorizonPredictor
from swingstrike.vision.results import (
    BallResult,
    FieldFlag,
    FieldResult,
    Flag,
    FrameError,
    Mode,
    NoBackgroundError,
    Window,
)
from swingstrike.vision.windows import BandHit, SquareHit, WindowReader

__all__ = ["Tracker", "TrackerConfig", "Flag", "FieldFlag", "FrameError", "NoBackgroundError",
           "BallResult", "FieldResult", "Window", "Predict"]

Predict = Callable[[int, float], "tuple[float, float] | None"]
"""predict(ball_index, t_s) -> predicted centre (col, row) px at time t_s, or None."""

# Flags as plain ints: IntFlag arithmetic costs microseconds in the hot path.
_WINDOW_EDGE = int(Flag.WINDOW_EDGE)
_FIELD_EDGE = int(Flag.FIELD_EDGE)
_AREA = int(Flag.AREA_IMPLAUSIBLE)
_MERGED = int(Flag.MERGED)
_RECENTRED = int(Flag.RECENTRED)
_MISSED = int(Flag.PREDICTION_MISSED)
_SEARCHED = int(Flag.SEARCHED)
_NOT_FOUND = int(Flag.NOT_FOUND)
_OWN = int(Flag.OWN_PREDICTION)
_OVERRULED = int(Flag.MODEL_OVERRULED)
_BAD_PRED = int(Flag.BAD_PREDICTION)
_MULTI = int(Flag.MULTIPLE_COMPONENTS)
_FALLBACK = int(Flag.BINARY_FALLBACK)
_UNUSABLE = _WINDOW_EDGE | _FIELD_EDGE | _AREA | _MERGED
_UNTRACKABLE = _AREA | _MERGED

# A measured ball: (centre, binary centre, area, flags, mode).
_Measured = tuple[tuple[float, float], tuple[float, float], int, int, Mode]


class Tracker:
    """Finds and follows the balls' image centres, field by field (pure logic, no I/O).

    Usage: ``Tracker(config)``, ``set_background(image)`` once (a field with no balls,
    e.g. the median of several), then ``process(field, t_s, predict)`` per field.

    For each ball, in every field:

    1. A predicted centre: from the ``predict`` callback (the estimator's motion model,
       evaluated at the field's exposure time) or, without one, from the tracker's own
       constant-acceleration fit of that ball's last three centres (so the loop runs alone).
    2. Predicted outside the field: ``"out_of_view"``, not looked for (the paper).
    3. Predicted inside: the 32 x 3 window centred there gives the horizontal coordinate,
       then the 3 x 32 window centred at that column gives the vertical one (the paper;
       ours reads both at the prediction in one pass and re-reads the second only if the
       column moved, see ``TrackerConfig.parallel_bands``). A window whose component
       touches its end is re-read once centred on it (ours).
    4. Nothing plausible in them (loss: no component, or one too short or too long for
       a ball), or no prediction: the search without prediction (in the same field, ours):
       2 x 220 strips 10 px apart from the middle of the field outward, alternating sides;
       in each, runs of dark rows of a ball's length; a 32 x 32 window at a run's middle;
       its largest dark 8-connected component's centroid is a ball centre. Strips are read
       until every ball wanted is found or all are read (350 x 220 covered).
    5. Identification: search results are assigned to the balls by least squared distance
       to their predictions; a ball with no prediction is expected near its rest point in
       the image (:meth:`Tracker.set_rest_pixels`) or, without one, in its share of the
       field (ball 0 in the left half of two). A given prediction that contradicts the
       ball's own last fields by more than ``model_disagreement_fraction`` x D is replaced
       by the tracker's own (ours).

    Windows are read as numpy slices (the predicted ones: the same rectangles gathered
    with one index array for all balls), never the whole field; their rectangles and
    total area come back in the result. Centres are reported as coverage-weighted
    centroids (ours) and as the paper's binary centroids.
    """

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = cfg = config or TrackerConfig()
        self.geometry = WindowGeometry.from_diameter(cfg.ball_diameter_px)
        self._reader: WindowReader | None = None
        self._own = [ShortHorizonPredictor(cfg.own_prediction_horizon_s, cfg.own_history_span_s)
                     for _ in range(cfg.n_balls)]
        self._needs_search = [False] * cfg.n_balls
        self._last_t: float | None = None
        d = cfg.ball_diameter_px
        self._radius = 0.5 * d
        self._merge_d2 = (cfg.merge_distance_fraction * d) ** 2
        self._near_d2 = (0.75 * d) ** 2
        self._disagree_d2 = (cfg.model_disagreement_fraction * d) ** 2
        self._rest_px: list[tuple[float, float]] | None = None
        area = math.pi * d * d / 4.0
        self._area_min = cfg.area_fraction[0] * area
        self._area_max = cfg.area_fraction[1] * area
        lo, hi = cfg.band_extent_fraction
        self._extent_min_1 = lo * d
        self._extent_min_2 = min(2.0 * lo, 0.9) * d
        self._extent_max = hi * d
        self._parallel_tolerance = cfg.parallel_tolerance_fraction * d

    # ---- state ------------------------------------------------------------------------

    def set_background(self, image: np.ndarray) -> None:
        """Capture the background (a field without balls); fixes the field size. FrameError."""
        self._reader = WindowReader(image, self.config)
        self.reset()

    def set_rest_pixels(self, rest_px: list[tuple[float, float]] | None) -> None:
        """Where each ball hangs at rest in the image (col, row) px, from the stand
        calibration: a ball with no prediction is then identified by its distance to its
        own rest point (None: by its share of the field, see :meth:`_identify`)."""
        if rest_px is None:
            self._rest_px = None
            return
        pts = [_as_point(p) for p in rest_px]
        if len(pts) != self.config.n_balls or any(p is None for p in pts):
            raise ValueError(f"set_rest_pixels needs {self.config.n_balls} finite (col, row) "
                             f"points, got {rest_px!r}")
        self._rest_px = pts  # type: ignore[assignment]

    @property
    def has_background(self) -> bool:
        """True once a background is set."""
        return self._reader is not None

    @property
    def strips(self) -> tuple[Window, ...]:
        """The search strips in the order they are read (empty before a background is set)."""
        return self._reader.strips if self._reader is not None else ()

    def reset(self) -> None:
        """Forget every ball's history (the next fields search from scratch)."""
        for p in self._own:
            p.clear()
        self._needs_search = [False] * self.config.n_balls
        self._last_t = None

    def own_prediction(self, index: int, t_s: float) -> tuple[float, float] | None:
        """The tracker's own short-horizon prediction of ball ``index`` at ``t_s`` (col, row) px."""
        return self._own[index].predict(t_s)

    # ---- one field --------------------------------------------------------------------

    def process(self, image: np.ndarray, t_s: float,
                predict: Predict | None = None) -> FieldResult:
        """Find the balls in one field stamped ``t_s`` (s, mid-exposure); see the module docstring.

        ``predict(i, t_s)`` returns ball i's predicted centre (col, row) px, or None.
        Raises FrameError for an image of the wrong type, shape or size, ValueError for a
        non-finite t_s, NoBackgroundError before ``set_background``; an exception raised by
        ``predict`` propagates. A prediction that is not two finite numbers is ignored
        (flag BAD_PREDICTION). The tracker's state changes only when a field is processed.
        """
        reader = self._reader
        if reader is None:
            raise NoBackgroundError("Tracker.process before set_background: capture a field "
                                    "without balls first")
        field_flags = 0
        if (not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 2
                or image.shape[0] != reader.height_px or image.shape[1] != reader.width_px):
            raise FrameError(self._frame_problem(image))
        if not image.flags.c_contiguous:
            image = np.ascontiguousarray(image)
            field_flags |= int(FieldFlag.COPIED_INPUT)
        t_s = float(t_s)
        if not math.isfinite(t_s):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        if self._last_t is not None and t_s < self._last_t:
            for p in self._own:
                p.clear()
            field_flags |= int(FieldFlag.TIME_REWIND)
        self._last_t = t_s

        cfg = self.config
        n = cfg.n_balls
        w, h = reader.width_px, reader.height_px
        log: list[Window] = []
        flags = [0] * n
        preds: list[tuple[float, float] | None] = [None] * n
        for i in range(n):
            p = None
            own = self._own[i].predict(t_s)
            if predict is not None:
                raw = predict(i, t_s)
                if raw is not None:
                    p = _as_point(raw)
                    if p is None:
                        flags[i] |= _BAD_PRED
            if (p is not None and own is not None
                    and (p[0] - own[0]) ** 2 + (p[1] - own[1]) ** 2 > self._disagree_d2):
                p = None
                flags[i] |= _OVERRULED
            if p is None:
                p = own
                if p is not None:
                    flags[i] |= _OWN
            preds[i] = p

        results: list[BallResult | None] = [None] * n
        measured: dict[int, _Measured] = {}
        windowed = []
        wanted = []
        for i, p in enumerate(preds):
            if p is None:
                wanted.append(i)
            elif not (0.0 <= p[0] < w and 0.0 <= p[1] < h):
                results[i] = BallResult(i, False, "out_of_view", flags=flags[i], predicted_px=p)
                self._needs_search[i] = False
            elif self._needs_search[i]:
                wanted.append(i)
            else:
                windowed.append(i)
        if windowed:
            missed = self._predicted_windows(image, windowed, preds, flags, measured, log)
            for i in missed:
                flags[i] |= _MISSED
                if cfg.search_in_same_field:
                    wanted.append(i)
                else:
                    self._needs_search[i] = True
                    results[i] = BallResult(i, False, "lost", flags=flags[i], predicted_px=preds[i])
        if wanted:
            wanted.sort()
            hits, mean_weight = self._search(image, len(wanted), measured, log)
            if mean_weight > 0.5:
                field_flags |= int(FieldFlag.TOO_DARK)
            elif mean_weight < -0.5:
                field_flags |= int(FieldFlag.TOO_BRIGHT)
            assignment = self._identify(wanted, hits, preds, w)
            for i in wanted:
                flags[i] |= _SEARCHED
                self._needs_search[i] = False
                k = assignment.get(i)
                if k is None:
                    flags[i] |= _NOT_FOUND
                    results[i] = BallResult(i, False, "lost", flags=flags[i], predicted_px=preds[i])
                else:
                    measured[i] = self._square_measurement(hits[k])

        if len(measured) > 1:
            self._flag_merged(measured)
        r = self._radius
        for i, (centre, binary, area, f, mode) in measured.items():
            f |= flags[i]
            if not (r <= centre[0] <= w - r and r <= centre[1] <= h - r):
                f |= _FIELD_EDGE
            if not f & _UNTRACKABLE:          # edge-biased centres still place windows well
                self._own[i].add(t_s, centre[0], centre[1])
            results[i] = BallResult(i, True, mode, centre, binary, area, f,
                                    preds[i] if i in windowed else None)
        pixels = 0
        for win in log:
            pixels += win.width * win.height
        return FieldResult(t_s, tuple(results), log, pixels, field_flags,  # type: ignore[arg-type]
                           w, h)

    # ---- predicted windows ------------------------------------------------------------

    def _predicted_windows(self, image: np.ndarray, balls: list[int],
                           preds: list[tuple[float, float] | None], flags: list[int],
                           measured: dict[int, _Measured], log: list[Window]) -> list[int]:
        """32 x 3 then 3 x 32 windows at the predictions; fills ``measured``, returns the missed.

        The paper reads the 3 x 32 window at the column the 32 x 3 one found. A disc's
        vertical profile is symmetric about its centre row in any column band, so with
        ``parallel_bands`` (ours) both windows of every ball are read in one pass at the
        prediction, and the 3 x 32 one is read again at the found column only when that
        column is more than parallel_tolerance_fraction x D from the predicted one.
        """
        reader = self._reader
        assert reader is not None
        cfg = self.config
        subpixel = cfg.subpixel
        recentre = cfg.recentre
        parallel = cfg.parallel_bands
        flat = image.reshape(-1)
        requests = [(preds[i][0], preds[i][1], True) for i in balls]      # type: ignore[index]
        if parallel:
            requests += [(preds[i][0], preds[i][1], False) for i in balls]  # type: ignore[index]
        hits = reader.measure_bands(flat, requests, log)
        n = len(balls)
        tol = self._parallel_tolerance
        lo, hi = self._extent_min_1, self._extent_max
        missed = []
        # (i, first band, column, second band or None = to be read at that column)
        found: list[tuple[int, BandHit, float, BandHit | None]] = []
        for k in range(n):
            i = balls[k]
            hit = hits[k]
            p = preds[i]
            assert p is not None
            if recentre and hit is not None and hit.touches_window:
                flags[i] |= _RECENTRED
                again = reader.measure_bands(flat, [(hit.binary, p[1], True)], log)[0]
                if again is not None:
                    hit = again
            if hit is None or not lo <= hit.extent <= hi:
                missed.append(i)
                continue
            col = hit.subpixel if subpixel else hit.binary
            second = hits[n + k] if parallel and abs(col - p[0]) <= tol else None
            found.append((i, hit, col, second))
        if not found:
            return missed
        sequential = [(col, preds[i][1], False)  # type: ignore[index]
                      for i, _, col, second in found if second is None]
        if sequential:
            seq_hits = iter(reader.measure_bands(flat, sequential, log))
            found = [(i, h1, col, next(seq_hits) if second is None else second)
                     for i, h1, col, second in found]
        lo = self._extent_min_2
        for i, h1, col, hit in found:
            if recentre and hit is not None and hit.touches_window:
                flags[i] |= _RECENTRED
                again = reader.measure_bands(flat, [(col, hit.binary, False)], log)[0]
                if again is not None:
                    hit = again
            if hit is None or not lo <= hit.extent <= hi:
                missed.append(i)
                continue
            f = 0
            if h1.touches_window or hit.touches_window:
                f = _WINDOW_EDGE
            if h1.n_components > 1 or hit.n_components > 1:
                f |= _MULTI
            if not (h1.subpixel_ok and hit.subpixel_ok):
                f |= _FALLBACK
            measured[i] = ((col, hit.subpixel if subpixel else hit.binary),
                           (h1.binary, hit.binary), hit.area, f, "predicted")
        return missed

    # ---- search -----------------------------------------------------------------------

    def _search(self, image: np.ndarray, n_wanted: int, measured: dict[int, _Measured],
                log: list[Window]) -> tuple[list[SquareHit], float]:
        """Strips from the middle outward until ``n_wanted`` new balls are found; mean weight."""
        reader = self._reader
        assert reader is not None
        taken = [m[0] for m in measured.values()]
        hits: list[SquareHit] = []
        total_weight = 0.0
        n_strips = 0
        near2 = self._near_d2
        flat = image.reshape(-1)
        while n_strips < len(reader.strips):
            # the strips up to the next one with a segment (one strip at a time, in effect)
            n_strips, segments, total_weight = reader.scan_strips(flat, n_strips, total_weight,
                                                                  log)
            for seg in segments:
                if _near(seg, taken, near2) or _near(seg, [hit.centre_px for hit in hits], near2):
                    continue
                hit = self._square(image, seg, log)
                if hit is None or _near(hit.centre_px, taken, near2) \
                        or _near(hit.centre_px, [h.centre_px for h in hits], near2):
                    continue
                if hit.area < self._area_min and not self._at_border(hit.centre_px):
                    continue                                 # a speck, not a ball
                hits.append(hit)
            if len(hits) >= n_wanted:
                break
        return hits, total_weight / max(n_strips, 1)

    def _square(self, image: np.ndarray, centre: tuple[float, float],
                log: list[Window]) -> SquareHit | None:
        """The square window at ``centre``; re-read (up to twice) on its component at an edge."""
        reader = self._reader
        assert reader is not None
        hit = reader.measure_square(image, centre, log)
        if self.config.recentre:
            for _ in range(2):
                if hit is None or not hit.touches_window:
                    break
                again = reader.measure_square(image, hit.binary_px, log)
                if again is None:
                    break
                hit = again._replace(recentred=True)
        return hit

    def _square_measurement(self, hit: SquareHit) -> _Measured:
        """A search hit as a measurement, with its quality flags."""
        f = _SEARCHED
        if hit.recentred:
            f |= _RECENTRED
        if hit.n_components > 1:
            f |= _MULTI
        if hit.touches_window:
            f |= _WINDOW_EDGE
        if not self._area_min <= hit.area <= self._area_max:
            f |= _AREA
            if hit.area > self._area_max and self.config.n_balls > 1:
                f |= _MERGED
        if not hit.subpixel_ok:
            f |= _FALLBACK
        centre = hit.centre_px if self.config.subpixel else hit.binary_px
        return centre, hit.binary_px, hit.area, f, "search"

    def _identify(self, wanted: list[int], hits: list[SquareHit],
                  preds: list[tuple[float, float] | None], width_px: int) -> dict[int, int]:
        """Assign search hits to the wanted balls: ball index -> hit index.

        Minimises the sum over assigned balls of the squared distance to the ball's
        prediction or, without one, to its rest point in the image when the calibration
        gave it (:meth:`set_rest_pixels`), else of the squared column distance to the
        middle of its share of the field (ball i of n: col = W (i + 1/2) / n); leaving a
        ball unassigned costs more than any distance.
        """
        if not hits:
            return {}
        n = self.config.n_balls
        unassigned = 4.0 * (width_px * width_px + 1e6)

        def cost(i: int, k: int) -> float:
            c = hits[k].centre_px
            p = preds[i]
            if p is None and self._rest_px is not None:
                p = self._rest_px[i]
            if p is not None:
                return (c[0] - p[0]) ** 2 + (c[1] - p[1]) ** 2
            return (c[0] - width_px * (i + 0.5) / n) ** 2

        slots = list(range(len(hits))) + [-1] * len(wanted)
        best: tuple[float, tuple[int, ...]] | None = None
        for perm in set(permutations(slots, len(wanted))):
            total = sum(unassigned if k < 0 else cost(i, k) for i, k in zip(wanted, perm))
            if best is None or total < best[0]:
                best = (total, perm)
        assert best is not None
        return {i: k for i, k in zip(wanted, best[1]) if k >= 0}

    def _flag_merged(self, measured: dict[int, _Measured]) -> None:
        """Flag balls whose centres are closer than merge_distance_fraction x D."""
        items = list(measured.items())
        for a in range(len(items)):
            for b in range(a + 1, len(items)):
                (i, mi), (j, mj) = items[a], items[b]
                dx = mi[0][0] - mj[0][0]
                dy = mi[0][1] - mj[0][1]
                if dx * dx + dy * dy < self._merge_d2:
                    measured[i] = mi[:3] + (mi[3] | _MERGED,) + mi[4:]  # type: ignore[assignment]
                    measured[j] = mj[:3] + (mj[3] | _MERGED,) + mj[4:]  # type: ignore[assignment]
                    items[a] = (i, measured[i])
                    items[b] = (j, measured[j])

    def _at_border(self, centre: tuple[float, float]) -> bool:
        reader = self._reader
        assert reader is not None
        r = self._radius
        return not (r <= centre[0] <= reader.width_px - r
                    and r <= centre[1] <= reader.height_px - r)

    def _frame_problem(self, image: object) -> str:
        reader = self._reader
        assert reader is not None
        expected = f"a {reader.width_px} x {reader.height_px} (W x H) 2-D uint8 field"
        if not isinstance(image, np.ndarray):
            return f"expected {expected}, got {type(image).__name__}"
        if image.size == 0:
            return f"expected {expected}, got an empty array of shape {image.shape}"
        return f"expected {expected}, got shape {image.shape} dtype {image.dtype}"


def _as_point(raw: object) -> tuple[float, float] | None:
    """A prediction as two finite floats, or None if it is anything else."""
    try:
        c, r = raw  # type: ignore[misc]
        c = float(c)
        r = float(r)
    except (TypeError, ValueError):
        return None
    if math.isfinite(c) and math.isfinite(r):
        return c, r
    return None


def _near(p: tuple[float, float], others: list[tuple[float, float]], d2: float) -> bool:
    for q in others:
        dx = p[0] - q[0]
        dy = p[1] - q[1]
        if dx * dx + dy * dy < d2:
            return True
    return False
