"""What the recorder writes for one bus sample: validated, and camera fields' pixels once.

Every payload is parsed once with the type its encoding names, so a log holds only valid
messages; a sample that is not is rejected (ValueError). No zenoh here: the recorder process
hands each sample's key, encoding, payload, receive time and data time to
:meth:`SampleRecorder.record`.

Each camera field's pixels are written once. With ``images = "raw"`` (the default) a
field on ss/camera/NAME/frames (swingstrike.Frame, mono8) is written as two messages with
the same log_time and publish_time, in this order:

1. ss/camera/NAME/image: foxglove.RawImage (mono8, stamped with the exposure time), which
   holds the pixels, for Foxglove's Image panel;
2. ss/camera/NAME/frames: the swingstrike.Frame with its header and encoding but an empty
   ``data`` (header-only).

The log-reading side (swingstrike.logs.frames.FrameRestorer, used by replay, ``--replace``
and ``log render``) puts the image's pixels back into the frame, which gives the grabber's
Frame byte for byte. The simulated stand's camera cable (ss/sim/camera/NAME, a
swingstrike.Frame) carries the same pixels as the grabber's frames, so it is always
recorded header-only: its header (exposure_ns, published_ns) measures the simulated world's
lag; its pixels are those of the grabber's frame of that exposure (a run without a grabber
records no pixels). With ``images = "compressed"`` the image is a JPEG
foxglove.CompressedImage (smaller, lossy), so the frames keep their pixels; with
``images = "none"`` there is no image topic and the frames keep their pixels.
"""

from __future__ import annotations

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.message import DecodeError, Message
from google.protobuf.timestamp_pb2 import Timestamp

from swingstrike.logs.frames import image_topic_for
from swingstrike.logs.reader import FRAME_SCHEMA
from swingstrike.logs.writer import Recorder
from swingstrike.msgs import Frame, UnknownSchema, message_class
from swingstrike.runtime import topics

IMAGE_MODES = ("raw", "compressed", "none")
SIM_CAMERA_PREFIX = topics.SIM_CAMERA.format(camera="")
_PROTOBUF = "application/protobuf;"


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
