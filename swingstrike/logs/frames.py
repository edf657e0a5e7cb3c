"""Camera fields recorded header-only, with their pixels put back from the image topic.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from mcap.records import Channel, Message, Schema

from swingstrike.logs.decoding import SchemaDecoder
from swingstrike.logs.merged import iter_ordered
from swingstrike.logs.reader import FRAME_SCHEMA, LogScan


# -- frames recorded header-only ----------------------------------------------------------------

PIXELS_SCHEMA = "foxglove.RawImage"


def image_topic_for(frames_topic: str) -> str:
    """ss/camera/NAME/frames -> ss/camera/NAME/image: where the recorder keeps a frame's pixels."""
    head, sep, last = frames_topic.rpartition("/")
    return f"{head}/image" if sep and last == "frames" else f"{frames_topic}/image"


class FrameRestorer:
    """Puts back the pixels of frames the recorder wrote header-only.

    The recorder writes each camera field's pixels once: in the foxglove.RawImage on
    ss/camera/NAME/image, followed by the swingstrike.Frame on ss/camera/NAME/frames with an
    empty ``data`` and the same log_time and publish_time (swingstrike.logs.samples). Feed
    this the image messages (``add_image``) and it rebuilds each header-only frame
    (``restore``) as the grabber published it, byte for byte. Frames that carry their pixels pass unchanged.
    Decodes with the log's own schemas.
    """

    def __init__(self, scan: LogScan, decoder: SchemaDecoder | None = None) -> None:
        self.scan = scan
        self.decoder = decoder or SchemaDecoder()
        self.unrestored = 0          # header-only frames whose image the log lacks
        self._pixel_topics = {ch.topic for ch in scan.channels.values()
                              if (sc := scan.schema_of(ch)) is not None and sc.name == PIXELS_SCHEMA}
        self._pending: dict[tuple[str, int], tuple[Schema, bytes]] = {}

    def image_channels(self, frame_channel_ids: Iterable[int]) -> set[int]:
        """The RawImage channels that hold the pixels of these Frame channels."""
        want = set()
        for cid in frame_channel_ids:
            ch = self.scan.channels.get(cid)
            schema = self.scan.schema_of(ch) if ch is not None else None
            if schema is not None and schema.name == FRAME_SCHEMA:
                want.add(image_topic_for(ch.topic))  # type: ignore[union-attr]
        return {cid for cid, ch in self.scan.channels.items()
                if ch.topic in want and (s := self.scan.schema_of(ch)) is not None
                and s.name == PIXELS_SCHEMA}

    def add_image(self, channel: Channel, msg: Message) -> None:
        """Remember an image's bytes until its frame comes (the next message of its camera)."""
        schema = self.scan.schema_of(channel)
        if schema is None:
            return
        self._pending[(channel.topic, msg.publish_time)] = (schema, msg.data)
        if len(self._pending) > 64:  # an image whose frame never came (cut chunk): forget it
            del self._pending[next(iter(self._pending))]

    def restore(self, channel: Channel, msg: Message) -> Message:
        """The frame message with its pixels (unchanged when it has them, or is not a Frame of a
        camera with an image topic)."""
        schema = self.scan.schema_of(channel)
        if (schema is None or schema.name != FRAME_SCHEMA
                or image_topic_for(channel.topic) not in self._pixel_topics):
            return msg     # not a camera's frames (the sim camera cable stays header-only)
        frame = self.decoder.decode(schema, msg.data)
        h = frame.header  # type: ignore[attr-defined]
        size = int(h.width) * int(h.height)
        if frame.data or frame.encoding != "mono8" or size == 0:  # type: ignore[attr-defined]
            return msg
        image = self._pending.pop((image_topic_for(channel.topic), msg.publish_time), None)
        if image is None:
            self.unrestored += 1
            return msg
        pixels = self.decoder.decode(*image)
        if (pixels.encoding != "mono8" or len(pixels.data) != size  # type: ignore[attr-defined]
                or pixels.width != h.width or pixels.height != h.height):  # type: ignore[attr-defined]
            self.unrestored += 1
            return msg
        frame.data = pixels.data  # type: ignore[attr-defined]
        return Message(channel_id=msg.channel_id, sequence=msg.sequence, log_time=msg.log_time,
                       publish_time=msg.publish_time, data=frame.SerializeToString())


def iter_restored(scan: LogScan, channel_ids: Iterable[int] | None = None,
                  start_ns: int | None = None, end_ns: int | None = None,
                  restorer: FrameRestorer | None = None) -> Iterator[tuple[Channel, Message]]:
    """:func:`iter_ordered` with every header-only frame given back its pixels (FrameRestorer).

    The image channels that hold the pixels are read as well, but yielded only when asked for.
    """
    restorer = restorer or FrameRestorer(scan)
    wanted = set(scan.channels) if channel_ids is None else set(channel_ids)
    images = restorer.image_channels(wanted)
    for ch, msg in iter_ordered(scan, wanted | images, start_ns, end_ns):
        if msg.channel_id in images:
            restorer.add_image(ch, msg)
            if msg.channel_id not in wanted:
                continue
        yield ch, restorer.restore(ch, msg)


