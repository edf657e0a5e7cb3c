"""One camera's tracking session: the Tracker, the estimator's models and the calibration.

What the tracker process does with each input, without the bus: the background answered by
the grabber's queryable fixes the field size and, with the stand calibration, each ball's
pseudo-measurement map (its model's position -> pixel) and rest pixel; the estimator's
models of each ball are kept (``EstimatorModels``) and the one of two fields ago centres a
field's predicted windows; each field is tracked and timed; a ball not found for
``NOT_FOUND_STATUS_AFTER_S`` makes the status say so. The process only decodes, calls and
publishes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from swingstrike.calibration_file import CalibrationFileError, camera_geometry, load_calibration
from swingstrike.estimation.model import MotionModel, position_at
from swingstrike.estimation.pseudo import PseudoMap
from swingstrike.msgs import Frame, MotionEstimate
from swingstrike.runtime.bus import MalformedMessage, decode
from swingstrike.stand import CameraMount
from swingstrike.vision.config import TrackerConfig
from swingstrike.vision.estimator_models import EstimatorModels
from swingstrike.vision.results import FieldResult, FrameError, NoBackgroundError
from swingstrike.vision.tracker import Tracker
from swingstrike.wire import frame_pixels, model_from_msg

Report = Callable[[str, str], None]   # (level, text)

#: A ball looked for and not found this long (s) makes the status "searching: ball N ...":
#: a field or two without it is ordinary (a merge, the string across it), seconds are not.
NOT_FOUND_STATUS_AFTER_S = 2.0
#: How long a background query waits for the grabber's answer (s).
BACKGROUND_QUERY_TIMEOUT_S = 1.0


class TrackerSession:
    """The tracker process's state and per-field work (see module docstring).

    ``calibration``: the stand calibration TOML for the pseudo-measurement maps (used when
    ``use_estimator``); ``mount``: the stand's camera mount; ``report(level, text)``: logs.
    After :meth:`process`, ``compute_us`` is how long the tracker took on that field (us).
    """

    def __init__(self, config: TrackerConfig, mount: CameraMount, calibration: str | Path,
                 use_estimator: bool, report: Report,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.tracker = Tracker(config)
        self.mount = mount
        self.use_estimator = use_estimator
        self.calibration_path = calibration
        self.maps: list[PseudoMap] | None = None
        self.models: dict[int, MotionModel] = {}    # the models used for this field
        self.history: EstimatorModels[MotionModel] = EstimatorModels()  # the recent ones
        self.has_background = False
        self.compute_us = 0.0
        self._not_found_since: float | None = None
        self._report = report
        self._clock = clock

    # -- inputs ------------------------------------------------------------------------------
    def query_background(self, session: Any, key: str) -> None:
        """Ask the grabber's queryable ``key`` (on the zenoh ``session``) for the background
        and take the first answer; a failure is a warning (the caller asks again)."""
        try:
            replies = session.get(key, timeout=BACKGROUND_QUERY_TIMEOUT_S)
            for reply in replies:
                if reply.ok is None:
                    continue
                bg = decode(reply.ok, Frame)
                self.set_background(frame_pixels(bg))
                return
        except (MalformedMessage, ValueError, zenoh.ZError) as exc:
            self._report("warning", f"background query failed: {exc}")

    def set_background(self, img: np.ndarray) -> None:
        """Take the background field (copied); with the estimator, build the balls' maps and
        rest pixels from the calibration (missing or incomplete: a warning, and the tracker
        predicts from its own fields)."""
        self.tracker.set_background(img.copy())
        h, w = img.shape
        self.has_background = True
        self._report("info", f"background {w}x{h} received")
        if self.use_estimator:
            try:
                cals = load_calibration(self.calibration_path)
                geom = camera_geometry(self.mount, self.calibration_path, w, h)
                self.maps = [PseudoMap(c, geom) for c in cals]
                self.tracker.set_rest_pixels([m.pixel(0.0, 0.0) for m in self.maps])
            except CalibrationFileError as exc:
                self._report("warning", f"{exc}; predicting from the tracker's own fields")

    def new_trial(self) -> None:
        """Forget the balls' history and models: a new trial hangs them somewhere else."""
        self.tracker.reset()
        self.models = {}
        self.history.clear()

    def add_estimate(self, est: MotionEstimate) -> None:
        """Keep the estimator's models of each ball (ValueError for an invalid one)."""
        for m in est.models:
            self.history.add(est.t_ns, m.ball, model_from_msg(m))

    def predict(self, ball: int, t_s: float) -> tuple[float, float] | None:
        """The estimator's model of ``ball`` at ``t_s``, as a pixel (None: no model)."""
        if self.maps is None:
            return None
        model = self.models.get(ball)
        if model is None or ball >= len(self.maps):
            return None
        x, y = position_at(model, t_s)
        cal = self.maps[ball].calibration
        return self.maps[ball].pixel(x - cal.rest_x_m, y - cal.rest_y_m)

    # -- one field ---------------------------------------------------------------------------
    def process(self, img: np.ndarray, exposure_ns: int, seq: int) -> FieldResult:
        """Track field ``seq`` exposed at ``exposure_ns`` (monotonic ns), its windows centred
        on the models of two fields ago; sets ``compute_us``. ValueError for a field the
        tracker cannot use or before the background."""
        self.models = self.history.for_field(exposure_ns)   # the model of two fields ago
        t0 = time.perf_counter_ns()
        try:
            result = self.tracker.process(img, exposure_ns * 1e-9,
                                          self.predict if self.models else None)
        except FrameError as exc:
            raise ValueError(f"field {seq}: {exc}") from None
        except NoBackgroundError as exc:
            raise ValueError(str(exc)) from None
        self.compute_us = (time.perf_counter_ns() - t0) / 1e3
        return result

    def status_after(self, result: FieldResult) -> str | None:
        """The status after a field: "ok" when every ball in view was found, "searching: ..."
        once one has been missing for NOT_FOUND_STATUS_AFTER_S, None (unchanged) between."""
        missing = [b.index + 1 for b in result.balls if not b.found and b.mode != "out_of_view"]
        if missing:
            if self._not_found_since is None:
                self._not_found_since = self._clock()
            elif self._clock() - self._not_found_since > NOT_FOUND_STATUS_AFTER_S:
                return f"searching: ball {', '.join(map(str, missing))} not found"
            return None
        self._not_found_since = None
        return "ok"
