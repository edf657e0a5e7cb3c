"""Recorder: subscribes to every topic and writes the run's log, one MCAP segment per start.

MCAP topics are the zenoh keys; each channel's schema is the protobuf FileDescriptorSet of
the message type the sample's encoding names, so the file decodes on its own. log_time is
the receive time, publish_time the data's own time (from the sample's attachment), both on
the stand's monotonic clock in ns. Chunked, zstd-compressed (level ``zstd_level``, 1 by
default), CRCs on, finalised with its summary on stop. Every ``flush_period_s`` (0.5 s) the
chunk in progress is written and the file fsynced, so a SIGKILL (or a power cut) loses at
most the samples of the last flush period. Every payload is parsed once with the type its
encoding names, so a log holds only valid messages; a sample that is not is rejected.

Segments. The supervisor restarts a crashed recorder with the same run id. A recorder never
truncates or overwrites a file: it creates its file exclusively, ``<run-id>.mcap`` when that
does not exist yet, else the first free ``<run-id>.N.mcap`` (N = 1, 2, ...), so what the
killed recorder wrote stays. The segment index is in the file's ``swingstrike`` metadata
(``segment``). The log tools read all segments of a run as one log, in log-time order
(``swingstrike.logs.segments.find_segments`` / ``swingstrike.logs.reader.scan_log``).

Each camera field's pixels are written once. With ``images = "raw"`` (the default) a
field on ss/camera/NAME/frames (swingstrike.Frame, mono8) is written as two messages with
the same log_time and publish_time, in this order:

1. ss/camera/NAME/image: foxglove.RawImage (mono8, stamped with the exposure time), which
   holds the pixels, for Foxglove's Image panel;
2. ss/camera/NAME/frames: the swingstrike.Frame with its header and encoding but an empty
   ``data`` (header-only).

The log-reading side (``swingstrike.logs.frames.FrameRestorer``, used by replay,
``--replace`` and ``log render``) puts the image's pixels back into the frame, which gives
the grabber's Frame byte for byte. The simulated stand's camera cable
(ss/sim/camera/NAME, a swingstrike.Frame) carries the same pixels as the grabber's frames,
so it is always recorded header-only: its header (exposure_ns, published_ns) measures the
simulated world's lag; its pixels are those of the grabber's frame of that exposure (a run
without a grabber records no pixels). With ``images = "compressed"`` the image is a JPEG
foxglove.CompressedImage (smaller, lossy), so the frames keep their pixels; with
``images = "none"`` there is no image topic and the frames keep their pixels.

params: flush_period_s (0.5), chunk_bytes (4 MiB), compression ("zstd" | "lz4" | "none"),
zstd_level (1: as small as level 3 on camera fields, at a seventh of its CPU), images
("raw" | "compressed" | "none"), jpeg_quality (90), exclude (list of key prefixes not to
record).
"""

from __future__ import annotations

import itertools
import os
import struct
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mcap.writer
import zenoh
import zstandard
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.message import DecodeError, Message
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.writer import CompressionType, Writer

from swingstrike import __version__
from swingstrike.msgs import Frame, UnknownSchema, file_descriptor_set, message_class
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.process import process_main
from swingstrike.logs.segments import segment_path

COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "none": CompressionType.NONE}
DEFAULT_ZSTD_LEVEL = 1
IMAGE_MODES = ("raw", "compressed", "none")
FRAME_SCHEMA = Frame.DESCRIPTOR.full_name
SIM_CAMERA_PREFIX = topics.SIM_CAMERA.format(camera="")
_TIME = struct.Struct("<q")   # the data time in a sample's attachment (swingstrike.runtime.bus)
_PROTOBUF = "application/protobuf;"


class _ZstdAtLevel:
    """What ``mcap.writer`` calls as ``zstandard.compress``, at a chosen level.

    mcap 1.6's Writer has no compression level and uses zstd's default, 3: on camera fields
    (sensor noise) that costs ~2.6 ms of CPU per 350x270 field, level 1 ~0.35 ms for a
    slightly better ratio (1.9). The recorder is a process of its own, so it sets the level
    for its writer module once.
    """

    def __init__(self, level: int) -> None:
        self.level = level
        self.compress = zstandard.ZstdCompressor(level=level).compress


