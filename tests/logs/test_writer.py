"""The writing side of the logs (swingstrike.logs.writer and .samples), read back with the
reading side: a round trip, the segments, the topic classification and the rejections."""

from __future__ import annotations

from pathlib import Path

import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

from swingstrike.logs.frames import image_topic_for, iter_restored
from swingstrike.logs.merged import iter_decoded, scan_log
from swingstrike.logs.samples import (SampleRecorder, frame_image, is_frames_topic,
                                      is_sim_camera_topic)
from swingstrike.logs.writer import Recorder, set_zstd_level
from swingstrike.msgs import Frame, Probe

PROBE_ENC = "application/protobuf;swingstrike.Probe"
FRAME_ENC = "application/protobuf;swingstrike.Frame"


def _frame(t_ns: int, width: int = 8, height: int = 4) -> Frame:
    f = Frame(encoding="mono8", data=bytes(range(width * height)))
    f.header.camera, f.header.width, f.header.height = "cam0", width, height
    f.header.exposure_ns = t_ns
    return f


def test_the_topic_classification() -> None:
    assert is_frames_topic("ss/camera/cam0/frames") and not is_frames_topic("ss/camera/cam0")
    assert is_sim_camera_topic("ss/sim/camera/cam0") and not is_sim_camera_topic(
        "ss/camera/cam0/frames")
    assert image_topic_for("ss/camera/cam0/frames") == "ss/camera/cam0/image"


def test_a_recorded_log_reads_back_with_its_times_and_metadata(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "run.mcap", chunk_bytes=4096, compression="lz4",
                   metadata={"run_id": "rt"})
    for k in range(5):
        rec.write("ss/fake/probe", "swingstrike.Probe", Probe(t_ns=k, seq=k).SerializeToString(),
                  1_000 + k, 500 + k)
        if k == 2:
            rec.flush()
    rec.close()
    assert (rec.messages, rec.bytes > 0) == (5, True)
    got = list(iter_decoded(tmp_path / "run.mcap"))
    assert [(t, s, lt, m.seq) for t, s, lt, m in got] == [
        ("ss/fake/probe", "swingstrike.Probe", 1_000 + k, k) for k in range(5)]
    scan = scan_log(tmp_path / "run.mcap")
    assert scan.files[0].finalised


def test_for_run_takes_the_next_free_segment_and_never_overwrites(tmp_path: Path) -> None:
    first = Recorder.for_run(tmp_path, "r1", metadata={"segment": "ignored", "clock": "x"})
    first.close()
    before = (tmp_path / "r1.mcap").read_bytes()
    second = Recorder.for_run(tmp_path, "r1")
    second.close()
    assert (first.segment, second.segment) == (0, 1)
    assert second.path == tmp_path / "r1.1.mcap"
    assert (tmp_path / "r1.mcap").read_bytes() == before
    with pytest.raises(FileExistsError):
        Recorder(tmp_path / "r1.mcap")
    with pytest.raises(ValueError, match="zstd_level"):
        set_zstd_level(0)
    with pytest.raises(ValueError, match="compression"):
        Recorder(tmp_path / "x.mcap", compression="gzip")


def test_a_field_is_written_as_its_image_then_the_header_only_frame(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "f.mcap")
    samples = SampleRecorder(rec)
    frame = _frame(7_000)
    samples.record("ss/camera/cam0/frames", FRAME_ENC, frame.SerializeToString(), 9_000, 7_000)
    cable = _frame(7_000)
    samples.record("ss/sim/camera/cam0", FRAME_ENC, cable.SerializeToString(), 9_500, 7_000)
    rec.close()
    stored = [(t, s, m) for t, s, _lt, m in iter_decoded(tmp_path / "f.mcap")]
    assert [(t, s) for t, s, _ in stored] == [("ss/camera/cam0/image", "foxglove.RawImage"),
                                              ("ss/camera/cam0/frames", "swingstrike.Frame"),
                                              ("ss/sim/camera/cam0", "swingstrike.Frame")]
    assert stored[0][2].data == frame.data and stored[1][2].data == b""
    assert stored[2][2].data == b""
    assert stored[2][2].header.SerializeToString() == cable.header.SerializeToString()
    # the reading side puts the pixels back: the grabber's frame byte for byte
    scan = scan_log(tmp_path / "f.mcap")
    restored = [m.data for ch, m in iter_restored(scan) if ch.topic == "ss/camera/cam0/frames"]
    assert restored == [frame.SerializeToString()]


def test_images_of_a_field() -> None:
    frame = _frame(3_000_000_001)
    raw = frame_image(frame, "raw")
    assert isinstance(raw, RawImage) and (raw.step, raw.data) == (8, frame.data)
    assert (raw.timestamp.seconds, raw.timestamp.nanos) == (3, 1)
    jpeg = frame_image(frame, "compressed", 80)
    assert isinstance(jpeg, CompressedImage) and jpeg.format == "jpeg"
    assert jpeg.data.startswith(b"\xff\xd8")


def test_samples_that_are_not_valid_messages_are_rejected(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "bad.mcap")
    samples = SampleRecorder(rec, exclude=("ss/skip",))
    with pytest.raises(ValueError, match="without a protobuf schema"):
        samples.record("ss/a", "text/plain", b"x", 1, 1)
    with pytest.raises(ValueError, match="unknown schema"):
        samples.record("ss/a", "application/protobuf;nope.Nope", b"", 1, 1)
    with pytest.raises(ValueError, match="not a valid swingstrike.Probe"):
        samples.record("ss/a", PROBE_ENC, b"\xff\xff\xff", 1, 1)
    samples.record("ss/skip/this", PROBE_ENC, b"\xff", 1, 1)     # excluded: not even parsed
    with pytest.raises(ValueError, match="images must be"):
        SampleRecorder(rec, images="png")
    rec.close()
    assert rec.messages == 0
