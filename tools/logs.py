"""MCAP logs record by record: `swingstrike log info` / `log recover`, and decoding from the file's own schemas.

A run's log is one or more segment files in the run directory: ``<run-id>.mcap``, then
``<run-id>.1.mcap``, ``<run-id>.2.mcap``, ... when the recorder was restarted during the run
(a restarted recorder never overwrites what its predecessor wrote; procs/recorder.py).
:func:`segment_path` names them, :func:`find_segments` finds them, and :func:`scan_log` reads
them all as one log; every tool that reads a run's log goes through these.
"""

from __future__ import annotations

import dataclasses
import glob
import heapq
import io
import json
import os
import re
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError
from google.protobuf.message import Message as ProtoMessage
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import (Attachment, Channel, ChunkIndex, DataEnd, Footer, Header, Message,
                          Metadata, Schema, Statistics)
from mcap.writer import CompressionType, Writer

if TYPE_CHECKING:   # rich is imported where it prints: the recorder imports this module
    from rich.console import Console

MAGIC = b"\x89MCAP0\r\n"
FRAME_SCHEMA = "swingstrike.Frame"
_HEAD = struct.Struct("<BQ")
_CHUNK_FIXED = struct.Struct("<QQQII")   # start, end, uncompressed size, crc, compression length

MessageHook = Callable[[Channel, "Schema | None", Message], None]


class LogError(ValueError):
    """A log that cannot be used as asked; the message is one line naming the file and why."""


class SchemaError(ValueError):
    """A schema stored in a log that does not yield a message class."""


def consoles() -> tuple[Console, Console]:
    """stdout and stderr consoles for the log commands (160 columns when not a terminal)."""
    from rich.console import Console  # noqa: PLC0415

    out = Console()
    err = Console(stderr=True)
    return (out if out.is_terminal else Console(width=160),
            err if err.is_terminal else Console(stderr=True, width=160))


def report_error(err: Console, exc: Exception) -> int:
    """Print a user-facing error as one line; the exit status for it (2)."""
    err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
    return 2


# -- the segment files of a run's log ------------------------------------------------------------

LOG_SUFFIX = ".mcap"
RECOVERED_SUFFIX = ".recovered.mcap"   # what `log recover` writes beside a log
# <run-id>.<index>.mcap, index 1, 2, ...: a segment after the first
_LATER_SEGMENT = re.compile(r"(?P<run>.+)\.(?P<index>[1-9][0-9]*)\.mcap")


def segment_path(run_dir: str | Path, run_id: str, index: int) -> Path:
    """Where segment ``index`` of run ``run_id``'s log goes in ``run_dir``.

    Segment 0 is ``<run-id>.mcap``; segment N >= 1 (a restarted recorder's) is
    ``<run-id>.N.mcap``. Raises ValueError for an empty run id, one with a path separator,
    or a negative index.
    """
    if not run_id or "/" in run_id or run_id in (".", ".."):
        raise ValueError(f"run id must be a plain file name stem, got {run_id!r}")
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise ValueError(f"segment index must be an integer >= 0, got {index!r}")
    name = f"{run_id}{LOG_SUFFIX}" if index == 0 else f"{run_id}.{index}{LOG_SUFFIX}"
    return Path(run_dir) / name


def _later_segment_of(path: Path) -> tuple[str, int] | None:
    """(run id, index) when ``path`` is segment N >= 1 of a run whose first segment exists."""
    m = _LATER_SEGMENT.fullmatch(path.name)
    if m is None or not (path.parent / f"{m['run']}{LOG_SUFFIX}").is_file():
        return None
    return m["run"], int(m["index"])


def find_segments(path: str | Path) -> list[Path]:
    """The files of the log at ``path``, in recording order (segment index).

    - ``<run-id>.mcap``: it and every ``<run-id>.N.mcap`` beside it (N = 1, 2, ...).
    - a directory: the log of the one run in it (its ``<run-id>.mcap`` and segments); a
      LogError when it holds no log or the logs of several runs.
    - ``<run-id>.N.mcap`` whose ``<run-id>.mcap`` exists: that segment alone (asked for by name).
    - any other path: just that file (whether it exists is the reader's to say).
    """
    path = Path(path)
    if path.is_dir():
        firsts = sorted(p for p in path.glob(f"*{LOG_SUFFIX}")
                        if p.is_file() and not p.name.endswith(RECOVERED_SUFFIX)
                        and _later_segment_of(p) is None)
        if not firsts:
            raise LogError(f"{path}: no MCAP log (<run-id>{LOG_SUFFIX}) in this directory")
        if len(firsts) > 1:
            names = ", ".join(p.name for p in firsts[:5]) + (", ..." if len(firsts) > 5 else "")
            raise LogError(f"{path} holds the logs of {len(firsts)} runs ({names}); "
                           "give one of them")
        path = firsts[0]
    if path.suffix != LOG_SUFFIX or _later_segment_of(path) is not None:
        return [path]
    run_id = path.name[: -len(LOG_SUFFIX)]
    later: dict[int, Path] = {}
    for p in path.parent.glob(f"{glob.escape(run_id)}.*{LOG_SUFFIX}"):
        m = _LATER_SEGMENT.fullmatch(p.name)
        if m is not None and m["run"] == run_id and p.is_file():
            later[int(m["index"])] = p
    return [path, *(later[i] for i in sorted(later))]


