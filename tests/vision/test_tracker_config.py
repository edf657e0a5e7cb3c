"""Tracker configuration, window geometry scaling, image coordinates and result conversions."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from swingstrike.vision import BallResult, FieldResult, Flag, TrackerConfig, WindowGeometry
from swingstrike.camera_model import (
    centred_px,
    image_plane_mm,
    pixel_of_centred,
    pixel_of_image_plane,
)


def test_geometry_is_the_papers_at_20_px() -> None:
    g = WindowGeometry.from_diameter(20.0)
    assert (g.strip_width, g.strip_length, g.strip_spacing) == (2, 220, 10)
    assert g.square == 32
    assert (g.band_length, g.band_width) == (32, 3)


def test_geometry_scales_with_the_ball() -> None:
    g = WindowGeometry.from_diameter(40.0)
    assert (g.strip_width, g.strip_length, g.strip_spacing) == (4, 440, 20)
    assert (g.square, g.band_length, g.band_width) == (64, 64, 6)
    small = WindowGeometry.from_diameter(8.0)
    assert small.strip_width >= 1 and small.band_width >= 1 and small.square >= 8


def test_config_from_a_toml_table() -> None:
    cfg = TrackerConfig(**tomllib.loads("""
        ball_diameter_px = 40.0
        area_fraction = [0.4, 1.8]
        subpixel = false
    """))
    assert cfg.area_fraction == (0.4, 1.8) and not cfg.subpixel
    hash(cfg)


@pytest.mark.parametrize("bad", [dict(ball_diameter_px=2.0), dict(n_balls=0), dict(n_balls=1.5),
                                 dict(threshold_fraction=0.95), dict(area_fraction=(1.0, 0.5)),
                                 dict(own_prediction_horizon_s=0.0),
                                 dict(ball_contrast_grey=float("nan"))])
def test_bad_config_is_refused(bad: dict) -> None:
    with pytest.raises(ValueError):
        TrackerConfig(**bad)


def test_paper_config_is_binary_and_sequential() -> None:
    cfg = TrackerConfig.paper(ball_diameter_px=25.0)
    assert not cfg.subpixel and not cfg.recentre and not cfg.parallel_bands
    assert cfg.ball_diameter_px == 25.0
    assert TrackerConfig.paper(subpixel=True).subpixel
    assert cfg.threshold_grey == pytest.approx(32.0)


def test_centred_and_image_plane_coordinates() -> None:
    # The centre of pixel (0, 0) of a 350 x 270 field: j = (-174.5, -134.5).
    assert centred_px(0.5, 0.5, 350, 270) == (-174.5, -134.5)
    x, y = image_plane_mm(175.0 + 10.0, 135.0 - 20.0, 350, 270, 0.017)
    assert (x, y) == pytest.approx((0.17, 0.34))                  # y' grows upwards
    cols = np.array([0.0, 100.25, 349.9])
    rows = np.array([3.0, 135.0, 269.5])
    assert np.allclose(pixel_of_centred(*centred_px(cols, rows, 350, 270), 350, 270), (cols, rows))
    assert np.allclose(pixel_of_image_plane(*image_plane_mm(cols, rows, 350, 270, 0.017), 350,
                                            270, 0.017), (cols, rows))


def test_field_result_conversions_and_usable() -> None:
    ok = BallResult(0, True, "predicted", (185.0, 125.0), (185.2, 125.1), 60,
                    int(Flag.OWN_PREDICTION))
    edge = BallResult(1, True, "search", (5.0, 100.0), (5.0, 100.0), 200, int(Flag.FIELD_EDGE))
    res = FieldResult(1.0, (ok, edge), [], 0, 0, 350, 270)
    assert res.centred_px(0) == (10.0, -10.0)
    assert res.image_plane_mm(0, 0.017) == pytest.approx((0.17, 0.17))
    assert ok.usable and not edge.usable
    assert edge.flag_names() == ["FIELD_EDGE"]
    lost = BallResult(0, False, "lost")
    assert FieldResult(0.0, (lost,), [], 0, 0, 350, 270).centred_px(0) is None