def set_zstd_level(level: int) -> None:
    """Make every mcap Writer of this process compress its zstd chunks at ``level``."""
    if not 1 <= level <= 22:
        raise ValueError(f"zstd_level must be 1..22, got {level}")
    current = mcap.writer.zstandard
    if not (isinstance(current, _ZstdAtLevel) and current.level == level):
        mcap.writer.zstandard = _ZstdAtLevel(level)  # type: ignore[assignment]


class Recorder:
    """Writes samples to a new MCAP file; one channel per (topic, schema).

    The file is created exclusively: a path that exists raises FileExistsError and is left
    as it was (a recorder never truncates a log). :meth:`for_run` picks the run's next
    segment file. The header and metadata are on disk (fsynced) when the constructor returns.
    """

    def __init__(self, path: Path, *, chunk_bytes: int = 4 << 20,
                 compression: str = "zstd", zstd_level: int = DEFAULT_ZSTD_LEVEL,
                 metadata: dict[str, str] | None = None) -> None:
        if compression not in COMPRESSION:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSION)}, "
                             f"got {compression!r}")
        if chunk_bytes <= 0:
            raise ValueError(f"chunk_bytes must be positive, got {chunk_bytes}")
        if compression == "zstd":
            set_zstd_level(zstd_level)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file = path.open("xb")     # FileExistsError: never truncate what is there
        self._writer = Writer(self._file, chunk_size=chunk_bytes,
                              compression=COMPRESSION[compression], enable_crcs=True)
        self._writer.start(profile="", library=f"swingstrike {__version__}")
        if metadata:
            self._writer.add_metadata("swingstrike", metadata)
        self.flush()                     # a file killed from here on still opens as MCAP
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._seq: dict[int, int] = {}
        self.messages = 0
        self.bytes = 0

    def channel(self, topic: str, schema: str) -> int:
        """Channel id for a topic and schema; registers both on first use.

        Raises UnknownSchema when no registered message type has that name.
        """
        key = (topic, schema)
        cid = self._channels.get(key)
        if cid is None:
            message_class(schema)  # raises UnknownSchema
            sid = self._schemas.get(schema)
            if sid is None:
                sid = self._writer.register_schema(name=schema, encoding="protobuf",
                                                   data=file_descriptor_set(schema))
                self._schemas[schema] = sid
            cid = self._writer.register_channel(topic=topic, message_encoding="protobuf",
                                                schema_id=sid)
            self._channels[key] = cid
            self._seq[cid] = 0
        return cid

    def write(self, topic: str, schema: str, payload: bytes, log_time_ns: int,
              publish_time_ns: int) -> None:
        cid = self._channels.get((topic, schema))
        if cid is None:
            cid = self.channel(topic, schema)
        seq = self._seq[cid]
        self._seq[cid] = seq + 1
        self._writer.add_message(channel_id=cid, log_time=log_time_ns, data=payload,
                                 publish_time=publish_time_ns, sequence=seq)
        self.messages += 1
        self.bytes += len(payload)

    @classmethod
    def for_run(cls, run_dir: str | Path, run_id: str, *, metadata: dict[str, str] | None = None,
                **options: Any) -> Recorder:
        """A recorder on the run's first free segment file: ``<run-id>.mcap``, else
        ``<run-id>.1.mcap``, ``<run-id>.2.mcap``, ... (swingstrike.logs.segments.segment_path).

        Each candidate is created exclusively, so two recorders never share a file and an
        existing one is never opened for writing. ``metadata`` gets ``run_id`` and
        ``segment`` (the index); ``options`` are the constructor's.
        """
        for index in itertools.count():
            path = segment_path(run_dir, run_id, index)
            try:
                meta = {"run_id": run_id, "segment": str(index),
                        **{k: v for k, v in (metadata or {}).items()
                           if k not in ("run_id", "segment")}}
                rec = cls(path, metadata=meta, **options)
            except FileExistsError:
                continue
            rec.segment = index
            return rec
        raise AssertionError("unreachable")

    def flush(self) -> None:
        """Write the chunk in progress and everything buffered, then fsync the file: what was
        written before this call survives a SIGKILL of the process and a crash of the machine."""
        self._writer.flush()             # finishes the chunk, writes it and flushes the stream
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Finalise the file (summary, footer), fsync and close it."""
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()


def frame_image(frame: Frame, mode: str, jpeg_quality: int = 90) -> Message:
    """The Foxglove image of a camera field (mono8), stamped with its exposure time."""
    h = frame.header
    stamp = Timestamp(seconds=h.exposure_ns // 1_000_000_000, nanos=h.exposure_ns % 1_000_000_000)
    if mode == "raw":
        return RawImage(timestamp=stamp, frame_id=h.camera, width=h.width, height=h.height,
                        encoding="mono8", step=h.width, data=frame.data)
    # imported here: only JPEG images need OpenCV, and a restarted recorder should be up fast
    import cv2  # noqa: PLC0415
    import numpy as np  # noqa: PLC0415

    pixels = np.frombuffer(frame.data, dtype=np.uint8).reshape(h.height, h.width)
    ok, jpeg = cv2.imencode(".jpg", pixels, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return CompressedImage(timestamp=stamp, frame_id=h.camera, data=jpeg.tobytes(),
                           format="jpeg")


def image_topic_for(frames_topic: str) -> str:
    """ss/camera/NAME/frames -> ss/camera/NAME/image."""
    return frames_topic[: -len("frames")] + "image"


def is_frames_topic(topic: str) -> bool:
    """A grabber's frames (ss/camera/NAME/frames), whose fields get a Foxglove image."""
    return topic.endswith("/frames")


