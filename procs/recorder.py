"""Recorder: subscribes to every topic and writes the run's log, one MCAP segment per start.

log_time is the receive time, publish_time the data's own time (from the sample's
attachment), both on the stand's monotonic clock in ns. Chunked, zstd-compressed (level
``zstd_level``, 1 by default), CRCs on, finalised with its summary on stop. Every
``flush_period_s`` (0.5 s) the chunk in progress is written and the file fsynced, so a
SIGKILL (or a power cut) loses at most the samples of the last flush period. The file, its
segments (a restarted recorder continues in ``<run-id>.N.mcap``, never overwriting) and the
channels are swingstrike.logs.writer's; what is written for each sample (validation, camera
fields' pixels once, ``images``) is swingstrike.logs.samples'. Reading the logs back is the
rest of swingstrike.logs (docs/logs.md).

params: flush_period_s (0.5), chunk_bytes (1 MiB), compression ("zstd" | "lz4" | "none"),
zstd_level (1: as small as level 3 on camera fields, at a seventh of its CPU), images
("raw" | "compressed" | "none"), jpeg_quality (90), exclude (list of key prefixes not to
record).
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Callable
from typing import Any

import zenoh

from swingstrike.logs.samples import IMAGE_MODES, SampleRecorder
from swingstrike.logs.writer import COMPRESSION, DEFAULT_CHUNK_BYTES, DEFAULT_ZSTD_LEVEL, Recorder
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime import topics
from swingstrike.runtime.node import Node
from swingstrike.runtime.process import process_main

_TIME = struct.Struct("<q")   # the data time in a sample's attachment (swingstrike.runtime.bus)

EVALUATION = True   # reads the simulator's truth: evaluation, not pipeline


def detach_sample(sample: zenoh.Sample) -> tuple[str, str, bytes, int | None]:
    """On receipt (zenoh's thread): the sample's key, encoding, payload (a copy) and data
    time from its attachment (None without one). The copy releases zenoh's buffer at once,
    so frames waiting in the recorder's queue never hold a publisher's shared-memory pool
    (which would make the camera drop fields while the recorder catches up)."""
    att = sample.attachment
    raw = att.to_bytes() if att is not None else b""
    data_ns = _TIME.unpack(raw)[0] if len(raw) == _TIME.size else None
    return str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes(), data_ns


def sample_handler(samples: SampleRecorder
                   ) -> Callable[[tuple[str, str, bytes, int | None], int], None]:
    """The handler of a detached sample (:func:`detach_sample`): it is written, its
    log_time the receive time, its publish_time the data time (the receive time without
    one)."""

    def on_sample(detached: tuple[str, str, bytes, int | None], received_ns: int) -> None:
        key, encoding, payload, data_ns = detached
        samples.record(key, encoding, payload, received_ns,
                       received_ns if data_ns is None else data_ns)

    return on_sample


# The recorder's params, checked before setup (swingstrike.runtime.params; docs/params.md).
PARAMS = ParamSpec(
    "recorder",
    Param("flush_period_s", float, 0.5, "flush the MCAP this often (a crash loses at most "
          "this much), s", gt=0.0, le=60.0),
    Param("chunk_bytes", int, DEFAULT_CHUNK_BYTES, "MCAP chunk size, bytes", ge=1024, le=1 << 30),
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
                           chunk_bytes=int(params.get("chunk_bytes", DEFAULT_CHUNK_BYTES)),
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
                   maxlen=100_000, wake=False, detach=detach_sample)
    node.every(flush_period_s, rec.flush)     # and fsync: a SIGKILL loses at most this much
    node.log("info", f"recording to {path}"
             + (f" (segment {rec.segment}: the run's earlier segments are kept)"
                if rec.segment else ""))
    return rec


if __name__ == "__main__":
    sys.exit(process_main(setup, evaluation=True))