def resolve_log(path: str | Path) -> Path:
    """The first file of the log at ``path`` (a directory: its run's ``<run-id>.mcap``)."""
    return find_segments(path)[0]


# -- decoding from the schemas inside the file ---------------------------------------------------

def message_class_from_fds(fds_bytes: bytes, name: str) -> type[ProtoMessage]:
    """A protobuf class for ``name`` built only from a serialized FileDescriptorSet.

    Each call builds its own descriptor pool, so two schemas holding different versions
    of the same .proto file never clash.
    """
    try:
        fds = descriptor_pb2.FileDescriptorSet.FromString(fds_bytes)
    except DecodeError as exc:
        raise SchemaError(f"schema {name!r}: not a FileDescriptorSet ({exc})") from None
    pool = descriptor_pool.DescriptorPool()
    pending = {fd.name: fd for fd in fds.file}
    added: set[str] = set()

    def add(fd: descriptor_pb2.FileDescriptorProto, stack: tuple[str, ...]) -> None:
        if fd.name in added:
            return
        if fd.name in stack:
            raise SchemaError(f"schema {name!r}: import cycle through {fd.name}")
        for dep in fd.dependency:
            if dep in pending:
                add(pending[dep], (*stack, fd.name))
            elif dep not in added:
                raise SchemaError(f"schema {name!r}: {fd.name} imports {dep}, "
                                  "which the stored descriptor set lacks")
        try:
            pool.Add(fd)
        except (TypeError, ValueError) as exc:
            raise SchemaError(f"schema {name!r}: invalid file {fd.name}: {exc}") from None
        added.add(fd.name)

    for fd in fds.file:
        add(fd, ())
    try:
        desc = pool.FindMessageTypeByName(name)
    except KeyError:
        raise SchemaError(f"schema {name!r}: no such message in its descriptor set") from None
    return message_factory.GetMessageClass(desc)


class SchemaDecoder:
    """Decodes protobuf messages with classes built from the log's own schemas (no swingstrike.msgs)."""

    def __init__(self) -> None:
        self._classes: dict[tuple[int, bytes], type[ProtoMessage] | SchemaError] = {}

    def message_class(self, schema: Schema) -> type[ProtoMessage]:
        """The class for one MCAP schema record; raises SchemaError."""
        if schema.encoding != "protobuf":
            raise SchemaError(f"schema {schema.name!r}: encoding {schema.encoding!r} "
                              "is not protobuf")
        key = (schema.id, schema.data)
        cls = self._classes.get(key)
        if cls is None:
            try:
                cls = message_class_from_fds(schema.data, schema.name)
            except SchemaError as exc:
                cls = exc
            self._classes[key] = cls
        if isinstance(cls, SchemaError):
            raise cls
        return cls

    def decode(self, schema: Schema, data: bytes) -> ProtoMessage:
        """Parse one message; raises SchemaError or google.protobuf DecodeError."""
        msg = self.message_class(schema)()
        msg.ParseFromString(data)
        return msg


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
        records, problem = _open_chunk(unit, data)
        if problem:
            raise LogError(f"{path}: chunk at offset {unit.offset} changed since it "
                           f"was checked: {problem}")
        messages = [r for r in records if isinstance(r, Message)]
        return messages if unit.channel_map is None else _remap(messages, unit.channel_map)


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "zstd":
        import zstandard  # noqa: PLC0415 - only for zstd chunks

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # noqa: PLC0415 - only for lz4 chunks

        return lz4.frame.decompress(data)
    if compression == "":
        return data
    raise ValueError(f"unsupported compression {compression!r}")


def _parse_records(raw: bytes) -> list[Any]:
    """Schemas, channels and messages of a decompressed chunk; raises on malformed records."""
    stream = ReadDataStream(io.BytesIO(raw))
    out: list[Any] = []
    end = len(raw)
    while stream.count < end:
        if end - stream.count < 9:
            raise ValueError("record header cut short")
        opcode = stream.read1()
        length = stream.read8()
        body_end = stream.count + length
        if body_end > end:
            raise ValueError(f"record of {length} bytes overruns the chunk")
        if opcode == Opcode.SCHEMA:
            out.append(Schema.read(stream))
        elif opcode == Opcode.CHANNEL:
            out.append(Channel.read(stream))
        elif opcode == Opcode.MESSAGE:
            if length < 22:
                raise ValueError("message record too short")
            out.append(Message.read(stream, length))
        if stream.count > body_end:
            raise ValueError(f"opcode 0x{opcode:02x} record longer than its length")
        if stream.count < body_end:
            stream.read(body_end - stream.count)
    return out


