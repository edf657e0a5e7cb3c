"""Pixel <-> pseudo-measurement map (4.1), its inverse and the perspective correction."""

from __future__ import annotations

from math import cos, sin

import numpy as np
import pytest
from estimation.est_truth import REST_Z, Pinhole, ball_xyz
from hypothesis import given, settings
from hypothesis import strategies as st

from swingstrike.camera_model import CameraGeometry
from swingstrike.estimation.pseudo import (
    BallCalibration,
    PseudoConfig,
    PseudoMap,
    k_phi_from_rest_images,
)

CAL = BallCalibration(a_mm=-1.27, b_mm=0.031, k_m_per_mm=0.1964, phi_rad=0.03,
                      string_length_m=2.2, rest_x_m=-0.25, rest_y_m=0.0,
                      alpha_per_s=0.005, omega_rad_s=2.11, depth_m=2.2)
LINEAR = PseudoConfig(perspective=False)


def test_linear_map_is_the_papers_formula() -> None:
    m = PseudoMap(CAL, CameraGeometry.packaged(), LINEAR)
    col, row = 101.25, 160.5
    x_mm = (col - 175.0) * 0.017
    y_mm = -(row - 135.0) * 0.017
    ex, ey = x_mm - CAL.a_mm, y_mm - CAL.b_mm
    want = (CAL.k_m_per_mm * (ex * cos(CAL.phi_rad) + ey * sin(CAL.phi_rad)),
            CAL.k_m_per_mm * (-ex * sin(CAL.phi_rad) + ey * cos(CAL.phi_rad)))
    assert m.deflection(col, row) == pytest.approx(want, abs=1e-15)


def test_axes_follow_conventions() -> None:
    cal = BallCalibration(0.0, 0.0, 0.2, 0.0, 2.2, 0.0, 0.0, 0.005, 2.11)
    m = PseudoMap(cal, CameraGeometry.packaged(), LINEAR)
    # the rest image (a, b) = (0, 0) is the centre of the 350 x 270 field
    assert m.deflection(175.0, 135.0) == pytest.approx((0.0, 0.0), abs=1e-15)
    dx, dy = m.deflection(185.0, 135.0)          # 10 px to the right: +x
    assert dx == pytest.approx(10 * 0.017 * 0.2) and dy == pytest.approx(0.0, abs=1e-15)
    dx, dy = m.deflection(175.0, 125.0)          # 10 px up (lower row): +y
    assert dy == pytest.approx(10 * 0.017 * 0.2) and dx == pytest.approx(0.0, abs=1e-15)


@settings(max_examples=60, deadline=None)
@given(dx=st.floats(-0.6, 0.6), dy=st.floats(-0.6, 0.6), persp=st.booleans())
def test_inverse_round_trip(dx: float, dy: float, persp: bool) -> None:
    m = PseudoMap(CAL, CameraGeometry.packaged(), PseudoConfig(perspective=persp))
    col, row = m.pixel(dx, dy)
    back = m.deflection(col, row)
    assert back == pytest.approx((dx, dy), abs=1e-11)
    # vectorised paths agree with the scalar ones
    cols, rows = m.pixels(np.array([dx]), np.array([dy]))
    assert (cols[0], rows[0]) == pytest.approx((col, row), abs=1e-9)
    vx, vy = m.deflections(cols, rows)
    assert (vx[0], vy[0]) == pytest.approx(back, abs=1e-12)


def test_perspective_correction_against_a_pinhole_camera() -> None:
    cam = Pinhole(phi=0.03, cx=0.01, cy=-0.02)
    cal = cam.calibration(-0.25, 0.0)
    geometry = CameraGeometry.packaged(axis_x_m=0.01, axis_y_m=-0.02)
    ang = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    defl = np.concatenate([r * np.stack([np.cos(ang), np.sin(ang)], axis=1)
                           for r in (0.1, 0.3, 0.5)])
    mm = cam.image_mm(ball_xyz(cal.rest_x_m, cal.rest_y_m, defl))
    px = np.stack([mm[:, 0] / 0.017 + 175, -mm[:, 1] / 0.017 + 135], axis=1)
    errs = {}
    for persp in (False, True):
        m = PseudoMap(cal, geometry, PseudoConfig(perspective=persp))
        dx, dy = m.deflections(px[:, 0], px[:, 1])
        errs[persp] = np.hypot(dx - defl[:, 0], dy - defl[:, 1])
    big = np.hypot(*defl.T) > 0.45
    # the paper's linear map is wrong by dz/D0 of |r + d|: centimetres at 50 cm
    assert errs[False][big].max() > 0.015
    assert errs[False][big].min() > 0.005
    # on its sphere the corrected map recovers the deflection to the micrometre
    assert errs[True].max() < 1e-6
    # and the inverse puts the window on the pinhole's pixel
    m = PseudoMap(cal, geometry, PseudoConfig())
    cols, rows = m.pixels(defl[:, 0], defl[:, 1])
    assert np.abs(cols - px[:, 0]).max() < 1e-4 and np.abs(rows - px[:, 1]).max() < 1e-4


def test_rest_image_maps_to_zero_and_rest_height() -> None:
    cam = Pinhole(phi=-0.01)
    cal = cam.calibration(0.25, 0.0)
    mm = cam.image_mm(np.array([[0.25, 0.0, REST_Z]]))[0]
    assert PseudoMap(cal).deflection_of_image_mm(*mm) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_k_phi_from_rest_images() -> None:
    phi = 0.021
    k = 0.1964
    d = 0.5
    s = np.array([cos(phi), sin(phi)]) * d / k
    k_est, phi_est = k_phi_from_rest_images(-0.6, 0.01, -0.6 + s[0], 0.01 + s[1], d)
    assert k_est == pytest.approx(k, rel=1e-12) and phi_est == pytest.approx(phi, abs=1e-12)
    with pytest.raises(ValueError):
        k_phi_from_rest_images(1.0, 1.0, 1.0, 1.0, d)


def test_invalid_calibration_is_refused() -> None:
    with pytest.raises(ValueError, match="k_m_per_mm"):
        BallCalibration(0, 0, 0.0, 0, 2.2, 0, 0, 0.005, 2.1)
    with pytest.raises(ValueError, match="alpha_per_s"):
        BallCalibration(0, 0, 0.2, 0, 2.2, 0, 0, float("nan"), 2.1)
