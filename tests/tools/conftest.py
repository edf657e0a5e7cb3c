"""Fixtures for the log tools: a recorded fake-stand run, synthetic logs, a hub session that listens."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import zenoh
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
from mcap.reader import make_reader

from swingstrike.msgs import Frame, FrameHeader, Probe
from swingstrike.logs.writer import Recorder

from conftest import REPO, Stand, launch_file


def swingstrike(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run ``python -m swingstrike ARGS`` from the checkout and capture its output."""
    return subprocess.run([sys.executable, "-m", "swingstrike", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def stock_messages(path: Path) -> list[tuple[str, str, bytes, int, int]]:
    """(topic, schema, payload, log_time, publish_time) of every message, by the stock mcap reader."""
    out = []
    with path.open("rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            out.append((channel.topic, schema.name if schema else "", message.data,
                        message.log_time, message.publish_time))
    return out


@pytest.fixture(scope="session")
def stand_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finalised log of the fake stand (recorder, 100 Hz probe publisher, consumer), ~3 s."""
    tmp = tmp_path_factory.mktemp("stand")
    launch, _ = launch_file(tmp)
    stand = Stand(launch, tmp / "logs", duration=3)
    try:
        assert stand.wait(60) == 0, stand.output
    finally:
        stand.stop()
    logs = sorted((tmp / "logs").glob("run-*.mcap"))
    assert len(logs) == 1, stand.output
    return logs[0]


@dataclass
class Received:
    """Samples a test session received, with their arrival times."""

    samples: list[tuple[str, str, bytes, bytes | None, int]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_sample(self, s: zenoh.Sample) -> None:
        att = s.attachment.to_bytes() if s.attachment is not None else None
        item = (str(s.key_expr), str(s.encoding), s.payload.to_bytes(), att, time.monotonic_ns())
        with self.lock:
            self.samples.append(item)

    def clear(self) -> None:
        with self.lock:
            self.samples.clear()

    def wait_count(self, n: int, timeout: float = 10.0) -> int:
        """Wait until ``n`` samples arrived (or the timeout, then a short settle); returns the count."""
        deadline = time.monotonic() + timeout
        while len(self.samples) < n and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.1)
        return len(self.samples)

    def by_topic(self) -> dict[str, list[tuple[str, bytes, bytes | None, int]]]:
        out: dict[str, list[tuple[str, bytes, bytes | None, int]]] = {}
        with self.lock:
            for topic, enc, payload, att, t in self.samples:
                out.setdefault(topic, []).append((enc, payload, att, t))
        return out


def _session(listen: str | None = None, connect: str | None = None) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("listen/endpoints", json.dumps([listen or "tcp/127.0.0.1:0"]))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps([connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


@pytest.fixture
def hub(tmp_path: Path) -> Iterator[tuple[Path, Received]]:
    """A test session listening as the hub on a free port, subscribed to ss/**; and a launch file for it."""
    launch, endpoint = launch_file(tmp_path)
    session = _session(listen=endpoint)
    received = Received()
    sub = session.declare_subscriber("ss/**", received.on_sample)
    try:
        yield launch, received
    finally:
        sub.undeclare()
        session.close()


@pytest.fixture
def joiner() -> Iterator[Callable[[str], Received]]:
    """Sessions that connect to an endpoint (the replay tool as hub) and subscribe to ss/**."""
    sessions: list[zenoh.Session] = []

    def join(endpoint: str) -> Received:
        session = _session(connect=endpoint)
        sessions.append(session)
        received = Received()
        session.declare_subscriber("ss/**", received.on_sample)
        return received

    yield join
    for s in sessions:
        s.close()


def disc_frame(seq: int, t_ns: int, width: int = 160, height: int = 120,
               centre: tuple[float, float] = (80.0, 60.0), radius: float = 15.0,
               dropped: int = 0) -> Frame:
    """A mono8 frame: grey 128 background with a dark (30) disc."""
    rows, cols = np.mgrid[0:height, 0:width]
    img = np.full((height, width), 128, np.uint8)
    img[(cols + 0.5 - centre[0]) ** 2 + (rows + 0.5 - centre[1]) ** 2 <= radius ** 2] = 30
    return Frame(header=FrameHeader(seq=seq, exposure_ns=t_ns, published_ns=t_ns, camera="cam0",
                                    source="sim", width=width, height=height, dropped=dropped),
                 encoding="mono8", data=img.tobytes())


def ring(ann: ImageAnnotations, t_ns: int, centre: tuple[float, float], diameter: float,
         rgb: tuple[float, float, float], box: tuple[float, float, float, float] | None = None
         ) -> ImageAnnotations:
    """Add a circle and (optionally) a closed rectangle line strip, both in colour ``rgb``."""
    ann.timestamp.FromNanoseconds(t_ns)
    c = ann.circles.add()
    c.timestamp.FromNanoseconds(t_ns)
    c.position.x, c.position.y = centre
    c.diameter, c.thickness = diameter, 2.0
    c.outline_color.r, c.outline_color.g, c.outline_color.b = rgb
    c.outline_color.a = 1.0
    if box is not None:
        x0, y0, x1, y1 = box
        p = ann.points.add()
        p.timestamp.FromNanoseconds(t_ns)
        p.type = 3  # LINE_STRIP
        for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)):
            q = p.points.add()
            q.x, q.y = x, y
        p.thickness = 1.0
        p.outline_color.r, p.outline_color.g, p.outline_color.b = rgb
        p.outline_color.a = 1.0
    return ann


@pytest.fixture
def write_log(tmp_path: Path) -> Callable[..., Path]:
    """Write a synthetic log with the Recorder: probes at 100 Hz, frames at 25 Hz, annotations.

    ``frame_seqs`` and ``dropped`` give each frame's header; chunks close every
    ``flush_every`` probes.
    """
    def write(name: str = "synthetic.mcap", seconds: float = 2.0, frame_seqs: list[int] | None = None,
              dropped: list[int] | None = None, compression: str = "zstd", flush_every: int = 25,
              frame_size: tuple[int, int] = (160, 120)) -> Path:
        path = tmp_path / name
        rec = Recorder(path, chunk_bytes=1 << 30, compression=compression,
                       metadata={"run_id": "synthetic"})
        t0 = 1_000_000_000_000
        n_probe = int(seconds * 100)
        seqs = frame_seqs if frame_seqs is not None else list(range(n_probe // 4))
        for i in range(n_probe):
            t = t0 + i * 10_000_000
            rec.write("ss/fake/probe", "swingstrike.Probe",
                      Probe(t_ns=t, seq=i, payload=bytes(8)).SerializeToString(), t + 200_000, t)
            k = i // 4
            if i % 4 == 0 and k < len(seqs):
                f = disc_frame(seqs[k], t, *frame_size, dropped=(dropped[k] if dropped else 0))
                rec.write("ss/camera/cam0/frames", "swingstrike.Frame", f.SerializeToString(),
                          t + 300_000, t)
                ann = ring(ImageAnnotations(), t, (80.0, 60.0), 40.0, (1.0, 0.0, 0.0),
                           (55.0, 35.0, 105.0, 85.0))
                rec.write("ss/camera/cam0/annotations", "foxglove.ImageAnnotations",
                          ann.SerializeToString(), t + 400_000, t)
            if (i + 1) % flush_every == 0:
                rec.flush()
        rec.close()
        return path

    return write


@pytest.fixture(scope="session")
def tools() -> ModuleType:
    """This module, for its helpers: tools.swingstrike(...), tools.stock_messages(...), ..."""
    return sys.modules[__name__]
