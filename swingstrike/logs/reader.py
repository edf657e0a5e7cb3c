"""Reading an MCAP log file record by record: the scanner and what it found (LogScan).

The scanner reads what is there, chunk by chunk, and says where a file stops (a log cut by a
SIGKILL or a power cut is read up to its last whole chunk); the records themselves are
opened and parsed by swingstrike.logs.records. swingstrike.logs.merged's :func:`scan_log`
reads a run's segments as one log, its :func:`iter_ordered` gives their messages in
log-time order.
"""

from __future__ import annotations

import dataclasses
import io
import os
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import (Attachment, Channel, ChunkIndex, DataEnd, Footer, Header, Message,
                          Metadata, Schema, Statistics)

from swingstrike.logs.records import (CHUNK_FIXED, MAGIC, RECORD_HEAD, RECORD_READERS,
                                      SKIPPED_OPCODES, open_chunk, opname)
from swingstrike.logs.segments import LogError


FRAME_SCHEMA = "swingstrike.Frame"

MessageHook = Callable[[Channel, "Schema | None", Message], None]


# -- the record scanner --------------------------------------------------------------------------

@dataclass
class Unit:
    """One chunk of the data section (or a run of messages written outside chunks)."""

    index: int
    offset: int                   # of its opcode byte
    length: int                   # of the whole record (opcode and length included)
    start_ns: int
    end_ns: int
    compression: str = ""
    data_offset: int = 0
    compressed_size: int = 0
    uncompressed_size: int = 0
    crc: int = 0
    status: str = "unchecked"     # ok | crc mismatch | corrupt: ... | unsupported compression ...
    messages: int = 0
    channel_counts: dict[int, int] = field(default_factory=dict)
    loose: list[Message] | None = None
    # In a log of several segment files: the file holding this unit (None: the scan's own
    # path) and, for segments after the first, file channel id -> the log's channel id.
    path: Path | None = None
    channel_map: dict[int, int] | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass
class ChannelStats:
    """What the scan counted on one channel."""

    messages: int = 0
    bytes: int = 0
    first_ns: int = 0
    last_ns: int = 0
    first_publish_ns: int = 0
    last_publish_ns: int = 0


@dataclass
class TruncatedTail:
    """The incomplete record where the file ends (the write the recorder never finished)."""

    offset: int
    opcode: str
    have_bytes: int
    need_bytes: int
    start_ns: int | None = None   # the lost chunk's time range when its header survived
    end_ns: int | None = None