def is_sim_camera_topic(topic: str) -> bool:
    """The simulated stand's camera cable (ss/sim/camera/NAME): recorded header-only."""
    return topic.startswith(SIM_CAMERA_PREFIX)


class SampleRecorder:
    """What the recorder does with one sample (see module docstring); no zenoh in it, so tests
    drive it directly with ``record(topic, encoding, payload, received_ns, data_ns)``."""

    def __init__(self, rec: Recorder, *, images: str = "raw", jpeg_quality: int = 90,
                 exclude: tuple[str, ...] = ()) -> None:
        if images not in IMAGE_MODES:
            raise ValueError(f"images must be one of {', '.join(IMAGE_MODES)}, got {images!r}")
        self.rec = rec
        self.images = images
        self.jpeg_quality = jpeg_quality
        self.exclude = exclude
        # per encoding string: (schema name, message class), or the reason it is not recordable
        self._types: dict[str, tuple[str, type[Message]] | str] = {}

    def _type_of(self, encoding: str) -> tuple[str, type[Message]] | str:
        found = self._types.get(encoding)
        if found is None:
            schema = encoding[len(_PROTOBUF):] if encoding.startswith(_PROTOBUF) else ""
            if not schema:
                found = f"sample without a protobuf schema (encoding {encoding!r})"
            else:
                try:
                    found = (schema, message_class(schema))
                except UnknownSchema as exc:
                    found = str(exc)
            self._types[encoding] = found
        return found

    def record(self, topic: str, encoding: str, payload: bytes, received_ns: int,
               data_ns: int) -> None:
        """Validate and write one sample; ValueError (a rejection) when it is not recordable."""
        if self.exclude and topic.startswith(self.exclude):
            return
        found = self._type_of(encoding)
        if isinstance(found, str):
            raise ValueError(f"{topic}: {found}; not recorded")
        schema, cls = found
        try:
            msg = cls.FromString(payload)  # a log holds only valid messages
        except DecodeError as exc:
            raise ValueError(f"{topic}: payload is not a valid {schema} ({exc}); "
                             "not recorded") from None
        if schema == FRAME_SCHEMA:
            payload = self._frame(topic, msg, payload, received_ns, data_ns)  # type: ignore[arg-type]
        self.rec.write(topic, schema, payload, received_ns, data_ns)

    def _frame(self, topic: str, frame: Frame, payload: bytes, received_ns: int,
               data_ns: int) -> bytes:
        """The Frame payload to write (header-only when its pixels are written elsewhere);
        writes the Foxglove image first."""
        if is_sim_camera_topic(topic):
            return _header_only(frame) if frame.data else payload
        if self.images == "none" or not is_frames_topic(topic):
            return payload
        h = frame.header
        if frame.encoding != "mono8" or h.width * h.height == 0 or len(frame.data) != h.width * h.height:
            return payload
        img = frame_image(frame, self.images, self.jpeg_quality)
        self.rec.write(image_topic_for(topic), img.DESCRIPTOR.full_name,
                       img.SerializeToString(), received_ns, data_ns)
        return _header_only(frame) if self.images == "raw" else payload