def _open_chunk(unit: Unit, data: bytes) -> tuple[list[Any], str]:
    """Decompress, CRC-check and parse a chunk: (records, '') or ([], what is wrong)."""
    try:
        raw = _decompress(unit.compression, data, unit.uncompressed_size)
    except ValueError as exc:
        if "unsupported" in str(exc):
            return [], str(exc)
        return [], f"corrupt: cannot decompress ({exc})"
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise their own error types
        return [], f"corrupt: cannot decompress ({type(exc).__name__}: {exc})"
    if len(raw) != unit.uncompressed_size:
        return [], (f"corrupt: {len(raw)} bytes after decompression, header says "
                    f"{unit.uncompressed_size}")
    if unit.crc and zlib.crc32(raw) != unit.crc:
        return [], "crc mismatch"
    try:
        return _parse_records(raw), ""
    except (EndOfFile, ValueError, struct.error, UnicodeDecodeError) as exc:
        return [], f"corrupt: malformed records inside ({exc or type(exc).__name__})"


def _opname(opcode: int) -> str:
    try:
        return Opcode(opcode).name
    except ValueError:
        return f"opcode 0x{opcode:02x}"


_READERS: dict[int, Callable[[ReadDataStream], Any]] = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read, Opcode.METADATA: Metadata.read,
    Opcode.ATTACHMENT: Attachment.read, Opcode.DATA_END: DataEnd.read,
    Opcode.STATISTICS: Statistics.read, Opcode.CHUNK_INDEX: ChunkIndex.read,
}
_SKIPPED = {Opcode.MESSAGE_INDEX, Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX,
            Opcode.SUMMARY_OFFSET}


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
        fixed = self.f.read(_CHUNK_FIXED.size)
        if len(fixed) < _CHUNK_FIXED.size or length < _CHUNK_FIXED.size + 8:
            return "chunk record too short"
        start, end, usize, crc, clen = _CHUNK_FIXED.unpack(fixed)
        if _CHUNK_FIXED.size + clen + 8 > length:
            return "chunk compression name overruns the record"
        try:
            compression = self.f.read(clen).decode()
        except UnicodeDecodeError:
            return "chunk compression name is not text"
        (dlen,) = struct.unpack("<Q", self.f.read(8))
        data_offset = offset + 9 + _CHUNK_FIXED.size + clen + 8
        if data_offset + dlen > offset + 9 + length:
            return "chunk data overruns the record"
        unit = Unit(index=len(self.scan.units), offset=offset, length=9 + length,
                    start_ns=start, end_ns=end, compression=compression,
                    data_offset=data_offset, compressed_size=dlen, uncompressed_size=usize,
                    crc=crc)
        self.scan.units.append(unit)
        records, problem = _open_chunk(unit, self.f.read(dlen))
        if problem:
            unit.status = problem
            return ""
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
        tail = TruncatedTail(offset=offset, opcode=_opname(opcode), have_bytes=have,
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
            opcode, length = _HEAD.unpack(head)
            end = offset + 9 + length
            if opcode == 0:
                scan.invalid = True
                scan.stop_reason = f"invalid record (opcode 0x00) at offset {offset}"
                return
            if end > scan.size:
                self.tail(offset, opcode, length)
                scan.stop_reason = (f"truncated {_opname(opcode)} record at offset {offset} "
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
                scan.stop_reason = f"invalid {_opname(opcode)} record at offset {offset}: {problem}"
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
        if opcode in _SKIPPED:
            return ""
        if opcode != Opcode.MESSAGE and opcode not in _READERS:
            scan.problems.append(f"unknown {_opname(opcode)} record at offset {offset} skipped")
            return ""
        body = self.f.read(length)
        stream = ReadDataStream(io.BytesIO(body))
        try:
            if opcode == Opcode.MESSAGE:
                if length < 22:
                    return "message record too short"
                rec: Any = Message.read(stream, length)
            else:
                rec = _READERS[opcode](stream)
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


def scan_log(path: str | Path, on_message: MessageHook | None = None) -> LogScan:
    """Read the whole log at ``path``: every segment file :func:`find_segments` names, as one.

    A log of one file is :func:`scan_file`'s scan of it. A log of several is one LogScan
    whose channels and schemas are the union of the files' (a channel that is the same
    topic, encoding and schema in two files is one channel of the log) and whose units are
    every file's; ``segments`` holds each file's own scan, and :func:`iter_ordered` gives
    the messages of all of them in log-time order. Each file is read up to its damage like
    a single file (a SIGKILLed recorder's cut tail included); a segment file that is not
    MCAP at all (empty: killed before it wrote its header) is listed in ``unreadable`` and
    skipped. ``on_message`` sees every message with the log's channel, file by file.
    Raises LogError when no file of the log can be read.
    """
    paths = find_segments(path)
    if len(paths) == 1:
        return scan_file(paths[0], on_message)
    return _SegmentMerger(on_message).scan(paths)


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


def _remap(messages: list[Message], channel_map: dict[int, int]) -> list[Message]:
    """Messages with the log's channel ids; those of channels never defined are dropped."""
    out = []
    for m in messages:
        cid = channel_map.get(m.channel_id)
        if cid is None:
            continue
        out.append(m if cid == m.channel_id else dataclasses.replace(m, channel_id=cid))
    return out


class _SegmentIds:
    """Maps one segment file's schema and channel ids to the log's (see :class:`_SegmentMerger`).

    The first file keeps its own ids, so a log of one file and the first segment of a log of
    several read alike. A later file's schema or channel that is the same as one already in
    the log (same content; same topic, encoding and schema) takes that one's id; otherwise
    its own id plus an offset above every id the log has so far.
    """

    def __init__(self, log: LogScan, keys: _LogKeys, first: bool) -> None:
        self.log = log
        self.keys = keys
        self.first = first
        referenced = max((c.schema_id for c in log.channels.values()), default=0)
        self.schema_offset = 0 if first else max(max(log.schemas, default=0), referenced)
        self.channel_offset = 0 if first else max(log.channels, default=0)
        self.channels: dict[int, int] = {}       # file channel id -> log channel id

    def schema_id(self, schema: Schema | None, file_schema_id: int) -> int:
        if self.first:
            if schema is not None:
                self.log.schemas.setdefault(file_schema_id, schema)
                self.keys.schemas.setdefault((schema.name, schema.encoding, schema.data),
                                             file_schema_id)
            return file_schema_id
        if schema is None:    # no schema, or one defined in a lost chunk
            return 0
        key = (schema.name, schema.encoding, schema.data)
        sid = self.keys.schemas.get(key)
        if sid is None:
            sid = self.schema_offset + schema.id
            self.keys.schemas[key] = sid
            self.log.schemas[sid] = dataclasses.replace(schema, id=sid)
        return sid

    def channel(self, channel: Channel, schema: Schema | None) -> Channel:
        """The log's channel for one of the file's channels."""
        cid = self.channels.get(channel.id)
        if cid is not None:
            return self.log.channels[cid]
        sid = self.schema_id(schema, channel.schema_id)
        key = (channel.topic, channel.message_encoding, sid)
        if self.first:
            cid = channel.id
            self.log.channels[cid] = channel
            self.keys.channels.setdefault(key, cid)
        else:
            cid = self.keys.channels.get(key)
            if cid is None:
                cid = self.channel_offset + channel.id
                self.keys.channels[key] = cid
                self.log.channels[cid] = dataclasses.replace(channel, id=cid, schema_id=sid)
        self.channels[channel.id] = cid
        return self.log.channels[cid]


@dataclass
class _LogKeys:
    """Content keys of the log's schemas and channels so far, to their ids."""

    schemas: dict[tuple[str, str, bytes], int] = field(default_factory=dict)
    channels: dict[tuple[str, str, int], int] = field(default_factory=dict)


class _SegmentMerger:
    """Scans the segment files of one log in order into one LogScan (see :func:`scan_log`)."""

    def __init__(self, hook: MessageHook | None) -> None:
        self.hook = hook
        self.keys = _LogKeys()

    def scan(self, paths: list[Path]) -> LogScan:
        log: LogScan | None = None
        unreadable: list[str] = []
        first_error: LogError | None = None
        scans: list[LogScan] = []
        for path in paths:
            if log is None:
                log = LogScan(path=path, size=0)
            ids = _SegmentIds(log, self.keys, first=not scans)
            try:
                scan = scan_file(path, self._hook(ids, log))
            except LogError as exc:
                unreadable.append(str(exc))
                first_error = first_error or exc
                continue
            if not scans:
                log.path, log.header = scan.path, scan.header
            scans.append(scan)
            self._add(log, scan, ids)
        if not scans:
            assert first_error is not None
            raise first_error
        assert log is not None
        log.segments, log.unreadable = scans, unreadable
        log.size = sum(s.size for s in scans)
        log.stop_offset = log.size - sum(s.lost_bytes for s in scans)
        last = scans[-1]
        log.footer, log.closing_magic = last.footer, all(s.closing_magic for s in scans)
        log.data_end = all(s.data_end for s in scans)
        unfinished = [f"{s.path.name}: {s.stop_reason}" for s in scans if not s.finalised]
        log.stop_reason = ("; ".join(unfinished) if unfinished
                           else f"{len(scans)} segments, each complete")
        log.problems += [f"segment not read: {u}" for u in unreadable]
        return log

    def _hook(self, ids: _SegmentIds, log: LogScan) -> MessageHook | None:
        user = self.hook
        if user is None:
            return None

        def on_message(channel: Channel, schema: Schema | None, msg: Message) -> None:
            ch = ids.channel(channel, schema)
            if ch.id != msg.channel_id:
                msg = dataclasses.replace(msg, channel_id=ch.id)
            user(ch, log.schema_of(ch), msg)

        return on_message

    @staticmethod
    def _add(log: LogScan, scan: LogScan, ids: _SegmentIds) -> None:
        for sid, schema in sorted(scan.schemas.items()):
            ids.schema_id(schema, sid)
        for _, channel in sorted(scan.channels.items()):
            ids.channel(channel, scan.schema_of(channel))
        cmap = None if ids.first else dict(ids.channels)
        for u in scan.units:
            counts = u.channel_counts if cmap is None else {
                cmap[c]: n for c, n in u.channel_counts.items() if c in cmap}
            loose = (u.loose if cmap is None or u.loose is None else _remap(u.loose, cmap))
            log.units.append(dataclasses.replace(u, index=len(log.units), path=scan.path,
                                                 channel_map=cmap, channel_counts=counts,
                                                 loose=loose))
        for cid, st in scan.stats.items():
            mine = log.stats.get(ids.channels.get(cid, cid))
            if mine is None:
                log.stats[ids.channels.get(cid, cid)] = dataclasses.replace(st)
            elif st.messages:
                if mine.messages == 0:
                    mine.first_ns, mine.last_ns = st.first_ns, st.last_ns
                    mine.first_publish_ns, mine.last_publish_ns = (st.first_publish_ns,
                                                                   st.last_publish_ns)
                mine.messages += st.messages
                mine.bytes += st.bytes
                mine.first_ns, mine.last_ns = min(mine.first_ns, st.first_ns), max(mine.last_ns, st.last_ns)
                mine.first_publish_ns = min(mine.first_publish_ns, st.first_publish_ns)
                mine.last_publish_ns = max(mine.last_publish_ns, st.last_publish_ns)
        log.metadata += scan.metadata
        log.attachments += scan.attachments
        log.chunk_indexes += scan.chunk_indexes
        log.orphans += scan.orphans
        log.invalid = log.invalid or scan.invalid
        log.problems += [f"{scan.path.name}: {p}" for p in scan.problems]


def iter_ordered(scan: LogScan, channel_ids: Iterable[int] | None = None,
                 start_ns: int | None = None, end_ns: int | None = None
                 ) -> Iterator[tuple[Channel, Message]]:
    """Messages of the good units in log-time order (file order among equal times).

    Only ``channel_ids`` (all when None) with ``start_ns <= log_time < end_ns``. Units
    are opened lazily, in order of their start time, so memory holds only the chunks
    whose time ranges overlap.
    """
    wanted = None if channel_ids is None else set(channel_ids)
    units = [u for u in scan.good_units
             if (wanted is None or wanted & u.channel_counts.keys())
             and (start_ns is None or u.end_ns >= start_ns)
             and (end_ns is None or u.start_ns < end_ns)]
    units.sort(key=lambda u: (u.start_ns, u.index))
    heap: list[tuple[int, int, int, Message]] = []
    i = 0
    while i < len(units) or heap:
        if i < len(units) and (not heap or units[i].start_ns <= heap[0][0]):
            unit = units[i]
            for pos, msg in enumerate(scan.load(unit)):
                if ((wanted is None or msg.channel_id in wanted)
                        and msg.channel_id in scan.channels
                        and (start_ns is None or msg.log_time >= start_ns)
                        and (end_ns is None or msg.log_time < end_ns)):
                    heapq.heappush(heap, (msg.log_time, unit.index, pos, msg))
            i += 1
            continue
        _, _, _, msg = heapq.heappop(heap)
        yield scan.channels[msg.channel_id], msg


def iter_decoded(path: str | Path) -> Iterator[tuple[str, str, int, ProtoMessage]]:
    """(topic, schema name, log time, message) for every message, decoded from the file's schemas."""
    scan = scan_log(path)
    decoder = SchemaDecoder()
    for channel, msg in iter_ordered(scan):
        schema = scan.schema_of(channel)
        if schema is None:
            raise SchemaError(f"{channel.topic}: channel without a schema")
        yield channel.topic, schema.name, msg.log_time, decoder.decode(schema, msg.data)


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
    empty ``data`` and the same log_time and publish_time (procs/recorder.py). Feed this the
    image messages (``add_image``) and it rebuilds each header-only frame (``restore``) as the
    grabber published it, byte for byte. Frames that carry their pixels pass unchanged.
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


# -- log info -----------------------------------------------------------------------------------

@dataclass
class FrameStats:
    """Sequence numbers and grabber drop counters of one camera topic."""

    frames: int = 0
    first_seq: int | None = None
    last_seq: int | None = None
    missing: int = 0               # seq gaps: frames the grabber sent that the log lacks
    resets: int = 0                # seq went backwards: the grabber restarted
    grabber_dropped: int = 0       # header.dropped increase: fields the grabber itself lost
    width: int = 0
    height: int = 0
    _segment_first_dropped: int = 0
    _segment_last_dropped: int = 0
    _closed_dropped: int = 0

    def add(self, seq: int, dropped: int, width: int, height: int) -> None:
        if self.last_seq is None:
            self.first_seq = seq
            self._segment_first_dropped = dropped
        elif seq <= self.last_seq:
            self.resets += 1
            self._closed_dropped += self._segment_last_dropped - self._segment_first_dropped
            self._segment_first_dropped = 0     # a restarted grabber counts from zero
        elif seq > self.last_seq + 1:
            self.missing += seq - self.last_seq - 1
        self.last_seq = seq
        self._segment_last_dropped = dropped
        self.frames += 1
        self.width, self.height = width, height
        self.grabber_dropped = (self._closed_dropped + self._segment_last_dropped
                                - self._segment_first_dropped)


class InfoCollector:
    """A scan hook that decodes every message from the file's schemas and follows frame headers."""

    def __init__(self) -> None:
        self.decoder = SchemaDecoder()
        self.undecodable: dict[int, int] = {}
        self.reasons: dict[int, str] = {}
        self.frames: dict[str, FrameStats] = {}

    def __call__(self, channel: Channel, schema: Schema | None, msg: Message) -> None:
        if schema is None or channel.message_encoding != "protobuf":
            self._fail(channel, f"message encoding {channel.message_encoding!r}"
                       + ("" if schema else ", no schema"))
            return
        try:
            decoded = self.decoder.decode(schema, msg.data)
        except (SchemaError, DecodeError) as exc:
            self._fail(channel, str(exc) or type(exc).__name__)
            return
        if schema.name == FRAME_SCHEMA:
            h = decoded.header  # type: ignore[attr-defined]
            self.frames.setdefault(channel.topic, FrameStats()).add(
                int(h.seq), int(h.dropped), int(h.width), int(h.height))

    def _fail(self, channel: Channel, reason: str) -> None:
        self.undecodable[channel.id] = self.undecodable.get(channel.id, 0) + 1
        self.reasons.setdefault(channel.id, reason)


def _unit_json(u: Unit) -> dict[str, Any]:
    out = {"offset": u.offset, "status": u.status, "start_ns": u.start_ns, "end_ns": u.end_ns,
           "compressed_bytes": u.compressed_size}
    if u.path is not None:
        out["file"] = str(u.path)
    return out


def _stopped_json(scan: LogScan) -> dict[str, Any]:
    """Where reading one file stopped, and the record it was cut in."""
    tail = scan.tail
    return {"offset": scan.stop_offset, "reason": scan.stop_reason,
            "lost_bytes": scan.lost_bytes, "invalid": scan.invalid,
            "truncated_tail": None if tail is None else {
                "offset": tail.offset, "record": tail.opcode,
                "have_bytes": tail.have_bytes, "need_bytes": tail.need_bytes,
                "start_ns": tail.start_ns, "end_ns": tail.end_ns}}


def _chunks_json(units: list[Unit]) -> dict[str, Any]:
    chunks = [u for u in units if u.loose is None]
    return {"total": len(chunks),
            "ok": sum(u.ok for u in chunks),
            "crc_checked": sum(u.ok and u.crc != 0 for u in chunks),
            "without_crc": sum(u.ok and u.crc == 0 for u in chunks),
            "bad": [_unit_json(u) for u in chunks if not u.ok],
            "compression": sorted({u.compression or "none" for u in chunks})}


def _metadata_json(scan: LogScan) -> dict[str, dict[str, str]]:
    return {m.name: dict(m.metadata) for m in scan.metadata}


def _segments_json(scan: LogScan) -> list[dict[str, Any]]:
    """One entry per file of the log, in order, with the log time missing before each."""
    out = []
    previous_end: int | None = None
    for position, f in enumerate(scan.files):
        meta = _metadata_json(f).get("swingstrike", {})
        start = f.start_ns if f.message_count else None
        end = f.end_ns if f.message_count else None
        out.append({
            "path": str(f.path), "position": position, "segment": meta.get("segment"),
            "size_bytes": f.size, "finalised": f.finalised, "summary": f.has_summary,
            "damaged": f.damaged, "stopped": _stopped_json(f), "chunks": _chunks_json(f.units),
            "messages": f.message_count, "start_ns": start, "end_ns": end,
            "gap_before_s": (None if previous_end is None or start is None
                             else (start - previous_end) * 1e-9),
            "metadata": _metadata_json(f)})
        if end is not None:
            previous_end = end
    return out


def log_info(path: str | Path) -> dict[str, Any]:
    """Everything `swingstrike log info` reports, as plain JSON-able data.

    A log of several segment files is reported as one (counts, topics, frames over all of
    them) with each file's own state under ``segments``; the top-level ``metadata`` is the
    first file's and ``stopped`` the last file's (where the log ends).
    """
    collector = InfoCollector()
    scan = scan_log(path, collector)
    topics = []
    for cid, ch in sorted(scan.channels.items(), key=lambda kv: (kv[1].topic, kv[0])):
        st = scan.stats.get(cid, ChannelStats())
        schema = scan.schema_of(ch)
        span = (st.last_ns - st.first_ns) * 1e-9
        topics.append({
            "topic": ch.topic, "channel_id": cid,
            "schema": schema.name if schema else "", "message_encoding": ch.message_encoding,
            "messages": st.messages, "bytes": st.bytes,
            "rate_hz": round((st.messages - 1) / span, 3) if st.messages > 1 and span > 0 else None,
            "first_ns": st.first_ns if st.messages else None,
            "last_ns": st.last_ns if st.messages else None,
            "undecodable": collector.undecodable.get(cid, 0),
            "undecodable_reason": collector.reasons.get(cid),
        })
    files = scan.files
    statistics = [f.statistics for f in files]
    return {
        "path": str(scan.path), "size_bytes": scan.size,
        "profile": scan.header.profile if scan.header else None,
        "library": scan.header.library if scan.header else None,
        "metadata": _metadata_json(files[0]),
        "segment_count": len(files),
        "segments": _segments_json(scan),
        "unreadable_segments": list(scan.unreadable),
        "finalised": scan.finalised, "summary": scan.has_summary, "damaged": scan.damaged,
        "stopped": _stopped_json(files[-1]),
        "chunks": _chunks_json(scan.units),
        "messages_outside_chunks": sum(u.messages for u in scan.units if u.loose is not None),
        "messages": scan.message_count,
        "orphan_messages": scan.orphans,
        "start_ns": scan.start_ns if scan.message_count else None,
        "end_ns": scan.end_ns if scan.message_count else None,
        "duration_s": (scan.end_ns - scan.start_ns) * 1e-9 if scan.message_count else 0.0,
        "summary_statistics": None if any(st is None for st in statistics) else {
            "messages": sum(st.message_count for st in statistics),   # type: ignore[union-attr]
            "chunks": sum(st.chunk_count for st in statistics)},       # type: ignore[union-attr]
        "schemas": [{"id": s.id, "name": s.name, "encoding": s.encoding, "bytes": len(s.data)}
                    for s in sorted(scan.schemas.values(), key=lambda s: s.id)],
        "topics": topics,
        "frames": {t: {"frames": fs.frames, "first_seq": fs.first_seq, "last_seq": fs.last_seq,
                       "missing": fs.missing, "seq_resets": fs.resets,
                       "grabber_dropped": fs.grabber_dropped, "width": fs.width,
                       "height": fs.height}
                   for t, fs in sorted(collector.frames.items())},
        "problems": list(scan.problems),
    }


def _t(ns: int | None) -> str:
    return "-" if ns is None else f"{ns * 1e-9:.3f}"


def _size(n: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000  # type: ignore[assignment]
    return f"{n} B"


def _state(finalised: bool, summary: bool) -> str:
    return ("[green]finalised[/], summary present" if finalised and summary
            else "[green]finalised[/], [yellow]no summary[/]" if finalised
            else "[bold red]not finalised[/] (no footer: recorder killed or still writing)")


def _print_file(f: dict[str, Any], console: Console, indent: str) -> None:
    """Chunks and where reading stopped, for one file of a log (``f``: log_info or a segment)."""
    ch = f["chunks"]
    crc = (f"{ch['crc_checked']} CRC ok" + (f", {ch['without_crc']} without CRC"
                                            if ch["without_crc"] else ""))
    line = (f"{indent}chunks: {ch['total']} complete ({', '.join(ch['compression']) or '-'}), "
            f"{ch['ok']} readable, {crc}")
    console.print(line if not ch["bad"] else line + f", [bold red]{len(ch['bad'])} bad[/]")
    for bad in ch["bad"]:
        console.print(f"{indent}  [red]chunk at offset {bad['offset']}: {bad['status']}[/] "
                      f"(log time {_t(bad['start_ns'])}..{_t(bad['end_ns'])} s lost)")
    stop = f["stopped"]
    style = "green" if f["finalised"] else "bold red" if stop["invalid"] else "yellow"
    console.print(f"{indent}read up to byte {stop['offset']} of {f['size_bytes']}: "
                  f"[{style}]{stop['reason']}[/]")
    tail = stop["truncated_tail"]
    if tail and tail["start_ns"] is not None:
        console.print(f"{indent}  the cut chunk covered log time {_t(tail['start_ns'])}.."
                      f"{_t(tail['end_ns'])} s")


def print_info(info: dict[str, Any], console: Console) -> None:
    """The rich rendering of :func:`log_info`."""
    from rich.table import Table  # noqa: PLC0415

    segments = info["segments"]
    several = len(segments) > 1
    console.print(f"[bold]{info['path']}[/]  {_size(info['size_bytes'])}  "
                  + (f"{len(segments)} segments, " if several else "")
                  + _state(info["finalised"], info["summary"]))
    if info["library"]:
        console.print(f"  written by {info['library']}"
                      + (f", profile {info['profile']!r}" if info["profile"] else ""))
    names = ", ".join(Path(sg["path"]).name for sg in segments)
    console.print(f"  segments: {len(segments)} read ({names})"
                  + (f", [bold red]{len(info['unreadable_segments'])} unreadable[/]"
                     if info["unreadable_segments"] else ""))
    for why in info["unreadable_segments"]:
        console.print(f"    [red]not read: {why}[/]")
    if not several:
        for name, meta in info["metadata"].items():
            console.print(f"  metadata {name}: " + ", ".join(f"{k}={v}" for k, v in meta.items()))
        _print_file(info, console, "  ")
    for sg in segments if several else ():
        gap = sg["gap_before_s"]
        console.print(f"  segment {sg['position']}: [bold]{Path(sg['path']).name}[/]  "
                      f"{_size(sg['size_bytes'])}  {_state(sg['finalised'], sg['summary'])}"
                      + (f"  [yellow](log time {gap:.3f} s after the previous segment's "
                         "last message)[/]" if gap is not None else ""))
        for name, meta in sg["metadata"].items():
            console.print(f"    metadata {name}: " + ", ".join(f"{k}={v}" for k, v in meta.items()))
        _print_file(sg, console, "    ")
        console.print(f"    messages: {sg['messages']}  log time {_t(sg['start_ns'])} .. "
                      f"{_t(sg['end_ns'])} s")
    console.print(f"  messages: {info['messages']}  duration {info['duration_s']:.3f} s  "
                  f"log time {_t(info['start_ns'])} .. {_t(info['end_ns'])} s (monotonic)")
    if info["summary_statistics"] is not None:
        s = info["summary_statistics"]
        console.print(f"  summary statistics: {s['messages']} messages in {s['chunks']} chunks")
    if info["orphan_messages"]:
        console.print(f"  [red]{info['orphan_messages']} messages on channels never defined "
                      "(their chunk was lost)[/]")
    table = Table(pad_edge=False, box=None, show_edge=False)
    for col in ("topic", "schema", "messages", "rate Hz", "bytes", "first s", "last s"):
        table.add_column(col, justify="left" if col in ("topic", "schema") else "right")
    for t in info["topics"]:
        bad = f" [red]({t['undecodable']} undecodable)[/]" if t["undecodable"] else ""
        table.add_row(t["topic"], t["schema"] or "[red](none)[/]", f"{t['messages']}{bad}",
                      "-" if t["rate_hz"] is None else f"{t['rate_hz']:.1f}", _size(t["bytes"]),
                      _t(t["first_ns"]), _t(t["last_ns"]))
    console.print(table)
    for t in info["topics"]:
        if t["undecodable"]:
            console.print(f"  [red]{t['topic']}: {t['undecodable']} messages do not decode: "
                          f"{t['undecodable_reason']}[/]")
    for topic, fs in info["frames"].items():
        colour = "green" if not (fs["missing"] or fs["grabber_dropped"]) else "yellow"
        console.print(f"  [{colour}]{topic}: {fs['frames']} frames {fs['width']}x{fs['height']}, "
                      f"seq {fs['first_seq']}..{fs['last_seq']}, {fs['missing']} missing "
                      f"(seq gaps), {fs['grabber_dropped']} dropped by the grabber"
                      + (f", {fs['seq_resets']} grabber restarts" if fs["seq_resets"] else "")
                      + "[/]")
    console.print("  schemas: " + ", ".join(f"{s['name']} ({s['encoding']})"
                                            for s in info["schemas"]))
    for p in info["problems"]:
        console.print(f"  [yellow]warning: {p}[/]")
    if info["damaged"]:
        console.print("  [bold]this log is damaged or unfinished: "
                      "`swingstrike log recover` rewrites what is readable"
                      + (" (of one segment file at a time)" if several else "") + "[/]")


def cmd_info(path: Path, as_json: bool, console: Console) -> int:
    """`swingstrike log info`: 0 for a healthy log, 1 for a damaged one, 2 for no log at all."""
    info = log_info(path)
    if as_json:
        print(json.dumps(info, indent=2))
    else:
        print_info(info, console)
    return 1 if info["damaged"] else 0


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
            opcode, length = _HEAD.unpack(f.read(9))
            if opcode != Opcode.HEADER:
                return None
            return Header.read(ReadDataStream(io.BytesIO(f.read(length))))
    except (OSError, struct.error, EndOfFile, UnicodeDecodeError):
        return None


def print_recover(rep: RecoverReport, console: Console) -> None:
    """What was kept and what was lost, for the terminal."""
    if rep.was_finalised and not rep.bad_units:
        console.print(f"{rep.source} was already a complete log; rewritten anyway")
    console.print(f"[green]kept[/] {rep.kept_messages} messages from {rep.kept_chunks} chunks, "
                  f"log time {_t(rep.start_ns)} .. {_t(rep.end_ns)} s "
                  f"({(rep.end_ns - rep.start_ns) * 1e-9:.3f} s)")
    for topic, n in sorted(rep.kept_topics.items()):
        console.print(f"  {topic}: {n}")
    lost = False
    for u in rep.bad_units:
        lost = True
        console.print(f"[red]lost[/] chunk at offset {u.offset} ({u.status}): log time "
                      f"{_t(u.start_ns)} .. {_t(u.end_ns)} s")
    if rep.orphans:
        lost = True
        console.print(f"[red]lost[/] {rep.orphans} messages whose channel definition was in a "
                      "lost chunk")
    if rep.tail is not None:
        lost = True
        when = (f", log time {_t(rep.tail.start_ns)} .. {_t(rep.tail.end_ns)} s"
                if rep.tail.start_ns is not None else "")
        console.print(f"[red]lost[/] the cut {rep.tail.opcode} record at offset "
                      f"{rep.tail.offset} ({rep.tail.have_bytes} of {rep.tail.need_bytes} "
                      f"bytes written{when})")
    elif rep.lost_bytes:
        lost = True
        console.print(f"[red]lost[/] the last {rep.lost_bytes} bytes: {rep.stop_reason}")
    if not rep.was_finalised:
        console.print("[yellow]not recoverable:[/] messages the recorder held in memory when "
                      "it stopped (up to one flush period) never reached the file")
    elif not lost:
        console.print("nothing was lost")
    console.print(f"wrote {rep.output} ({_size(rep.output.stat().st_size)})")


def cmd_recover(src: Path, out: Path | None, force: bool, console: Console) -> int:
    """`swingstrike log recover`: 0 when written (whatever was lost is printed).

    It rewrites one file: given a directory, its run's first segment; the other segments
    of a log of several are named so that each damaged one can be recovered too.
    """
    segments = find_segments(src)
    src = segments[0]
    print_recover(recover(src, out, force=force), console)
    if len(segments) > 1:
        console.print(f"note: {src.name} is the first of {len(segments)} segment files of its "
                      f"log; only it was rewritten (the others: "
                      + ", ".join(p.name for p in segments[1:]) + ")")
    return 0
