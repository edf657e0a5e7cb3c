"""`swingstrike log render`: a recorded frame with its annotations drawn where they belong."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

from swingstrike.logs.writer import Recorder
from swingstrike.tools.render_log import render


def _log(path: Path, disc_frame, ring) -> None:
    """Two frames of a dark disc; the first has a red ring+box near it in time, a blue one 0.5 s off."""
    rec = Recorder(path, chunk_bytes=1 << 20)
    t = 7_000_000_000
    for k, tf in enumerate((t, t + 1_000_000_000)):
        rec.write("ss/camera/cam0/frames", "swingstrike.Frame",
                  disc_frame(k, tf).SerializeToString(), tf + 100_000, tf)
    red = ring(ImageAnnotations(), t + 2_000_000, (80.0, 60.0), 40.0, (1.0, 0.0, 0.0),
               (55.0, 35.0, 105.0, 85.0))
    text = red.texts.add()
    text.position.x, text.position.y, text.text, text.font_size = 4.0, 12.0, "ball 1", 10.0
    text.text_color.r = text.text_color.g = text.text_color.b = text.text_color.a = 1.0
    blue = ring(ImageAnnotations(), t + 500_000_000, (80.0, 60.0), 60.0, (0.0, 0.0, 1.0))
    for a in (red, blue):
        rec.write("ss/camera/cam0/annotations", "foxglove.ImageAnnotations",
                  a.SerializeToString(), a.timestamp.ToNanoseconds() + 50_000,
                  a.timestamp.ToNanoseconds())
    rec.close()


def _is(px: np.ndarray, bgr: tuple[int, int, int], tol: int = 60) -> bool:
    return bool(np.all(np.abs(px.astype(int) - np.array(bgr)) <= tol))


def _near(img: np.ndarray, x: int, y: int, bgr: tuple[int, int, int], r: int = 1) -> bool:
    """Some pixel within ``r`` of (x, y) has the colour (anti-aliased lines straddle pixels)."""
    return any(_is(img[yy, xx], bgr, 40) for yy in range(y - r, y + r + 1)
               for xx in range(x - r, x + r + 1))


def test_render_draws_circle_and_box_over_the_frame(tmp_path: Path, tools) -> None:
    """Red ring and box land on the disc at x2 scale; the far-in-time blue ring is not drawn."""
    log = tmp_path / "render.mcap"
    _log(log, tools.disc_frame, tools.ring)
    png = tmp_path / "out" / "frame.png"
    res = tools.swingstrike("log", "render", str(log), "--topic", "ss/camera/cam0/frames",
                            "--index", "0", "-o", str(png))
    assert res.returncode == 0, res.stderr
    assert "1 circles, 1 lines, 1 texts" in res.stdout and "(annotations +2.0 ms)" in res.stdout
    img = cv2.imread(str(png))
    assert img.shape == (240, 320, 3)
    red, green_none, grey, dark = (0, 0, 255), (0, 255, 0), (128, 128, 128), (30, 30, 30)
    # the ring: centre (80, 60) px, diameter 40 px -> radius 40 output px around (160, 120)
    for x, y in ((200, 120), (120, 120), (160, 80), (160, 160)):
        assert _near(img, x - 1, y - 1, red), (x, y, img[y - 1, x - 1])
    # the box from (55, 35) to (105, 85) px -> output (110, 70) .. (210, 170)
    for x, y in ((160, 70), (160, 170), (110, 120), (210, 120), (110, 70)):
        assert _near(img, x, y, red), (x, y, img[y, x])
    # geometry to sub-pixel: ring and box are centred on (80, 60) px = (160, 120) output px,
    # i.e. pixel index 159.5 (pixel k spans [k, k+1)); the ring's radius is 40 output px
    is_red = (img[:, :, 2] > 150) & (img[:, :, 1] < 100) & (img[:, :, 0] < 100)
    w = np.where(is_red, img[:, :, 2].astype(float), 0.0)
    rows, cols = np.mgrid[0:240, 0:320]
    assert abs((w * cols).sum() / w.sum() - 159.5) < 0.3
    assert abs((w * rows).sum() / w.sum() - 119.5) < 0.3
    dist = np.hypot(cols - 159.5, rows - 119.5)
    ring_px = is_red & (dist < 46)
    assert abs(np.average(dist[ring_px], weights=w[ring_px]) - 40.0) < 0.7
    assert _is(img[120, 160], dark, 5) and _is(img[5, 300], grey, 5)     # disc and background
    assert _is(img[100, 160], dark, 5)                                   # inside the ring: untouched
    # text at (4, 12) px: some white pixels in its box, none far outside annotations
    assert (img[10:26, 8:70] > 220).all(axis=2).any()
    blue = (img[:, :, 0] > 150) & (img[:, :, 2] < 100)
    assert not blue.any(), "the annotation 0.5 s away was drawn"
    assert not any(_is(px, green_none, 40) for px in img.reshape(-1, 3)[::97])

    r = render(log, index=-1)      # the second frame: nearest annotation is 0.5 s away
    assert r.frame_index == 1 and r.seq == 1 and r.drawn == {}
    assert r.annotation_dt_s is None and "more than --max-dt 0.1 s" in r.warnings[0]
    grey_img = cv2.cvtColor(r.image, cv2.COLOR_BGR2GRAY)
    assert set(np.unique(grey_img)) == {30, 128}                    # pixels only, scaled x2
    loose = render(log, index=1, max_dt_s=1.0)
    assert loose.drawn["circles"] == 1 and abs(loose.annotation_dt_s + 0.5) < 1e-6


def test_render_bad_inputs(tmp_path: Path, tools) -> None:
    log = tmp_path / "render.mcap"
    _log(log, tools.disc_frame, tools.ring)
    for args, needle in ((("--index", "5"), "has 2 frames"),
                         (("--topic", "ss/nope"), "no topic ss/nope; the log has: "
                                                  "ss/camera/cam0/annotations, ss/camera/cam0/frames"),
                         (("--topic", "ss/camera/cam0/annotations"),
                          "carries foxglove.ImageAnnotations, not swingstrike.Frame"),
                         (("-o", str(tmp_path / "x.jpg")), "must be a .png")):
        res = tools.swingstrike("log", "render", str(log), *args)
        assert res.returncode == 2, res.stdout + res.stderr
        assert needle in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
