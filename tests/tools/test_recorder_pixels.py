"""The recorder writes each camera field's pixels once; the log-reading side rebuilds the frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

from swingstrike.msgs import Frame, Probe
from swingstrike.logs.samples import SampleRecorder
from swingstrike.logs.writer import Recorder
from swingstrike.tools.render_log import render
from swingstrike.tools.replay_source import ReplaySource, Selection

FRAME_ENC = "application/protobuf;swingstrike.Frame"


def _record(path: Path, disc_frame, images: str = "raw", fields: int = 6) -> list[bytes]:
    """Probes, the sim camera cable and the grabber's frames of ``fields`` fields, as the bus
    delivers them; returns the grabber's frame payloads."""
    rec = Recorder(path, chunk_bytes=1 << 20, metadata={"run_id": "pixels"})
    samples = SampleRecorder(rec, images=images)
    sent = []
    t0 = 2_000_000_000_000
    for k in range(fields):
        t = t0 + k * 40_000_000
        frame = disc_frame(k, t, centre=(40.0 + 10 * k, 60.0))
        cable = Frame()
        cable.CopyFrom(frame)
        cable.header.published_ns = t + 3_000_000
        samples.record("ss/sim/camera/cam0", FRAME_ENC, cable.SerializeToString(), t + 4_000_000, t)
        payload = frame.SerializeToString()
        sent.append(payload)
        samples.record("ss/camera/cam0/frames", FRAME_ENC, payload, t + 5_000_000, t)
        samples.record("ss/fake/probe", "application/protobuf;swingstrike.Probe",
                       Probe(t_ns=t, seq=k).SerializeToString(), t + 6_000_000, t)
        if k == fields // 2:
            rec.flush()
    rec.close()
    return sent


def _stored(path: Path, tools) -> dict[str, list[tuple[str, bytes, int]]]:
    out: dict[str, list[tuple[str, bytes, int]]] = {}
    for topic, schema, data, _lt, pt in tools.stock_messages(path):
        out.setdefault(topic, []).append((schema, data, pt))
    return out


def test_each_fields_pixels_are_stored_once_and_replay_rebuilds_the_frames(tmp_path: Path,
                                                                          tools) -> None:
    log = tmp_path / "raw.mcap"
    sent = _record(log, tools.disc_frame)
    stored = _stored(log, tools)
    pixels = [Frame.FromString(p).data for p in sent]
    # the pixels of each field are in exactly one message of the log: its RawImage
    for px in pixels:
        holders = [t for t, msgs in stored.items() for _, data, _ in msgs if px in data]
        assert holders == ["ss/camera/cam0/image"]
    for (_, data, pt), px in zip(stored["ss/camera/cam0/image"], pixels):
        img = RawImage.FromString(data)
        assert (img.encoding, img.width, img.height, img.step, img.data) == ("mono8", 160, 120, 160, px)
        assert img.timestamp.ToNanoseconds() == pt
    # the frames and the sim camera cable keep their headers, without pixels
    for (schema, data, _), payload in zip(stored["ss/camera/cam0/frames"], sent):
        f = Frame.FromString(data)
        assert schema == "swingstrike.Frame" and f.data == b"" and f.encoding == "mono8"
        assert f.header == Frame.FromString(payload).header
    for schema, data, pt in stored["ss/sim/camera/cam0"]:
        h = Frame.FromString(data).header
        assert schema == "swingstrike.Frame" and not Frame.FromString(data).data
        assert (h.exposure_ns, h.published_ns - h.exposure_ns) == (pt, 3_000_000)
    # the replay side gives the grabber's frames back byte for byte (a window included)
    got = [m.data for m in ReplaySource(log, Selection(topics=("ss/camera/cam0/frames",))).messages()]
    assert got == sent
    source = ReplaySource(log, Selection(start_s=0.1))
    later = [m for m in source.messages() if m.topic == "ss/camera/cam0/frames"]
    assert [m.data for m in later] == sent[-len(later):] and 0 < len(later) < len(sent)
    assert source.restorer.unrestored == 0
    # log render draws the rebuilt pixels
    r = render(log, index=2, scale=1)
    grey = r.image[:, :, 0]
    assert np.array_equal(grey, np.frombuffer(pixels[2], np.uint8).reshape(120, 160))


@pytest.mark.parametrize("images", ["none", "compressed"])
def test_frames_keep_their_pixels_without_a_raw_image(tmp_path: Path, tools, images: str) -> None:
    """A JPEG is lossy and "none" writes no image: there the frames carry the pixels."""
    log = tmp_path / f"{images}.mcap"
    sent = _record(log, tools.disc_frame, images=images)
    stored = _stored(log, tools)
    assert [d for _, d, _ in stored["ss/camera/cam0/frames"]] == sent
    if images == "none":
        assert "ss/camera/cam0/image" not in stored
    else:
        assert {s for s, _, _ in stored["ss/camera/cam0/image"]} == {"foxglove.CompressedImage"}
    got = [m.data for m in ReplaySource(log, Selection(topics=("ss/camera/cam0/frames",))).messages()]
    assert got == sent


def test_a_frame_whose_image_is_missing_is_reported(tmp_path: Path, tools) -> None:
    """A header-only frame without its image replays as recorded, counted; render says why."""
    log = tmp_path / "orphan.mcap"
    rec = Recorder(log, chunk_bytes=1 << 20)
    samples = SampleRecorder(rec)
    frame = tools.disc_frame(0, 10_000)
    samples.record("ss/camera/cam0/frames", FRAME_ENC, frame.SerializeToString(), 20_000, 10_000)
    header_only = Frame()
    header_only.CopyFrom(frame)
    header_only.header.seq, header_only.header.exposure_ns = 1, 50_000
    header_only.ClearField("data")
    rec.write("ss/camera/cam0/frames", "swingstrike.Frame", header_only.SerializeToString(),
              60_000, 50_000)
    rec.close()
    source = ReplaySource(log, Selection(topics=("ss/camera/cam0/frames",)))
    got = [m.data for m in source.messages()]
    assert got == [frame.SerializeToString(), header_only.SerializeToString()]
    assert source.restorer.unrestored == 1
    from swingstrike.logs.segments import LogError
    with pytest.raises(LogError, match="header-only and its pixels are not in ss/camera/cam0/image"):
        render(log, index=1)


def test_invalid_samples_are_rejected(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "bad.mcap")
    samples = SampleRecorder(rec)
    for enc, payload, why in ((FRAME_ENC, b"\xff\xff\xff", "not a valid swingstrike.Frame"),
                              ("text/plain", b"x", "without a protobuf schema"),
                              ("application/protobuf;nope.Thing", b"", "unknown schema")):
        with pytest.raises(ValueError, match=why):
            samples.record("ss/x", enc, payload, 1, 1)
    rec.close()
