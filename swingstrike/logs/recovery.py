"""Recovering a log cut short (`swingstrike log recover`): every whole record, rewritten.
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import Channel, Header, Message, Schema
from mcap.writer import CompressionType, Writer

from swingstrike.logs.reader import TruncatedTail, Unit, scan_file
from swingstrike.logs.records import MAGIC, RECORD_HEAD
from swingstrike.logs.segments import LogError


# -- log recover --------------------------------------------------------------------------------

@dataclass
class RecoverReport:
    """What `log recover` kept and what it could not."""

    source: Path
    output: Path
    kept_messages: int = 0
    kept_chunks: int = 0
    kept_topics: dict[str, int] = field(default_factory=dict)
    bad_units: list[Unit] = field(default_factory=list)
    orphans: int = 0
    tail: TruncatedTail | None = None
    lost_bytes: int = 0
    stop_reason: str = ""
    was_finalised: bool = False
    start_ns: int = 0
    end_ns: int = 0


class _RecoverWriter:
    """A scan hook that copies every message into a new, finalised MCAP."""

    def __init__(self, writer: Writer) -> None:
        self.writer = writer
        self.schema_ids: dict[int, int] = {}
        self.channel_ids: dict[int, int] = {}
        self.topics: dict[str, int] = {}

    def __call__(self, channel: Channel, schema: Schema | None, msg: Message) -> None:
        cid = self.channel_ids.get(channel.id)
        if cid is None:
            sid = 0
            if schema is not None:
                sid = self.schema_ids.get(schema.id, 0)
                if not sid:
                    sid = self.writer.register_schema(name=schema.name,
                                                      encoding=schema.encoding,
                                                      data=schema.data)
                    self.schema_ids[schema.id] = sid
            cid = self.writer.register_channel(topic=channel.topic,
                                               message_encoding=channel.message_encoding,
                                               schema_id=sid, metadata=dict(channel.metadata))
            self.channel_ids[channel.id] = cid
        self.writer.add_message(channel_id=cid, log_time=msg.log_time, data=msg.data,
                                publish_time=msg.publish_time, sequence=msg.sequence)
        self.topics[channel.topic] = self.topics.get(channel.topic, 0) + 1


def default_recovered_path(src: Path) -> Path:
    return src.with_name(f"{src.stem}.recovered.mcap")


def recover(src: str | Path, dst: str | Path | None = None, *, force: bool = False
            ) -> RecoverReport:
    """Rewrite every message of every good chunk of ``src`` into a finalised MCAP at ``dst``.

    Written to a temporary file and renamed at the end, so a failure leaves no half
    output. Raises LogError when there is nothing to recover or the output is unusable.
    """
    src = Path(src)
    out = Path(dst) if dst is not None else default_recovered_path(src)
    if out.exists() and out.resolve() == src.resolve():
        raise LogError(f"{out}: the output would overwrite the log being recovered")
    if out.exists() and not force:
        raise LogError(f"{out} exists; pass --force to overwrite it or -o another path")
    if out.is_dir():
        raise LogError(f"{out} is a directory")
    if not src.exists():
        raise LogError(f"{src}: no such file")
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    try:
        fh = tmp.open("wb")
    except OSError as exc:
        raise LogError(f"cannot write {out}: {exc.strerror}") from None
    try:
        with fh:
            # Only the header is read first so that profile and library carry over.
            writer = Writer(fh, chunk_size=4 << 20, compression=CompressionType.ZSTD,
                            enable_crcs=True)
            hook = _RecoverWriter(writer)
            header = _read_header(src)
            writer.start(profile=header.profile if header else "",
                         library=header.library if header else "swingstrike log recover")
            scan = scan_file(src, hook)     # one file: each segment of a log is its own
            if scan.message_count == 0:
                raise LogError(f"{src}: no complete chunk with messages "
                               f"({scan.stop_reason}); nothing to recover")
            for meta in scan.metadata:
                writer.add_metadata(meta.name, dict(meta.metadata))
            for att in scan.attachments:
                writer.add_attachment(create_time=att.create_time, log_time=att.log_time,
                                      name=att.name, media_type=att.media_type, data=att.data)
            writer.add_metadata("swingstrike.recovered", {
                "source": str(src), "stop_reason": scan.stop_reason,
                "kept_messages": str(scan.message_count),
                "bad_chunks": str(len(scan.bad_units)), "lost_tail_bytes": str(scan.lost_bytes)})
            writer.finish()
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return RecoverReport(source=src, output=out, kept_messages=scan.message_count,
                         kept_chunks=len(scan.good_units), kept_topics=dict(hook.topics),
                         bad_units=scan.bad_units, orphans=scan.orphans, tail=scan.tail,
                         lost_bytes=scan.lost_bytes, stop_reason=scan.stop_reason,
                         was_finalised=scan.finalised, start_ns=scan.start_ns,
                         end_ns=scan.end_ns)


def _read_header(path: Path) -> Header | None:
    try:
        with path.open("rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                return None
            opcode, length = RECORD_HEAD.unpack(f.read(9))
            if opcode != Opcode.HEADER:
                return None
            return Header.read(ReadDataStream(io.BytesIO(f.read(length))))
    except (OSError, struct.error, EndOfFile, UnicodeDecodeError):
        return None


