"""The simulated camera: configuration, exact projection, ball size, rendering, blur, noise."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swingstrike.sim.camera import Camera, CameraConfig

REPO = Path(__file__).resolve().parents[2]
STILL = CameraConfig(noise_sigma_grey=0.0, exposure_s=0.0, timestamp_jitter_s=0.0)


def _window(image: np.ndarray, centre: np.ndarray,
            half: int = 15) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    c0, r0 = int(centre[0]) - half, int(centre[1]) - half
    win = image[r0:r0 + 2 * half + 1, c0:c0 + 2 * half + 1].astype(np.float64)
    rows, cols = np.mgrid[r0:r0 + win.shape[0], c0:c0 + win.shape[1]] + 0.5
    return win, cols, rows


def _centroid(weights: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
    return np.array([(weights * cols).sum(), (weights * rows).sum()]) / weights.sum()


def _random_centres(rng: np.random.Generator, n: int) -> np.ndarray:
    """Ball centres well inside the field, from rest height to 10 cm above it."""
    return np.column_stack([rng.uniform(-0.45, 0.45, n), rng.uniform(-0.30, 0.30, n),
                            rng.uniform(0.20, 0.30, n)])


# ---- configuration ----------------------------------------------------------------------

def test_defaults_match_the_stand_and_the_paper() -> None:
    cfg = CameraConfig()
    assert (cfg.width_px, cfg.height_px) == (350, 270)
    assert (cfg.field_rate_hz, cfg.pixel_pitch_mm) == (25.0, 0.017)
    assert cfg.background_grey - cfg.ball_grey == pytest.approx(64.0)     # ~1/4 of the range


def test_config_from_the_stand_camera_table() -> None:
    table = tomllib.loads((REPO / "swingstrike" / "data" / "stand.toml").read_text())["camera"]
    cfg = CameraConfig(**table)
    assert cfg.optical_centre_m == tuple(float(v) for v in table["optical_centre_m"])
    assert isinstance(cfg.optical_centre_m, tuple)       # TOML lists become tuples (hashable)
    hash(cfg)


def test_config_from_toml_overrides_every_kind_of_field() -> None:
    table = tomllib.loads("""
        width_px = 700
        height_px = 540
        field_rate_hz = 1000.0
        tilt_rad = [0.001, -0.002]
        interlace = true
        field_parity = 1
        noise_sigma_grey = 0.5
    """)
    cfg = CameraConfig(**table)
    assert cfg.width_px == 700 and cfg.interlace and cfg.tilt_rad == (0.001, -0.002)
    cam = Camera(cfg, seed=1)
    assert cam.exposure_s == pytest.approx(0.001)     # limited to the field period at 1 kHz
    assert cam.render(np.zeros((0, 3)), np.random.default_rng(0)).shape == (540, 700)


@pytest.mark.parametrize("bad", [dict(width_px=0), dict(width_px=350.5), dict(focal_length_mm=0.0),
                                 dict(noise_sigma_grey=-1.0), dict(ball_grey=300.0),
                                 dict(field_parity=2), dict(optical_centre_m=(0.0, 0.0)),
                                 dict(exposure_samples=0), dict(vignetting=1.0),
                                 dict(yaw_rad=math.nan)])
def test_bad_config_is_refused(bad: dict) -> None:
    with pytest.raises(ValueError):
        CameraConfig(**bad)


# ---- geometry ---------------------------------------------------------------------------

def test_mounting_is_non_reflecting() -> None:
    cam = Camera(replace(STILL, yaw_rad=0.0, optical_centre_m=(0.0, 0.0, 2.4)), seed=0)
    points = np.array([[0, 0, 0.2], [0.1, 0, 0.2], [0, 0.1, 0.2]])
    (c0, r0), (cx, rx), (cy, ry) = cam.project(points)
    assert (c0, r0) == pytest.approx((175.0, 135.0))     # the optical axis hits the field's middle
    assert cx > c0 and rx == pytest.approx(r0)           # +x: increasing col
    assert ry < r0 and cy == pytest.approx(c0)           # +y: decreasing row
    x_mm, y_mm = cam.pixel_to_mm(cx, rx)
    assert x_mm > 0 and y_mm == pytest.approx(0.0, abs=1e-12)


def test_rest_positions_image_either_side_of_the_middle() -> None:
    cam = Camera(CameraConfig(), seed=0)
    (c1, _), (c2, _) = cam.project(np.array([[-0.25, 0, 0.2], [0.25, 0, 0.2]]))
    assert c1 < 175 < c2
    assert c2 - c1 == pytest.approx(0.5 * cam.focal_px / 2.2, rel=0.01)   # ~149 px for 0.5 m


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.6, 0.6), st.floats(-0.45, 0.45), st.floats(0.0, 1.5),
       st.floats(-0.05, 0.05), st.floats(-0.01, 0.01), st.floats(-0.01, 0.01))
def test_projection_round_trips(x: float, y: float, z: float, yaw: float, tx: float,
                                ty: float) -> None:
    cam = Camera(replace(STILL, yaw_rad=yaw, tilt_rad=(tx, ty), principal_offset_px=(1.5, -2.0)))
    p = np.array([[x, y, z]])
    px = cam.project(p)
    assert np.allclose(cam.unproject(px, z), p, atol=1e-9)
    assert np.allclose(cam.project(cam.unproject(px, z)), px, atol=1e-9)
    assert cam.mm_to_pixel(*cam.pixel_to_mm(*px[0])) == pytest.approx(tuple(px[0]))


def test_behind_the_camera_is_nan() -> None:
    cam = Camera(STILL)
    assert np.all(np.isnan(cam.project(np.array([[0.0, 0.0, 2.5]]))))


def test_ball_is_about_20_px_at_rest_and_grows_as_it_rises() -> None:
    cam = Camera(CameraConfig())
    assert 19.5 <= cam.image_diameter_px((-0.25, 0.0, 0.20)) <= 20.5
    heights = np.linspace(0.2, 0.6, 9)
    sizes = [cam.image_diameter_px((-0.25, 0.0, z)) for z in heights]
    assert np.all(np.diff(sizes) > 0)
    # On its sphere a ball 0.5 m out has risen 5.8 cm: ~2.7% larger.
    assert cam.image_diameter_px((0.25, 0.0, 0.2576)) / cam.image_diameter_px((0.25, 0, 0.2)) \
        == pytest.approx(2.2 / (2.2 - 0.0576), rel=2e-3)


# ---- rendering --------------------------------------------------------------------------

def test_still_ball_centroid_is_the_projected_centre() -> None:
    """Zero noise, zero blur: the covered fraction's centroid is within 0.05 px of the truth.

    The covered fraction is (B - I) / (B - g) (g = the ball's grey): plain darkness B - I
    would weigh the ball's pixels by the background texture it hides.
    """
    cam = Camera(STILL, seed=3)
    bg = cam.background().astype(np.float64)
    rng = np.random.default_rng(0)
    errors = []
    for p in _random_centres(rng, 120):
        uv = cam.project(p[None])[0]
        win, cols, rows = _window(cam.render(p[None], rng), uv)
        b, _, _ = _window(bg, uv)
        errors.append(_centroid((b - win) / (b - STILL.ball_grey), cols, rows) - uv)
    assert np.abs(errors).max() < 0.05


def test_still_ball_darkness_centroid_on_a_flat_background() -> None:
    flat = replace(STILL, background_texture_grey=0.0, vignetting=0.0)
    cam = Camera(flat, seed=3)
    bg = cam.background().astype(np.float64)
    rng = np.random.default_rng(1)
    for p in _random_centres(rng, 60):
        uv = cam.project(p[None])[0]
        win, cols, rows = _window(cam.render(p[None], rng), uv)
        b, _, _ = _window(bg, uv)
        assert np.abs(_centroid(b - win, cols, rows) - uv).max() < 0.05
        # The disc's area is the ball's: sum of coverage = pi rho^2.
        rho = 0.5 * cam.image_diameter_px(p)
        assert ((b - win) / (flat.background_grey - flat.ball_grey)).sum() == \
            pytest.approx(math.pi * rho * rho, rel=0.03)


def test_background_is_the_noise_free_empty_field() -> None:
    cam = Camera(STILL, seed=5)
    rng = np.random.default_rng(0)
    assert np.array_equal(cam.render(np.zeros((0, 3)), rng), cam.background())
    bg = cam.background().astype(np.float64)
    assert abs(bg.mean() - 200.0) < 8.0 and bg.std() > 1.0           # textured, ~200 grey
    assert np.array_equal(Camera(STILL, seed=5).background(), cam.background())
    assert not np.array_equal(Camera(STILL, seed=6).background(), cam.background())


def test_noise_has_the_configured_sigma_and_differs_per_field() -> None:
    cam = Camera(replace(CameraConfig(), noise_sigma_grey=3.0), seed=2)
    rng = np.random.default_rng(0)
    a = cam.render(np.zeros((0, 3)), rng).astype(np.float64)
    b = cam.render(np.zeros((0, 3)), rng).astype(np.float64)
    bg = cam.background().astype(np.float64)
    assert (a - bg).std() == pytest.approx(3.0, rel=0.05)
    assert abs((a - bg).mean()) < 0.1
    assert abs(np.corrcoef((a - bg).ravel(), (b - bg).ravel())[0, 1]) < 0.05
    # Same generator state, same field.
    again = cam.render(np.zeros((0, 3)), np.random.default_rng(0)).astype(np.float64)
    assert np.array_equal(again, a)


def test_balls_are_dark_with_a_quarter_of_the_range_contrast() -> None:
    cam = Camera(STILL, seed=0)
    p = np.array([[0.0, 0.0, 0.2]])
    uv = cam.project(p)[0]
    img = cam.render(p, np.random.default_rng(0)).astype(np.float64)
    inner = img[int(uv[1]) - 3:int(uv[1]) + 4, int(uv[0]) - 3:int(uv[0]) + 4]
    bg = cam.background().astype(np.float64)[int(uv[1]), int(uv[0])]
    assert 55 <= bg - inner.mean() <= 75


def test_motion_blur_smears_along_the_motion_about_the_mid_exposure_position() -> None:
    cam = Camera(replace(STILL, exposure_s=0.004, exposure_samples=9), seed=0)
    rng = np.random.default_rng(0)
    times = cam.exposure_times(1.0, rng)
    assert times.mean() == pytest.approx(1.0) and np.ptp(times) == pytest.approx(0.004 * 8 / 9)
    v = 1.0                                              # m/s along x: ~1.2 px over 4 ms
    centres = np.array([[[-0.1 + v * (t - 1.0), 0.05, 0.2]] for t in times])
    img = cam.render(centres, rng).astype(np.float64)
    uv = cam.project(np.array([[-0.1, 0.05, 0.2]]))[0]
    win, cols, rows = _window(img, uv)
    b, _, _ = _window(cam.background().astype(np.float64), uv)
    cover = (b - win) / (b - STILL.ball_grey)
    assert np.abs(_centroid(cover, cols, rows) - uv).max() < 0.05
    # A uniform smear of length L adds L^2 / 12 to the variance along the motion only.
    var_x = (cover * (cols - uv[0]) ** 2).sum() / cover.sum()
    var_y = (cover * (rows - uv[1]) ** 2).sum() / cover.sum()
    smear_px = v * 0.004 * cam.focal_px / 2.2
    assert var_x - var_y == pytest.approx(smear_px ** 2 / 12.0, rel=0.3)


def test_exposure_jitter_moves_the_sample_times() -> None:
    cam = Camera(CameraConfig(timestamp_jitter_s=1e-4), seed=0)
    rng = np.random.default_rng(0)
    mids = [cam.exposure_times(0.0, rng).mean() for _ in range(400)]
    assert np.std(mids) == pytest.approx(1e-4, rel=0.15)


def test_interlaced_fields_sample_the_lines_of_their_parity() -> None:
    """Field row r integrates frame line 2r + parity: the image is a quarter row off, per parity."""
    p = np.array([[0.05, -0.04, 0.2]])
    rows_found = []
    for parity in (0, 1):
        cam = Camera(replace(STILL, interlace=True, field_parity=parity), seed=0)
        uv = cam.project(p)[0]
        win, cols, rows = _window(cam.render(p, np.random.default_rng(0)), uv)
        b, _, _ = _window(cam.background().astype(np.float64), uv)
        c = _centroid((b - win) / (b - STILL.ball_grey), cols, rows)
        assert c[0] == pytest.approx(uv[0], abs=0.05)
        rows_found.append(c[1] - uv[1])
    assert rows_found[0] == pytest.approx(0.25, abs=0.06)
    assert rows_found[1] == pytest.approx(-0.25, abs=0.06)


def test_strings_run_from_the_ball_towards_its_pivot() -> None:
    cam = Camera(replace(STILL, string_diameter_m=0.002, string_grey=100.0), seed=0)
    ball = np.array([[-0.25, 0.0, 0.2]])
    pivot = np.array([[-0.25, 0.0, 2.4]])
    with_string = cam.render(ball, np.random.default_rng(0), pivot).astype(np.float64)
    without = cam.render(ball, np.random.default_rng(0)).astype(np.float64)
    c, r = cam.project(ball)[0]
    diff = without - with_string                     # darker where the string is
    row = int(r)
    outward = diff[row - 2:row + 3, 5:int(c) - 15].sum(axis=0)     # towards -x: the pivot's side
    inward = diff[row - 2:row + 3, int(c) + 15:int(c) + 60].sum(axis=0)
    assert np.all(outward > 5.0)
    assert np.all(inward == 0.0)


def test_nearer_ball_hides_the_farther_one() -> None:
    cam = Camera(replace(STILL, ball_shading_grey=0.0), seed=0)
    far, near = [0.0, 0.0, 0.2], [0.0, 0.0, 0.6]
    img_a = cam.render(np.array([far, near]), np.random.default_rng(0))
    img_b = cam.render(np.array([near, far]), np.random.default_rng(0))
    assert np.array_equal(img_a, img_b)              # order of the balls does not matter
    uv = cam.project(np.array([near]))[0]
    assert abs(int(img_a[int(uv[1]), int(uv[0])]) - STILL.ball_grey) <= 6


def test_balls_outside_the_field_leave_it_untouched() -> None:
    cam = Camera(STILL, seed=0)
    img = cam.render(np.array([[2.0, 0.0, 0.2], [0.0, -3.0, 0.3]]), np.random.default_rng(0))
    assert np.array_equal(img, cam.background())


def test_render_refuses_bad_centres() -> None:
    cam = Camera(STILL)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError):
        cam.render(np.zeros((2, 2)), rng)
    with pytest.raises(ValueError):
        cam.render(np.full((1, 1, 3), np.nan), rng)


def test_string_band_matches_the_whole_box_bit_for_bit() -> None:
    """Strings are composited in a band along their line; every pixel of the bounding box
    must come out exactly as compositing the whole box would make it."""
    import numpy as np

    from swingstrike.sim.stand_file import camera_config
    from swingstrike.sim.camera import Camera
    from swingstrike.sim.config import load_stand_config

    cfg = load_stand_config(None)
    cam = Camera(camera_config(None), seed=3)
    rng = np.random.default_rng(11)
    pivots = [np.asarray(cfg.pivot_m(i), dtype=float) for i in range(2)]
    drawn = 0
    for _ in range(200):
        pivot = pivots[int(rng.integers(2))] + rng.normal(0.0, 0.3, 3)
        centre = pivot + np.array([*rng.uniform(-0.7, 0.7, 2), -2.2])
        band = cam.renderer.background_f32.copy()
        box = cam.renderer.background_f32.copy()
        cam.renderer.draw_string(band, centre.copy(), pivot.copy(), band=True)
        cam.renderer.draw_string(box, centre.copy(), pivot.copy(), band=False)
        assert np.array_equal(band, box)
        drawn += not np.array_equal(box, cam.renderer.background_f32)
    assert drawn > 50           # the strings were in view: the comparison compared something


# ---- the compiled compositing (swingstrike.sim.render_kernels) ---------------------------
@pytest.mark.parametrize("interlace", [False, True], ids=["progressive", "interlaced"])
def test_compiled_balls_and_strings_match_numpy_to_the_bit(interlace: bool) -> None:
    """The float field before noise and rounding, composited by the numba kernels and by
    the numpy reference, over random blurred balls (partly outside the field, one behind
    the other) and strings from random pivots."""
    from swingstrike.sim.stand_file import camera_config
    from swingstrike.sim.config import load_stand_config

    stand = load_stand_config(None)
    config = replace(camera_config(None), interlace=interlace)
    compiled, reference = Camera(config, seed=4), Camera(config, seed=4, compiled=False)
    rng = np.random.default_rng(17 + interlace)
    pivots = np.array([stand.pivot_m(i) for i in range(2)])
    changed = 0
    for _ in range(150):
        n_sub = int(rng.integers(1, 10))
        centres = pivots + np.array([0.0, 0.0, -2.2]) + rng.normal(0.0, 0.3, (2, 3)) * [1, 1, 0.1]
        centres = centres[None] + np.cumsum(rng.normal(0.0, 0.004, (n_sub, 2, 3)), axis=0)
        pc = compiled.camera_coordinates(centres.reshape(-1, 3))
        uv, rad = compiled.projection.image_of(pc)
        uv, rad = uv.reshape(n_sub, 2, 2), rad.reshape(n_sub, 2)
        pivot = pivots[int(rng.integers(2))] + rng.normal(0.0, 0.3, 3)
        frames = []
        for cam in (compiled, reference):
            frame = cam.renderer.background_f32.copy()
            for b in range(2):
                cam.renderer.draw_ball(frame, uv[:, b], rad[:, b])
            cam.renderer.draw_string(frame, centres[n_sub // 2, 0].copy(), pivot.copy())
            cam.renderer.draw_string(frame, centres[n_sub // 2, 1].copy(), pivot.copy(), band=False)
            frames.append(frame)
        assert np.array_equal(frames[0], frames[1])
        changed += not np.array_equal(frames[0], compiled.renderer.background_f32)
    assert changed > 100        # balls and strings were in view: something was compared
    sample = np.stack([pivots + [0.0, 0.0, -2.2]] * 5)
    assert np.array_equal(compiled.render(sample, np.random.default_rng(1), pivots),
                          reference.render(sample, np.random.default_rng(1), pivots))


def test_a_deliberate_change_in_the_ball_kernel_is_seen() -> None:
    """The comparison above is sharp: a ball darker by one part in 10^6 differs."""
    from swingstrike.sim.stand_file import camera_config
    from swingstrike.sim import render_kernels

    ren = Camera(camera_config(None), seed=4).renderer
    uv = np.array([[175.3, 120.8], [176.1, 121.0]])
    rad = np.array([9.7, 9.7])
    ref = ren.background_f32.copy()
    ren.draw_ball_reference(ref, uv[:, 0], uv[:, 1], rad, 100, 140, 155, 195)
    cfg = ren.config

    def kernel(shading_grey: float) -> np.ndarray:
        out = ren.background_f32.copy()
        render_kernels.draw_ball_kernel(
            out, ren.gain, ren.col_centres_px, ren.row_centres_px, uv[:, 0].astype(np.float32),
            uv[:, 1].astype(np.float32), rad.astype(np.float32), 100, 140, 155, 195,
            ren.row_footprint, np.float32(shading_grey),
            np.float32(cfg.ball_grey - cfg.ball_shading_grey * (2.0 / 3.0)))
        return out

    assert np.array_equal(kernel(cfg.ball_shading_grey), ref)
    assert not np.array_equal(kernel(cfg.ball_shading_grey * (1 + 1e-6)), ref)


def test_compiled_projection_matches_numpy_to_the_bit() -> None:
    """render_kernels.project_kernel gives image_of(camera_coordinates(p)) bit for bit: in
    view, off the field, behind the camera (NaN) and inside the ball's radius (NaN)."""
    from swingstrike.sim.stand_file import camera_config
    from swingstrike.sim import render_kernels

    cam = Camera(camera_config(None), seed=4)
    proj = cam.projection
    rng = np.random.default_rng(23)
    pts = np.concatenate([
        proj.centre_m + rng.normal(0.0, 0.6, (400, 3)) * [1, 1, 0] + [0, 0, -2.2],
        proj.centre_m + rng.normal(0.0, 1.0, (100, 3)),           # some behind the camera
        proj.centre_m + rng.normal(0.0, 0.01, (20, 3)),           # inside the ball's radius
    ])
    uv_k, rad_k, z_k = render_kernels.project_kernel(pts, proj.centre_m, proj.rotation,
                                                     float(proj.focal_px), float(proj.axis_px[0]),
                                                     float(proj.axis_px[1]),
                                                     float(proj.ball_radius_m))
    pc = cam.camera_coordinates(pts)
    uv, rad = proj.image_of(pc)
    assert np.array_equal(uv_k, uv, equal_nan=True)
    assert np.array_equal(rad_k, rad, equal_nan=True)
    assert np.array_equal(z_k, pc[:, 2])
    assert np.isnan(rad).sum() > 20 and np.isfinite(rad).sum() > 300
    for p in pts[:50]:
        assert cam.projection.camera_point(tuple(p)) == tuple(cam.camera_coordinates(p)[0])
