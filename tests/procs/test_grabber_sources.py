"""The grabber's plug-ins without a bus: the sim camera cable source and the background."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from swingstrike.grabber.background import BackgroundCapture
from swingstrike.grabber.sources import CameraSource, OpenCVSource, SimCableSource
from swingstrike.msgs import Frame, FrameHeader


def _field(seq: int, pixels: bytes, w: int = 4, h: int = 3, encoding: str = "mono8") -> Frame:
    return Frame(header=FrameHeader(seq=seq, exposure_ns=1_000 + seq, width=w, height=h),
                 encoding=encoding, data=pixels)


def test_the_sim_cable_delivers_each_field_and_counts_the_skipped_ones() -> None:
    subscribed: dict[str, Any] = {}
    got: list[tuple[np.ndarray, int]] = []
    drops: list[int] = []
    src = SimCableSource("ss/sim/camera/cam0", lambda img, t: got.append((img.copy(), t)),
                         lambda key, cls, handler, keep, depth: subscribed.update(
                             key=key, cls=cls, handler=handler, keep=keep, depth=depth),
                         drops.append)
    assert isinstance(src, CameraSource) and src.status == "starting"
    src.start()
    assert subscribed["key"] == "ss/sim/camera/cam0" and subscribed["keep"] == "latest"
    assert subscribed["depth"] == 2     # a hiccup shorter than a field period drops nothing
    assert subscribed["cls"] is Frame
    for seq in (0, 1, 4):
        subscribed["handler"](_field(seq, bytes(range(seq, seq + 12))))
    assert [t for _, t in got] == [1_000, 1_001, 1_004] and drops == [2]
    assert got[2][0].shape == (3, 4) and got[2][0][0, 0] == 4 and src.status == "ok"


@pytest.mark.parametrize("frame", [
    _field(0, bytes(11)),                       # short of 4 x 3
    _field(0, bytes(12), encoding="rgb8"),
    _field(0, b"", w=0, h=0),
])
def test_a_sim_field_that_is_not_its_stated_image_is_refused(frame: Frame) -> None:
    got: list[Any] = []
    src = SimCableSource("k", lambda img, t: got.append(t), lambda *a, **k: None, lambda n: None)
    with pytest.raises(ValueError, match="sim camera field"):
        src.on_field(frame)
    assert got == []


def test_the_opencv_source_is_a_camera_source(tmp_path: Any) -> None:
    import cv2

    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((3, 4), np.uint8))
    from swingstrike.grabber.sources import OpenCVSourceConfig

    src = OpenCVSource(OpenCVSourceConfig(device=str(tmp_path)), lambda *a: None,
                       lambda *a: None)
    assert isinstance(src, CameraSource) and src.kind == "folder"


def test_the_background_is_the_median_of_the_first_fields() -> None:
    rng = np.random.default_rng(3)
    fields = [rng.integers(0, 256, (3, 4), dtype=np.uint8) for _ in range(5)]
    bg = BackgroundCapture(5)
    done = [bg.add(f) for f in fields]
    assert done == [False, False, False, False, True] and bg.done
    np.testing.assert_array_equal(bg.image, np.median(np.stack(fields), axis=0).astype(np.uint8))
    assert bg.add(fields[0]) is False                  # once done, fields change nothing
    np.testing.assert_array_equal(bg.image, np.median(np.stack(fields), axis=0).astype(np.uint8))


def test_the_background_copies_its_fields_and_a_stored_one_is_done_at_once() -> None:
    buf = np.full((2, 2), 7, np.uint8)
    bg = BackgroundCapture(2)
    bg.add(buf)
    buf[:] = 9                                         # the source reuses its buffer
    bg.add(buf)
    np.testing.assert_array_equal(bg.image, np.full((2, 2), 8, np.uint8))
    stored = BackgroundCapture(8, image=np.zeros((2, 2), np.uint8))
    assert stored.done and stored.add(buf) is False
    assert BackgroundCapture(0).n_fields == 1


def test_a_log_source_names_what_is_wrong_with_its_log(tmp_path: Any) -> None:
    from mcap.writer import Writer

    from swingstrike.grabber.log_source import LogSource, LogSourceConfig
    from swingstrike.grabber.sources import SourceError

    def make(path: Any, **kw: Any) -> LogSource:
        return LogSource(LogSourceConfig(log=str(path), **kw), lambda *a: None, lambda *a: None)

    with pytest.raises(SourceError, match="no such file"):
        make(tmp_path / "missing.mcap")
    empty = tmp_path / "empty.mcap"
    with empty.open("wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with pytest.raises(SourceError, match="no fields of camera cam0"):
        make(empty)
    with pytest.raises(SourceError, match="speed must be > 0"):
        make(empty, speed=0.0)