@dataclass
class LogScan:
    """Everything a sequential pass over an MCAP file found (see :func:`scan_log`)."""

    path: Path
    size: int
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    units: list[Unit] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    stats: dict[int, ChannelStats] = field(default_factory=dict)
    data_end: bool = False
    footer: Footer | None = None
    closing_magic: bool = False
    statistics: Statistics | None = None
    chunk_indexes: int = 0
    stop_offset: int = 0
    stop_reason: str = ""
    tail: TruncatedTail | None = None
    invalid: bool = False          # scanning stopped at a record that made no sense
    orphans: int = 0               # messages whose channel was never defined (lost)
    problems: list[str] = field(default_factory=list)
    # A log of several segment files (see find_segments): each readable file's own scan, in
    # order; the fields above then describe the whole (channel and schema ids are the log's,
    # ``path`` is the first file, ``size`` their sum). Empty for a log of one file.
    segments: list[LogScan] = field(default_factory=list)
    unreadable: list[str] = field(default_factory=list)   # segment files that are not MCAP

    @property
    def files(self) -> list[LogScan]:
        """The scan of each file read: the segments of a log of several, else this one."""
        return self.segments or [self]

    @property
    def finalised(self) -> bool:
        """Footer read and closing magic present: the writer finished (every segment's)."""
        if self.segments:
            return not self.unreadable and all(s.finalised for s in self.segments)
        return self.footer is not None and self.closing_magic

    @property
    def has_summary(self) -> bool:
        if self.segments:
            return all(s.has_summary for s in self.segments)
        return self.footer is not None and self.footer.summary_start != 0

    @property
    def chunks(self) -> list[Unit]:
        return [u for u in self.units if u.loose is None]

    @property
    def good_units(self) -> list[Unit]:
        return [u for u in self.units if u.ok]

    @property
    def bad_units(self) -> list[Unit]:
        return [u for u in self.units if not u.ok]

    @property
    def damaged(self) -> bool:
        """Anything lost or unfinished: needs `log recover` (or says why it cannot help)."""
        return (not self.finalised) or bool(self.bad_units) or self.orphans > 0 or self.invalid

    @property
    def message_count(self) -> int:
        return sum(s.messages for s in self.stats.values())

    @property
    def start_ns(self) -> int:
        return min((s.first_ns for s in self.stats.values() if s.messages), default=0)

    @property
    def end_ns(self) -> int:
        return max((s.last_ns for s in self.stats.values() if s.messages), default=0)

    @property
    def lost_bytes(self) -> int:
        """Bytes after the last record that could be read."""
        return self.size - self.stop_offset

    def schema_of(self, channel: Channel) -> Schema | None:
        return self.schemas.get(channel.schema_id) if channel.schema_id else None

    def topics(self) -> list[str]:
        return sorted({c.topic for c in self.channels.values()})

    def load(self, unit: Unit) -> list[Message]:
        """The messages of one good unit (decompressed again from its file), with the log's
        channel ids."""
        if unit.loose is not None:
            return list(unit.loose)
        path = unit.path or self.path
        try:
            with path.open("rb") as f:
                f.seek(unit.data_offset)
                data = f.read(unit.compressed_size)
        except OSError as exc:
            raise LogError(f"{path}: cannot read ({exc.strerror})") from None
        opened = open_chunk(data, unit.compression, unit.uncompressed_size, unit.crc)
        if opened.problem:
            raise LogError(f"{path}: chunk at offset {unit.offset} changed since it "
                           f"was checked: {opened.problem}")
        messages = [r for r in opened.records if isinstance(r, Message)]
        return messages if unit.channel_map is None else remap_channels(messages, unit.channel_map)


def remap_channels(messages: list[Message], channel_map: dict[int, int]) -> list[Message]:
    """Messages with the log's channel ids; those of channels never defined are dropped."""
    out = []
    for m in messages:
        cid = channel_map.get(m.channel_id)
        if cid is None:
            continue
        out.append(m if cid == m.channel_id else dataclasses.replace(m, channel_id=cid))
    return out


