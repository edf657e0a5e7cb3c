"""The grabber's library without a bus: the field bookkeeping, the stored background, the
choice of source."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from swingstrike.grabber.background import (BackgroundCapture, background_msg,
                                            save_background, stored_background)
from swingstrike.grabber.choose import open_source, opencv_default
from swingstrike.grabber.fields import FieldStamper, RejectedField, pixels
from swingstrike.grabber.sources import OpenCVSource, SimCableSource, SourceError
from swingstrike.msgs import Frame

Logged = list[tuple[str, str]]


def _stamper(tmp_path: Path, width: int = 0, height: int = 0, n_bg: int = 2,
             dropped: int = 3) -> tuple[FieldStamper, Logged]:
    logged: Logged = []
    return FieldStamper("cam0", "sim", width, height, BackgroundCapture(n_bg),
                        tmp_path / "bg.png", lambda: dropped,
                        lambda level, text: logged.append((level, text))), logged


def test_fields_are_numbered_stamped_and_the_background_saved_once_captured(
        tmp_path: Path) -> None:
    stamper, logged = _stamper(tmp_path)
    rng = np.random.default_rng(2)
    images = [rng.integers(0, 256, (3, 4), dtype=np.uint8) for _ in range(3)]
    frames = [Frame.FromString(stamper.payload(img, 1_000 + k)) for k, img in enumerate(images)]
    assert [(f.header.seq, f.header.exposure_ns, f.header.background) for f in frames] == [
        (0, 1_000, True), (1, 1_001, True), (2, 1_002, False)]
    assert all(f.header.dropped == 3 and (f.header.width, f.header.height) == (4, 3)
               and f.header.camera == "cam0" and f.header.source == "sim" for f in frames)
    assert [f.data for f in frames] == [img.tobytes() for img in images]
    assert logged == [("info", "field size 4x3"), ("info", "background captured from 2 fields")]
    saved = cv2.imread(str(tmp_path / "bg.png"), cv2.IMREAD_GRAYSCALE)
    np.testing.assert_array_equal(saved, stamper.background.image)


def test_a_field_of_another_size_is_refused_and_counted(tmp_path: Path) -> None:
    stamper, _ = _stamper(tmp_path, width=4, height=3)
    with pytest.raises(RejectedField, match="field of 5x3, expected 4x3"):
        stamper.payload(np.zeros((3, 5), np.uint8), 0)
    with pytest.raises(RejectedField, match="dtype"):
        stamper.payload(np.zeros((3, 4), np.uint16), 0)
    assert stamper.rejected_frames == 2 and stamper.seq == 0
    bgr = np.zeros((3, 4, 3), np.uint8)
    assert Frame.FromString(stamper.payload(bgr, 5)).header.seq == 0    # colour: converted


def test_the_status_says_the_source_then_bad_frames_then_the_background(tmp_path: Path) -> None:
    stamper, _ = _stamper(tmp_path, n_bg=1)
    assert stamper.status("device lost", "ok") == "device lost"
    assert stamper.status("ok", "ok") == "capturing background"
    stamper.payload(np.zeros((3, 4), np.uint8), 0)
    assert stamper.status("starting", "whatever") == "ok"
    with pytest.raises(RejectedField):
        stamper.payload(np.zeros((2, 2), np.uint8), 1)
    assert stamper.status("ok", "bad frames: field of 2x2") == "bad frames: field of 2x2"
    assert stamper.status("ok", "ok") == "ok"


def test_pixels_are_a_view_of_a_contiguous_field_and_a_copy_otherwise() -> None:
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert isinstance(pixels(grey), memoryview) and bytes(pixels(grey)) == grey.tobytes()
    assert pixels(grey[:, ::2]) == grey[:, ::2].tobytes()


def test_a_stored_background_is_the_given_one_else_the_saved_one(tmp_path: Path) -> None:
    logged: Logged = []
    report = lambda level, text: logged.append((level, text))  # noqa: E731
    saved = tmp_path / "run-background-cam0.png"
    assert stored_background(None, saved, report) is None
    img = np.full((3, 4), 77, np.uint8)
    save_background(saved, BackgroundCapture(1, img), report)
    np.testing.assert_array_equal(stored_background(None, saved, report), img)
    given = tmp_path / "given.png"
    cv2.imwrite(str(given), np.zeros((3, 4), np.uint8))
    assert stored_background(str(given), saved, report).max() == 0   # type: ignore[union-attr]
    assert logged[-1] == ("info", f"background from {given}")
    with pytest.raises(FileNotFoundError, match="not found"):
        stored_background(str(tmp_path / "none.png"), saved, report)
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="unreadable"):
        stored_background(str(tmp_path / "bad.png"), saved, report)


def test_the_background_answer_is_its_image(tmp_path: Path) -> None:
    img = np.arange(12, dtype=np.uint8).reshape(3, 4)
    msg = background_msg(img, "cam0", "opencv")
    h = msg.header
    assert (h.width, h.height, h.background, h.camera, h.source) == (4, 3, True, "cam0", "opencv")
    assert msg.encoding == "mono8" and msg.data == img.tobytes()


def _params(**over: Any) -> dict[str, Any]:
    params = {"camera": "cam0", "source": "sim", "log": None, "log_speed": 1.0,
              "loop": opencv_default("loop"), "device": opencv_default("device"),
              "rate_hz": opencv_default("rate_hz"), "exposure_s": opencv_default("exposure_s"),
              "retry_s": opencv_default("retry_s"), "max_retries": opencv_default("max_retries")}
    params.update(over)
    return params


def test_the_source_is_the_one_named(tmp_path: Path) -> None:
    subscribed: list[str] = []
    sim = open_source(_params(), lambda *a: None, lambda key, *a, **k: subscribed.append(key),
                      lambda n: None, lambda *a: None)
    assert isinstance(sim, SimCableSource) and sim.key == "ss/sim/camera/cam0"
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((3, 4), np.uint8))
    folder = open_source(_params(source="opencv", device=tmp_path), lambda *a: None,
                         lambda *a: None, lambda n: None, lambda *a: None)
    assert isinstance(folder, OpenCVSource) and folder.kind == "folder"
    with pytest.raises(SourceError, match="needs grabber.log"):
        open_source(_params(source="log"), lambda *a: None, lambda *a: None, lambda n: None,
                    lambda *a: None)
