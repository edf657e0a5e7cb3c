"""The motion estimator (section 4): ball image centres in, per-ball motion models out."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from math import hypot, isfinite

import numpy as np

from swingstrike.estimation.dynamics import PendulumParams, propagate
from swingstrike.estimation.linear import (
    ACCEPTED,
    INCONSISTENT_START,
    OUTLIER,
    PENDING,
    STRIKE,
    BallFit,
    LinearFitConfig,
)
from swingstrike.estimation.model import MotionModel, position_at
from swingstrike.estimation.nonlinear import (
    NonlinearConfig,
    NonlinearTrack,
    NotPhysical,
    nonlinear_model,
)
from swingstrike.camera_model import CameraGeometry
from swingstrike.estimation.pseudo import BallCalibration, PseudoConfig, PseudoMap

MODEL_KINDS = ("linear", "nonlinear", "auto")

#: Every reason :meth:`Estimator.add_observation` can record, in counter order.
REASONS = (
    ACCEPTED,             # in the fit; a model was published
    PENDING,              # in the fit; not yet min_measurements within init_window_s
    "unknown_ball",       # ball index not in the calibrations: rejected
    "non_finite",         # NaN or infinite time or pixel: rejected
    "time_backwards",     # earlier than this ball's previous observation: rejected
    "duplicate_time",     # same time as this ball's previous observation: rejected
    "out_of_range",       # pseudo-measurement farther than max_deflection_m from rest: rejected
    "swapped",            # matches another ball's prediction far better: rejected
    OUTLIER,              # outside the gate: rejected
    INCONSISTENT_START,   # the first measurements disagree: oldest dropped, not published
    STRIKE,               # a run of outliers fitting a new motion: fit restarted on it
    "long_gap",           # no accepted measurement for max_gap_s: fit restarted (handled)
    "nonlinear_fallback",  # nonlinear fit failed: the linear model was published instead
)


@dataclass(frozen=True)
class EstimatorConfig:
    """Options of the estimator.

    model_kind: "linear" (the paper), "nonlinear" (spherical pendulum), or "auto":
      nonlinear once the orbit's sqrt(A^2 + B^2) (A, B its semi-axes, from the linear fit)
      reaches nonlinear_threshold_m, for the rest of that motion.
    max_gap_s: a measurement this long after the fit's last accepted one restarts the fit.
    duplicate_tol_s: observations of one ball closer in time than this are duplicates.
    swap_ratio: an observation is another ball's when it is outside its own gate, inside
      the other ball's gate, and swap_ratio times closer to the other ball's prediction.
    max_deflection_m: pseudo-measurements farther from rest are rejected as out of range.
    nonlinear_min_interval_s: the nonlinear model is re-fitted, and published, at most this
      often (s of exposure time). Every measurement still enters the linear fit at once,
      and the nonlinear track at its next refit, all those since the last one together in
      one solve (NonlinearTrack.add_many). At high field rates this keeps the estimator's
      cost per field far below the field period, and the motion estimates it publishes
      (which the planner, tracker, scene and recorder all receive) at most 1 / this per
      second. 0 refits every time.
    """

    model_kind: str = "auto"
    nonlinear_threshold_m: float = 0.05
    max_gap_s: float = 1.5
    duplicate_tol_s: float = 1e-6
    swap_ratio: float = 4.0
    max_deflection_m: float = 1.0
    nonlinear_min_interval_s: float = 0.0
    linear: LinearFitConfig = field(default_factory=LinearFitConfig)
    nonlinear: NonlinearConfig = field(default_factory=NonlinearConfig)
    pseudo: PseudoConfig = field(default_factory=PseudoConfig)
    camera: CameraGeometry = field(default_factory=CameraGeometry.packaged)

    def __post_init__(self) -> None:
        if self.model_kind not in MODEL_KINDS:
            raise ValueError(f"EstimatorConfig.model_kind must be one of {MODEL_KINDS}, "
                             f"got {self.model_kind!r}")
        if not self.max_gap_s > 0.0:
            raise ValueError("EstimatorConfig.max_gap_s must be > 0")


class _Ball:
    """Per-ball state of the estimator."""

    def __init__(self, index: int, cal: BallCalibration, cfg: EstimatorConfig) -> None:
        self.index = index
        self.cal = cal
        self.map = PseudoMap(cal, cfg.camera, cfg.pseudo)
        self.fit = BallFit(cal.alpha_per_s, cal.omega_rad_s, cfg.linear)
        self.pendulum = PendulumParams(cal.string_length_m, cal.alpha_per_s, cal.omega_rad_s,
                                       cal.quad_drag_per_m)
        self.model: MotionModel | None = None
        self.last_t: float | None = None
        self.nonlinear = cfg.model_kind == "nonlinear"
        self.segment = self.fit.segment
        self.last_nonlinear_s = float("-inf")
        self.track: NonlinearTrack | None = None   # the nonlinear fit, refined incrementally

    def restart(self, cfg: EstimatorConfig) -> None:
        self.fit.restart()
        self.new_segment(cfg)

    def new_segment(self, cfg: EstimatorConfig) -> None:
        self.model = None
        self.track = None
        self.nonlinear = cfg.model_kind == "nonlinear"
        self.segment = self.fit.segment


class Estimator:
    """Turns ball image centres into per-ball motion models (paper section 4, plus validation).

    ``calibrations[i]`` belongs to ball index i (by convention index 0 is the paper's
    ball 1, the one the arm strikes). Each observation (ball, t_s, col_px, row_px) is
    validated, mapped to a pseudo-measurement (dx, dy) by :class:`PseudoMap`, checked
    against the other balls' predictions (swap) and its own gate, and added to the
    ball's linear fit in O(1); when the ball's model kind is nonlinear the spherical
    pendulum is then re-fitted to the recent window, warm-started from the previous
    model. Every outcome is counted under a reason of :data:`REASONS`; a rejected
    observation never changes any model.
    """

    def __init__(self, config: EstimatorConfig, calibrations: Sequence[BallCalibration]) -> None:
        if not calibrations:
            raise ValueError("Estimator needs at least one BallCalibration")
        self.config = config
        self._balls = [_Ball(i, c, config) for i, c in enumerate(calibrations)]
        self._counts = dict.fromkeys(REASONS, 0)
        self.last_reason = ""

    # ---- queries ----------------------------------------------------------------------

    @property
    def counters(self) -> dict[str, int]:
        """Count of every reason so far (a copy)."""
        return dict(self._counts)

    def model(self, ball: int) -> MotionModel | None:
        """The ball's currently published model (None before the first one or after a restart)."""
        return self._balls[ball].model

    def pseudo_map(self, ball: int) -> PseudoMap:
        """The ball's pixel <-> pseudo-measurement map."""
        return self._balls[ball].map

    def reset(self, ball: int | None = None) -> None:
        """Forget the motion of one ball (or all)."""
        for b in self._balls if ball is None else [self._balls[ball]]:
            b.restart(self.config)
            b.last_t = None

    # ---- input ------------------------------------------------------------------------

    def _count(self, reason: str) -> None:
        self._counts[reason] += 1
        self.last_reason = reason

    def add_observation(self, ball: int, t_s: float, col_px: float, row_px: float
                        ) -> MotionModel | None:
        """Add a ball image centre (col, row) px seen at exposure time t_s.

        Returns the newly published model of that ball, or None when nothing new is
        published (rejected, or not yet enough measurements); ``last_reason`` says why.
        """
        if not (0 <= ball < len(self._balls)) or ball != int(ball):
            self._count("unknown_ball")
            return None
        if not (isfinite(t_s) and isfinite(col_px) and isfinite(row_px)):
            self._count("non_finite")
            return None
        b = self._balls[ball]
        dx, dy = b.map.deflection(col_px, row_px)
        return self._add(b, t_s, dx, dy, (col_px, row_px))

    def add_pseudo_measurement(self, ball: int, t_s: float, dx_m: float, dy_m: float
                               ) -> MotionModel | None:
        """Add a pseudo-measurement (deflection dx, dy m) directly (tools, benches, replay)."""
        if not (0 <= ball < len(self._balls)) or ball != int(ball):
            self._count("unknown_ball")
            return None
        if not (isfinite(t_s) and isfinite(dx_m) and isfinite(dy_m)):
            self._count("non_finite")
            return None
        return self._add(self._balls[ball], t_s, dx_m, dy_m, None)

    def _add(self, b: _Ball, t_s: float, dx: float, dy: float,
             pixel: tuple[float, float] | None) -> MotionModel | None:
        cfg = self.config
        if b.last_t is not None:
            if t_s < b.last_t - cfg.duplicate_tol_s:
                self._count("time_backwards")
                return None
            if abs(t_s - b.last_t) <= cfg.duplicate_tol_s:
                self._count("duplicate_time")
                return None
        if not (isfinite(dx) and isfinite(dy)) or hypot(dx, dy) > cfg.max_deflection_m:
            self._count("out_of_range")
            return None
        b.last_t = t_s
        fit = b.fit
        if fit.fit.n and t_s - fit.fit.last_s > cfg.max_gap_s:
            b.restart(cfg)
            self._counts["long_gap"] += 1
        gate = fit.gate(b.model, t_s, dx, dy) if fit.ready else None
        if (gate is None or gate[0] > gate[1]) and self._swapped(b, t_s, dx, dy, pixel, gate):
            self._count("swapped")
            return None
        outcome = fit.add(t_s, dx, dy, b.model, gate)
        if outcome in (OUTLIER, PENDING, INCONSISTENT_START):
            self._count(outcome)
            return None
        if fit.segment != b.segment:        # STRIKE: a new motion
            b.new_segment(cfg)
        prev, b.model = b.model, self._publish(b, t_s)
        self._count(outcome)
        return b.model if b.model is not prev else None

    def _swapped(self, b: _Ball, t_s: float, dx: float, dy: float,
                 pixel: tuple[float, float] | None, gate: tuple[float, float] | None) -> bool:
        """True when the observation belongs to another ball (see EstimatorConfig.swap_ratio).

        The pixel is re-read with the other ball's map (its own rest image and sphere), so
        the comparison is the one that ball's estimator would make.
        """
        others = [o for o in self._balls if o is not b and o.model is not None]
        if not others:
            return False
        e_own = gate[0] if gate is not None else float("inf")
        col, row = pixel if pixel is not None else b.map.pixel(dx, dy)
        for o in others:
            assert o.model is not None
            ox, oy = o.map.position(col, row)
            px, py = position_at(o.model, t_s)
            e_other = hypot(ox - px, oy - py)
            if (e_other <= o.fit.gate_radius(o.model, t_s)
                    and e_other * self.config.swap_ratio < e_own):
                return True
        return False

    # ---- publication ------------------------------------------------------------------

    def _publish(self, b: _Ball, t_s: float) -> MotionModel:
        cfg = self.config
        lin = b.fit.fit
        if cfg.model_kind == "auto" and not b.nonlinear:
            b.nonlinear = lin.amplitude(t_s) >= cfg.nonlinear_threshold_m
        if not b.nonlinear:
            return lin.model(b.index, b.cal.rest_x_m, b.cal.rest_y_m)
        prev = b.model
        if (prev is not None and prev.kind == "nonlinear"
                and t_s - b.last_nonlinear_s < cfg.nonlinear_min_interval_s):
            return prev                       # still the current model: refit later
        try:
            refined = self._refine(b, t_s)
            b.last_nonlinear_s = t_s
            return self._nonlinear(b, refined)
        except (NotPhysical, np.linalg.LinAlgError, FloatingPointError, ValueError):
            b.track = None                    # start the nonlinear fit again next time
            self._counts["nonlinear_fallback"] += 1
            return lin.model(b.index, b.cal.rest_x_m, b.cal.rest_y_m)

    def _refine(self, b: _Ball, t_s: float) -> NonlinearTrack:
        """The ball's nonlinear track with every accepted measurement up to the newest in it.

        Started (a full Gauss-Newton fit of the recent window, warm-started from the
        previous nonlinear model or the linear fit) when there is none, then refined with
        the measurements accepted since its last refit, in one solve
        (:meth:`NonlinearTrack.add_many`; one measurement at the paper's field rate).
        """
        ncfg = self.config.nonlinear
        track = b.track
        if track is not None and b.fit.recent[-1][0] >= track.head_s:
            new: list[tuple[float, float, float]] = []
            for m in reversed(b.fit.recent):      # the accepted ones since the last refit
                if m[0] <= track.head_s:
                    break
                new.append(m)
            if new:
                track.add_many(new[::-1])
            return track
        data = [m for m in b.fit.recent if t_s - m[0] <= ncfg.window_s][-ncfg.max_points:]
        arr = np.asarray(data, dtype=float)
        prev = b.model
        if prev is not None and prev.kind == "nonlinear":
            x0, y0, vx0, vy0 = prev.params.tolist()
            initial = propagate((x0, y0, vx0, vy0), t_s - prev.epoch_s, ncfg.step_s, b.pendulum)
        else:
            initial = b.fit.fit.state(t_s)
        b.track = track = NonlinearTrack(arr[:, 0], arr[:, 1], arr[:, 2], initial, b.pendulum,
                                         ncfg)
        return track

    def _nonlinear(self, b: _Ball, track: NonlinearTrack) -> MotionModel:
        res = track.result
        if not (np.all(np.isfinite(res.params)) and np.all(np.isfinite(res.covariance))):
            raise ValueError("nonlinear fit diverged")
        return nonlinear_model(res, b.index, b.cal.rest_x_m, b.cal.rest_y_m, b.pendulum,
                               self.config.nonlinear, first_time_s=track.first_time_s,
                               last_time_s=track.head_s)
