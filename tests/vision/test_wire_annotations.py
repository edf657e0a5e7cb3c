"""The tracker's annotations built from cached pieces are the bytes of the readable message."""

from __future__ import annotations

import numpy as np
from vision.vision_helpers import camera, tracker_for, truth_predictor

from swingstrike.tools.bench.synthetic import default_orbits, fields
from swingstrike.wire import annotations_bytes, annotations_msg


def test_annotations_bytes_equal_the_serialised_message() -> None:
    cam = camera(seed=2)
    orbits = default_orbits(0.45)
    tracker = tracker_for(cam)
    predict = truth_predictor(cam, orbits, 0.3)
    modes = set()
    for k, (t, image, _) in enumerate(fields(cam, orbits, 60, np.random.default_rng(4))):
        if k % 20 == 0:
            tracker.reset()                      # searches, square windows
        result = tracker.process(image, t, predict if k % 3 else None)
        modes |= {b.mode for b in result.balls}
        for exposure_ns in (0, int(t * 1e9), 123_456_789_012_345_678 + k):
            assert annotations_bytes(result, exposure_ns) == \
                annotations_msg(result, exposure_ns).SerializeToString()
    assert {"search", "predicted", "out_of_view"} <= modes