def _header_only(frame: Frame) -> bytes:
    """A Frame's bytes without its pixels (header and encoding kept)."""
    frame.ClearField("data")
    return frame.SerializeToString()


EVALUATION = True   # reads the simulator's truth: evaluation, not pipeline


def sample_handler(samples: SampleRecorder) -> Callable[[zenoh.Sample, int], None]:
    """The raw zenoh subscription handler: the sample's key, encoding, payload and data time."""
    unpack = _TIME.unpack
    size = _TIME.size

    def on_sample(sample: zenoh.Sample, received_ns: int) -> None:
        att = sample.attachment
        raw = att.to_bytes() if att is not None else b""
        data_ns = unpack(raw)[0] if len(raw) == size else received_ns
        samples.record(str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes(),
                       received_ns, data_ns)

    return on_sample


# The recorder's params, checked before setup (swingstrike.runtime.params; docs/params.md).
PARAMS = ParamSpec(
    "recorder",
    Param("flush_period_s", float, 0.5, "flush the MCAP this often (a crash loses at most "
          "this much), s", gt=0.0, le=60.0),
    Param("chunk_bytes", int, 4 << 20, "MCAP chunk size, bytes", ge=1024, le=1 << 30),
    Param("compression", str, "zstd", "chunk compression", choices=tuple(COMPRESSION)),
    Param("zstd_level", int, DEFAULT_ZSTD_LEVEL, "zstd level (1: as small as 3 on camera "
          "fields at a seventh of its CPU)", ge=1, le=22),
    Param("images", str, "raw", "camera fields as foxglove.RawImage (pixels once), JPEG "
          "CompressedImage, or no image topic", choices=IMAGE_MODES),
    Param("jpeg_quality", int, 90, "JPEG quality with images = \"compressed\"", ge=1, le=100),
    Param("exclude", list, [], "key prefixes not to record", items=str),
)


def setup(node: Node, params: dict[str, Any]) -> Recorder:
    flush_period_s = float(params.get("flush_period_s", 0.5))
    if not flush_period_s > 0:
        raise ValueError(f"flush_period_s must be positive, got {flush_period_s}")
    rec = Recorder.for_run(node.run_dir, node.run_id,
                           chunk_bytes=int(params.get("chunk_bytes", 4 << 20)),
                           compression=str(params.get("compression", "zstd")),
                           zstd_level=int(params.get("zstd_level", DEFAULT_ZSTD_LEVEL)),
                           metadata={"clock": "monotonic_ns",
                                     "launch": str(getattr(node, "launch").path)})
    path = rec.path
    samples = SampleRecorder(rec, images=str(params.get("images", "raw")),
                             jpeg_quality=int(params.get("jpeg_quality", 90)),
                             exclude=tuple(params.get("exclude", [])))
    # every sample is stamped on receipt; they are written in batches when the loop next
    # wakes (at most IDLE_WAKE_S later), not one main-loop wake per sample
    node.subscribe(topics.ALL, object, sample_handler(samples), raw=True,  # type: ignore[arg-type]
                   maxlen=100_000, wake=False)
    node.every(flush_period_s, rec.flush)     # and fsync: a SIGKILL loses at most this much
    node.log("info", f"recording to {path}"
             + (f" (segment {rec.segment}: the run's earlier segments are kept)"
                if rec.segment else ""))
    return rec


if __name__ == "__main__":
    sys.exit(process_main(setup, evaluation=True))
