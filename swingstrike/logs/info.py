"""What a log holds (`swingstrike log info --json`): files, chunks, topics, fields, segments.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from google.protobuf.message import DecodeError
from mcap.records import Channel, Message, Schema

from swingstrike.logs.decoding import SchemaDecoder, SchemaError
from swingstrike.logs.merged import scan_log
from swingstrike.logs.reader import ChannelStats, FRAME_SCHEMA, LogScan, Unit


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


