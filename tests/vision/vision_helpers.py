"""Helpers for the tracker tests: cameras, trackers with a background, runs over rendered fields."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from swingstrike.sim.camera import Camera, CameraConfig
from swingstrike.vision import FieldResult, Tracker, TrackerConfig
from swingstrike.tools.bench.synthetic import Orbit, centres_at, default_orbits, fields

Predict = Callable[[int, float], "tuple[float, float] | None"]


def camera(seed: int = 0, **overrides: object) -> Camera:
    """The default sim camera (noise 2, 4 ms blur) with overrides."""
    return Camera(replace(CameraConfig(), **overrides), seed=seed)  # type: ignore[arg-type]


def tracker_for(cam: Camera, **overrides: object) -> Tracker:
    """A tracker for ``cam``'s ball size with the camera's background captured."""
    d = cam.image_diameter_px((-0.25, 0.0, 0.2))
    cfg = TrackerConfig(ball_diameter_px=float(round(d)))
    tr = Tracker(replace(cfg, **overrides))  # type: ignore[arg-type]
    tr.set_background(cam.background())
    return tr


def still(cam: Camera, centres_m: Sequence[Sequence[float]], seed: int = 0) -> np.ndarray:
    """One field of balls at rest at ``centres_m`` (n, 3) m."""
    centres = np.asarray(centres_m, dtype=np.float64).reshape(-1, 3)
    return cam.render(centres, np.random.default_rng(seed))


def run(tr: Tracker, cam: Camera, orbits: Sequence[Orbit], n_fields: int, seed: int = 0,
        predict: Predict | None = None, t0_s: float = 0.0,
        strings: bool = False) -> list[tuple[FieldResult, np.ndarray]]:
    """Track ``n_fields`` rendered fields; (result, projected truth (n_balls, 2)) per field."""
    out = []
    rng = np.random.default_rng(seed)
    for t, image, truth in fields(cam, orbits, n_fields, rng, t0_s, strings):
        out.append((tr.process(image, t, predict), truth))
    return out


def truth_predictor(cam: Camera, orbits: Sequence[Orbit], error_px: float = 0.0,
                    seed: int = 0) -> Predict:
    """A stand-in for the estimator: the projected true centre at t, plus Gaussian error."""
    rng = np.random.default_rng(seed)

    def predict(i: int, t_s: float) -> tuple[float, float]:
        c = cam.project(centres_at(orbits, t_s))[i] + rng.normal(0.0, error_px, 2)
        return float(c[0]), float(c[1])

    return predict


def errors_px(results: list[tuple[FieldResult, np.ndarray]], binary: bool = False,
              usable_only: bool = True) -> np.ndarray:
    """(n, 2) errors of the reported (or binary) centres against the truth."""
    errs = []
    for res, truth in results:
        for b in res.balls:
            if b.found and (b.usable or not usable_only):
                c = b.centre_binary_px if binary else b.centre_px
                errs.append(np.subtract(c, truth[b.index]))
    return np.array(errs).reshape(-1, 2)


def rms(errors: np.ndarray) -> float:
    """RMS of the error magnitudes, px."""
    return float(np.sqrt((errors ** 2).sum(axis=1).mean()))


__all__ = ["camera", "tracker_for", "still", "run", "truth_predictor", "errors_px", "rms",
           "default_orbits", "Orbit", "centres_at"]