class _Scanner:
    def __init__(self, scan: LogScan, f: io.BufferedReader, hook: MessageHook | None) -> None:
        self.scan = scan
        self.f = f
        self.hook = hook
        self.loose: Unit | None = None

    def register_schema(self, schema: Schema) -> None:
        old = self.scan.schemas.get(schema.id)
        if old is None:
            self.scan.schemas[schema.id] = schema
        elif (old.name, old.encoding, old.data) != (schema.name, schema.encoding, schema.data):
            self.scan.problems.append(f"schema id {schema.id} defined twice with different "
                                      f"contents ({old.name!r}, {schema.name!r}); kept the first")

    def register_channel(self, channel: Channel) -> None:
        old = self.scan.channels.get(channel.id)
        if old is None:
            self.scan.channels[channel.id] = channel
        elif (old.topic, old.schema_id, old.message_encoding) != (
                channel.topic, channel.schema_id, channel.message_encoding):
            self.scan.problems.append(f"channel id {channel.id} defined twice with different "
                                      f"contents ({old.topic!r}, {channel.topic!r}); kept the first")

    def message(self, unit: Unit, msg: Message) -> None:
        channel = self.scan.channels.get(msg.channel_id)
        if channel is None:
            self.scan.orphans += 1
            return
        unit.messages += 1
        unit.channel_counts[msg.channel_id] = unit.channel_counts.get(msg.channel_id, 0) + 1
        st = self.scan.stats.setdefault(msg.channel_id, ChannelStats())
        if st.messages == 0:
            st.first_ns = st.last_ns = msg.log_time
            st.first_publish_ns = st.last_publish_ns = msg.publish_time
        st.messages += 1
        st.bytes += len(msg.data)
        st.first_ns = min(st.first_ns, msg.log_time)
        st.last_ns = max(st.last_ns, msg.log_time)
        st.first_publish_ns = min(st.first_publish_ns, msg.publish_time)
        st.last_publish_ns = max(st.last_publish_ns, msg.publish_time)
        if self.hook is not None:
            self.hook(channel, self.scan.schema_of(channel), msg)

    def chunk(self, offset: int, length: int) -> str:
        """Read one complete chunk record; returns '' or why it is invalid."""
        fixed = self.f.read(CHUNK_FIXED.size)
        if len(fixed) < CHUNK_FIXED.size or length < CHUNK_FIXED.size + 8:
            return "chunk record too short"
        start, end, usize, crc, clen = CHUNK_FIXED.unpack(fixed)
        if CHUNK_FIXED.size + clen + 8 > length:
            return "chunk compression name overruns the record"
        try:
            compression = self.f.read(clen).decode()
        except UnicodeDecodeError:
            return "chunk compression name is not text"
        (dlen,) = struct.unpack("<Q", self.f.read(8))
        data_offset = offset + 9 + CHUNK_FIXED.size + clen + 8
        if data_offset + dlen > offset + 9 + length:
            return "chunk data overruns the record"
        unit = Unit(index=len(self.scan.units), offset=offset, length=9 + length,
                    start_ns=start, end_ns=end, compression=compression,
                    data_offset=data_offset, compressed_size=dlen, uncompressed_size=usize,
                    crc=crc)
        self.scan.units.append(unit)
        opened = open_chunk(self.f.read(dlen), compression, usize, crc)
        if opened.problem:
            unit.status = opened.problem
            return ""
        records = opened.records
        for rec in records:
            if isinstance(rec, Schema):
                self.register_schema(rec)
            elif isinstance(rec, Channel):
                self.register_channel(rec)
        unit.status = "ok"
        times = [rec.log_time for rec in records if isinstance(rec, Message)]
        if times:   # the header's range is not covered by the CRC: trust the messages
            unit.start_ns, unit.end_ns = min(times), max(times)
        for rec in records:
            if isinstance(rec, Message):
                self.message(unit, rec)
        return ""

    def tail(self, offset: int, opcode: int, length: int) -> None:
        have = self.scan.size - offset
        tail = TruncatedTail(offset=offset, opcode=opname(opcode), have_bytes=have,
                             need_bytes=9 + length)
        if opcode == Opcode.CHUNK:
            fixed = self.f.read(16)
            if len(fixed) == 16:
                tail.start_ns, tail.end_ns = struct.unpack("<QQ", fixed)
        self.scan.tail = tail

    def run(self) -> None:
        scan, f = self.scan, self.f
        offset = len(MAGIC)
        while True:
            scan.stop_offset = offset
            if offset == scan.size:
                scan.stop_reason = ("file ends after a complete record, with no footer: "
                                    "the writer never finished")
                return
            head = f.read(9)
            if len(head) < 9:
                scan.tail = TruncatedTail(offset=offset, opcode="record header",
                                          have_bytes=len(head), need_bytes=9)
                scan.stop_reason = (f"truncated record header at offset {offset} "
                                    f"({len(head)} of 9 bytes)")
                return
            opcode, length = RECORD_HEAD.unpack(head)
            end = offset + 9 + length
            if opcode == 0:
                scan.invalid = True
                scan.stop_reason = f"invalid record (opcode 0x00) at offset {offset}"
                return
            if end > scan.size:
                self.tail(offset, opcode, length)
                scan.stop_reason = (f"truncated {opname(opcode)} record at offset {offset} "
                                    f"({scan.size - offset} of {9 + length} bytes present)")
                return
            if opcode != Opcode.MESSAGE:
                self.loose = None
            if opcode == Opcode.CHUNK:
                problem = self.chunk(offset, length)
            else:
                problem = self.record(offset, opcode, length)
            if problem:
                scan.invalid = True
                scan.stop_reason = f"invalid {opname(opcode)} record at offset {offset}: {problem}"
                return
            offset = end
            f.seek(offset)
            if opcode == Opcode.FOOTER:
                scan.stop_offset = offset
                scan.closing_magic = f.read(len(MAGIC)) == MAGIC
                if scan.closing_magic:
                    scan.stop_offset = offset + len(MAGIC)
                    scan.stop_reason = "complete: footer and closing magic"
                else:
                    scan.stop_reason = "footer read but the closing magic is missing"
                    scan.problems.append(scan.stop_reason)
                if scan.size > scan.stop_offset and scan.closing_magic:
                    scan.problems.append(f"{scan.size - scan.stop_offset} bytes after the "
                                         "closing magic ignored")
                return

    def record(self, offset: int, opcode: int, length: int) -> str:
        scan = self.scan
        if opcode in SKIPPED_OPCODES:
            return ""
        if opcode != Opcode.MESSAGE and opcode not in RECORD_READERS:
            scan.problems.append(f"unknown {opname(opcode)} record at offset {offset} skipped")
            return ""
        body = self.f.read(length)
        stream = ReadDataStream(io.BytesIO(body))
        try:
            if opcode == Opcode.MESSAGE:
                if length < 22:
                    return "message record too short"
                rec: Any = Message.read(stream, length)
            else:
                rec = RECORD_READERS[opcode](stream)
        except (EndOfFile, struct.error, UnicodeDecodeError) as exc:
            return f"malformed ({exc or type(exc).__name__})"
        if stream.count > length:
            return "record longer than its length"
        if isinstance(rec, Header):
            scan.header = rec
        elif isinstance(rec, Schema):
            self.register_schema(rec)
        elif isinstance(rec, Channel):
            self.register_channel(rec)
        elif isinstance(rec, Metadata):
            if not scan.data_end:
                scan.metadata.append(rec)
        elif isinstance(rec, Attachment):
            scan.attachments.append(rec)
        elif isinstance(rec, DataEnd):
            scan.data_end = True
        elif isinstance(rec, Statistics):
            scan.statistics = rec
        elif isinstance(rec, ChunkIndex):
            scan.chunk_indexes += 1
        elif isinstance(rec, Footer):
            scan.footer = rec
        elif isinstance(rec, Message):
            if self.loose is None:
                self.loose = Unit(index=len(scan.units), offset=offset, length=0,
                                  start_ns=rec.log_time, end_ns=rec.log_time, status="ok",
                                  loose=[])
                scan.units.append(self.loose)
            u = self.loose
            assert u.loose is not None
            u.loose.append(rec)
            u.length = offset + 9 + length - u.offset
            u.start_ns, u.end_ns = min(u.start_ns, rec.log_time), max(u.end_ns, rec.log_time)
            self.message(u, rec)
        return ""


