"""The tracker reads only the windows it reports, as the paper's grabber copied only rectangles."""

from __future__ import annotations

import numpy as np
import pytest
from vision.vision_helpers import camera, default_orbits, still, tracker_for

from swingstrike.vision import FieldResult
from swingstrike.tools.bench.synthetic import fields


def _outside_scrambled(image: np.ndarray, result: FieldResult,
                       rng: np.random.Generator) -> np.ndarray:
    """``image`` with every pixel outside the result's windows replaced by noise."""
    inside = np.zeros(image.shape, dtype=bool)
    for w in result.windows:
        inside[w.row0:w.row0 + w.height, w.col0:w.col0 + w.width] = True
    junk = rng.integers(0, 256, image.shape, dtype=np.uint8)
    return np.where(inside, image, junk)


@pytest.mark.parametrize("mode", ["predicted", "search", "fallback"])
def test_pixels_outside_the_windows_change_nothing(mode: str) -> None:
    cam = camera(seed=21)
    a, b = tracker_for(cam), tracker_for(cam)
    orbits = default_orbits(0.3)
    frames = list(fields(cam, orbits, 8, np.random.default_rng(21)))
    for t, image, _ in frames[:-1]:
        a.process(image, t)
        b.process(image, t)
    t, image, truth = frames[-1]
    if mode == "search":
        a.reset()
        b.reset()
    predict = None
    if mode == "fallback":
        # ball 0's prediction misses its window (1.5 D off: the ball lies outside the
        # 32 px strip) yet is not so far from the tracker's own continuity (2 D) that the
        # tracker would overrule it and use its own
        d_px = 2.0 * a._radius
        predict = lambda i, s: (float(truth[i][0]) + (1.5 * d_px if i == 0 else 0.0),  # noqa: E731
                                float(truth[i][1]))
    ra = a.process(image, t, predict)
    rb = b.process(_outside_scrambled(image, ra, np.random.default_rng(1)), t, predict)
    assert ra.windows == rb.windows and ra.balls == rb.balls
    assert ra.pixels_read == sum(w.width * w.height for w in ra.windows)
    assert ra.pixels_read < 0.2 * image.size
    expected = {"predicted": ["predicted", "predicted"], "search": ["search", "search"],
                "fallback": ["search", "predicted"]}[mode]
    assert [b.mode for b in ra.balls] == expected


def test_pixels_read_are_the_papers_windows() -> None:
    cam = camera(seed=22)
    tr = tracker_for(cam)
    res = tr.process(still(cam, [[-0.25, 0.0, 0.2], [0.25, 0.0, 0.2]]), 0.0)
    strips = [w for w in res.windows if w.kind == "strip"]
    squares = [w for w in res.windows if w.kind == "square"]
    assert res.pixels_read == 2 * 220 * len(strips) + 32 * 32 * len(squares)
    res = tr.process(still(cam, [[-0.25, 0.0, 0.2], [0.25, 0.0, 0.2]], 1), 0.04)
    assert res.pixels_read == 4 * 32 * 3
