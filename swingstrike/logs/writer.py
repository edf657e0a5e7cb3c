"""The writing side of the run's logs: one MCAP segment file, created exclusively.

MCAP topics are the zenoh keys; each channel's schema is the protobuf FileDescriptorSet of
the message type the sample's encoding names, so the file decodes on its own. Chunked,
compressed (zstd at a chosen level by default), CRCs on, finalised with its summary on
close. :meth:`Recorder.flush` writes the chunk in progress and fsyncs the file, so a SIGKILL
(or a power cut) loses only what came after the last flush.

A recorder never truncates or overwrites a file: :meth:`Recorder.for_run` creates
``<run-id>.mcap`` when that does not exist yet, else the first free ``<run-id>.N.mcap``
(N = 1, 2, ...; swingstrike.logs.segments.segment_path), so what a killed recorder wrote
stays. The segment index is in the file's ``swingstrike`` metadata (``segment``).
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path
from typing import Any

import mcap.writer
import zstandard
from mcap.writer import CompressionType, Writer

from swingstrike import __version__
from swingstrike.logs.segments import segment_path
from swingstrike.msgs import file_descriptor_set, message_class

COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "none": CompressionType.NONE}
DEFAULT_ZSTD_LEVEL = 1
#: MCAP chunk size, bytes. 1 MiB chunks (about 11 camera fields) cost ~100 us less per field
#: to build, checksum and compress than 4 MiB ones (which leave the CPU's caches) for the
#: same ratio; at the paper's 25 fields/s the recorder's 0.5 s flush closes each chunk first.
DEFAULT_CHUNK_BYTES = 1 << 20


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

    segment: int

    def __init__(self, path: Path, *, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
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
        """One message: log_time the receive time, publish_time the data's own (ns)."""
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
