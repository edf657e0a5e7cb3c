"""MCAP records under the log scanner: magic, record heads, chunks opened, record readers.

A chunk is opened by decompressing it, checking its CRC and parsing the records inside;
swingstrike.logs.reader's scanner walks the file and reads the records outside chunks
with :data:`RECORD_READERS`.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import (Attachment, Channel, ChunkIndex, DataEnd, Footer, Header, Message,
                          Metadata, Schema, Statistics)

MAGIC = b"\x89MCAP0\r\n"
RECORD_HEAD = struct.Struct("<BQ")
CHUNK_FIXED = struct.Struct("<QQQII")   # start, end, uncompressed size, crc, compression length


@dataclass(frozen=True)
class OpenedChunk:
    """What :func:`open_chunk` found: the chunk's records (schemas, channels, messages, in
    order), or none and ``problem``, what is wrong with it ('' when it is good)."""

    records: list[Any]
    problem: str


def decompress(compression: str, data: bytes, size: int) -> bytes:
    """A chunk's bytes uncompressed (``size``: what its header says they come to)."""
    if compression == "zstd":
        import zstandard  # noqa: PLC0415 - only for zstd chunks

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # noqa: PLC0415 - only for lz4 chunks

        return lz4.frame.decompress(data)
    if compression == "":
        return data
    raise ValueError(f"unsupported compression {compression!r}")


def parse_records(raw: bytes) -> list[Any]:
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


def open_chunk(data: bytes, compression: str, uncompressed_size: int, crc: int) -> OpenedChunk:
    """Decompress, CRC-check (``crc`` 0: none stored) and parse a chunk's ``data``."""
    try:
        raw = decompress(compression, data, uncompressed_size)
    except ValueError as exc:
        if "unsupported" in str(exc):
            return OpenedChunk([], str(exc))
        return OpenedChunk([], f"corrupt: cannot decompress ({exc})")
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise their own error types
        return OpenedChunk([], f"corrupt: cannot decompress ({type(exc).__name__}: {exc})")
    if len(raw) != uncompressed_size:
        return OpenedChunk([], (f"corrupt: {len(raw)} bytes after decompression, header says "
                                f"{uncompressed_size}"))
    if crc and zlib.crc32(raw) != crc:
        return OpenedChunk([], "crc mismatch")
    try:
        return OpenedChunk(parse_records(raw), "")
    except (EndOfFile, ValueError, struct.error, UnicodeDecodeError) as exc:
        return OpenedChunk([], f"corrupt: malformed records inside ({exc or type(exc).__name__})")


def opname(opcode: int) -> str:
    """The record kind of ``opcode`` as the scan's messages name it."""
    try:
        return Opcode(opcode).name
    except ValueError:
        return f"opcode 0x{opcode:02x}"


#: The readers of the records the scan keeps (messages outside chunks are read apart).
RECORD_READERS: dict[int, Callable[[ReadDataStream], Any]] = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read, Opcode.METADATA: Metadata.read,
    Opcode.ATTACHMENT: Attachment.read, Opcode.DATA_END: DataEnd.read,
    Opcode.STATISTICS: Statistics.read, Opcode.CHUNK_INDEX: ChunkIndex.read,
}
#: Index records the scan steps over: it rebuilds what they say from the data itself.
SKIPPED_OPCODES = {Opcode.MESSAGE_INDEX, Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX,
                   Opcode.SUMMARY_OFFSET}
