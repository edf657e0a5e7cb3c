"""The compiled window kernels (swingstrike.vision.kernels) against the readable numpy path.

The predicted bands and the search strips must give the same results as
``WindowReader.measure_bands_reference`` and ``WindowReader.scan_strip`` on rendered
fields: the same windows, components and flags, and the same centres (to 1e-9 px; in fact
bit for bit, since replays reproduce runs byte for byte).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from vision.vision_helpers import camera, tracker_for

from swingstrike.tools.bench.synthetic import default_orbits, fields
from swingstrike.vision.windows import BandHit, WindowReader

CAMERAS = {
    "20px": {},
    "40px": {"width_px": 700, "height_px": 540, "focal_length_mm": 22.4},
}


def _reader(name: str, **overrides: object) -> tuple[WindowReader, list[np.ndarray], list]:
    cam = camera(seed=3, **CAMERAS[name])
    tracker = tracker_for(cam, **overrides)
    reader = tracker._reader
    assert reader is not None
    rng = np.random.default_rng(5)
    rendered = list(fields(cam, default_orbits(0.45), 40, rng))
    images = [image for _, image, _ in rendered]
    images.append(np.zeros_like(images[0]))               # all black: every strip dark
    images.append(np.full_like(images[0], 255))           # all white
    truths = [truth for _, _, truth in rendered] + [rendered[0][2], rendered[0][2]]
    return reader, images, truths


def _same_hit(a: BandHit | None, b: BandHit | None) -> None:
    if a is None or b is None:
        assert a is None and b is None
        return
    assert abs(a.binary - b.binary) <= 1e-9 and abs(a.subpixel - b.subpixel) <= 1e-9
    assert a._replace(binary=0.0, subpixel=0.0) == b._replace(binary=0.0, subpixel=0.0)
    assert [type(v) for v in a] == [type(v) for v in b]
    if sys.version_info < (3, 12):      # from 3.12 on, Python's float sum is compensated
        assert a == b                                     # bit for bit


@pytest.mark.parametrize("name", sorted(CAMERAS))
@pytest.mark.parametrize("subpixel", [True, False])
def test_compiled_bands_equal_the_reference(name: str, subpixel: bool) -> None:
    reader, images, truths = _reader(name, subpixel=subpixel)
    rng = np.random.default_rng(11)
    d = reader.config.ball_diameter_px
    w, h = reader.width_px, reader.height_px
    n_hits = n_none = 0
    for image, truth in zip(images, truths):
        flat = image.reshape(-1)
        requests: list[tuple[float, float, bool]] = []
        for col, row in truth:
            for _ in range(4):     # on the ball, near it (window ends cut it), off it
                dc, dr = rng.normal(0.0, 0.6 * d, 2)
                requests += [(col + dc, row + dr, True), (col + dc, row + dr, False)]
        requests += [(0.3, 0.2, True), (w - 0.1, h - 0.4, False), (-5.0, h + 7.0, True)]
        for batch in (requests, requests[:1], requests[1:2]):
            log_ref: list = []
            log_new: list = []
            ref = reader.measure_bands_reference(flat, batch, log_ref)
            new = reader.measure_bands(flat, batch, log_new)
            assert log_new == log_ref
            assert len(new) == len(ref)
            for a, b in zip(new, ref):
                _same_hit(a, b)
                n_hits += b is not None
                n_none += b is None
    assert n_hits > 100 and n_none > 10                  # both cases were exercised


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_compiled_strips_equal_the_reference(name: str) -> None:
    reader, images, _ = _reader(name)
    n_segments = 0
    for image in images:
        flat = image.reshape(-1)
        k = 0
        total_new = total_ref = 0.0
        while k < len(reader.strips):
            log_new: list = []
            end, segments, total_new = reader.scan_strips(flat, k, total_new, log_new)
            assert end > k
            log_ref: list = []
            for j in range(k, end):
                ref_segments, mean_weight = reader.scan_strip(image, reader.strips[j], log_ref)
                total_ref += mean_weight
                if j < end - 1:
                    assert ref_segments == []          # read on only past empty strips
            assert log_new == log_ref
            assert segments == ref_segments
            assert total_new == total_ref
            n_segments += len(segments)
            k = end
    assert n_segments > 40


def test_tracker_gives_the_same_fields_with_the_reference_bands() -> None:
    cam = camera(seed=1)
    orbits = default_orbits(0.45)
    compiled = tracker_for(cam)
    reference = tracker_for(cam)
    ref_reader = reference._reader
    assert ref_reader is not None
    ref_reader.measure_bands = ref_reader.measure_bands_reference  # type: ignore[method-assign]
    n_predicted = 0
    for t, image, _ in fields(cam, orbits, 80, np.random.default_rng(2)):
        a = compiled.process(image, t)
        b = reference.process(image, t)
        if sys.version_info < (3, 12):
            assert a == b                                 # bit for bit
        for x, y in zip(a.balls, b.balls):
            assert (x.mode, x.flags, x.area_px) == (y.mode, y.flags, y.area_px)
            if x.centre_px is not None:
                assert y.centre_px is not None
                assert np.allclose(x.centre_px, y.centre_px, rtol=0.0, atol=1e-9)
        assert a.windows == b.windows
        n_predicted += sum(ball.mode == "predicted" for ball in a.balls)
    assert n_predicted > 100