def scan_file(path: str | Path, on_message: MessageHook | None = None) -> LogScan:
    """Read one MCAP file record by record from the start, tolerating a truncated tail.

    Every chunk is decompressed and its CRC compared; ``on_message(channel, schema,
    message)`` sees every message of every good chunk in file order (a bad chunk yields
    none). The footer and summary are read when present, never needed. Raises LogError
    when the file is missing, unreadable or not MCAP at all.
    """
    path = Path(path)
    try:
        f = path.open("rb")
    except FileNotFoundError:
        raise LogError(f"{path}: no such file") from None
    except OSError as exc:
        raise LogError(f"{path}: cannot read ({exc.strerror})") from None
    with f:
        size = os.fstat(f.fileno()).st_size
        magic = f.read(len(MAGIC))
        if size == 0:
            raise LogError(f"{path}: empty file (the recorder wrote nothing)")
        if magic != MAGIC:
            if MAGIC.startswith(magic):
                raise LogError(f"{path}: only {size} bytes, cut inside the MCAP magic")
            raise LogError(f"{path}: not an MCAP file (no MCAP magic at the start)")
        scan = LogScan(path=path, size=size)
        _Scanner(scan, f, on_message).run()  # type: ignore[arg-type]
    if scan.statistics is not None and not scan.bad_units and not scan.orphans:
        if scan.statistics.message_count != scan.message_count:
            scan.problems.append(f"summary statistics count {scan.statistics.message_count} "
                                 f"messages, the data section holds {scan.message_count}")
    if scan.has_summary and scan.chunk_indexes != len(scan.chunks):
        scan.problems.append(f"summary indexes {scan.chunk_indexes} chunks, the data section "
                             f"holds {len(scan.chunks)}")
    return scan
