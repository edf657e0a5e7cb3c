"""The balls' centres at a field's exposure samples, between the remembered physics steps."""

from __future__ import annotations

import numpy as np
import pytest

from swingstrike.sim.step_history import StepHistory


def _history() -> StepHistory:
    h = StepHistory(maxlen=3)
    h.remember(1.000, (0.0, 0.0, 0.0, 1.0, 1.0, 1.0))
    h.remember(1.005, (0.5, 0.0, -1.0, 1.0, 2.0, 1.0))     # a merged step of 5 ms
    h.remember(1.006, (0.6, 0.0, -1.0, 1.0, 2.0, 1.0))
    return h


def test_centres_are_interpolated_linearly_between_the_bracketing_steps() -> None:
    h = _history()
    assert h.interpolated(1.002) == pytest.approx([0.2, 0.0, -0.4, 1.0, 1.4, 1.0])
    assert h.interpolated(1.0055) == pytest.approx([0.55, 0.0, -1.0, 1.0, 2.0, 1.0])
    assert list(h.interpolated(1.005)) == [0.5, 0.0, -1.0, 1.0, 2.0, 1.0]   # on a step: it


def test_outside_the_history_the_nearest_step_is_held() -> None:
    h = _history()
    assert h.interpolated(0.9) == (0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
    assert h.interpolated(2.0) == (0.6, 0.0, -1.0, 1.0, 2.0, 1.0)


def test_the_exposure_samples_give_an_n_by_2_by_3_array_and_old_steps_are_dropped() -> None:
    h = _history()
    c = h.ball_centres_over([1.001, 1.0055])
    assert c.shape == (2, 2, 3)
    np.testing.assert_allclose(c[1], [[0.55, 0.0, -1.0], [1.0, 2.0, 1.0]])
    h.remember(1.007, (0.7, 0.0, -1.0, 1.0, 2.0, 1.0))      # maxlen 3: the 1.000 step goes
    assert h.interpolated(1.0) == (0.5, 0.0, -1.0, 1.0, 2.0, 1.0)
    h.clear()
    h.remember(2.0, (1.0,) * 6)
    assert h.interpolated(1.0) == (1.0,) * 6
