"""The grabber's Frame payload: byte for byte what protobuf serialises, pixels unchanged."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from swingstrike.msgs import Frame, FrameHeader
from swingstrike.procs.grabber import Grabber
from swingstrike.wire import frame_payload


@pytest.mark.parametrize("n_bytes", [0, 1, 127, 128, 16383, 16384, 350 * 270, 2 ** 21 + 3])
def test_the_payload_is_what_protobuf_serialises(n_bytes: int) -> None:
    rng = np.random.default_rng(n_bytes)
    pixels = rng.integers(0, 256, n_bytes, dtype=np.uint8).tobytes()
    header = FrameHeader(seq=2 ** 40 + 7, exposure_ns=-5, published_ns=123, camera="cam0",
                         source="sim", width=350, height=270, dropped=3, background=True)
    want = Frame(header=header, encoding="mono8", data=pixels).SerializeToString()
    assert frame_payload(header, "mono8", pixels) == want
    assert frame_payload(header, "mono8", memoryview(pixels)) == want


class FakeNode:
    name = "grabber"
    status = ""
    dropped = 0
    extra_dropped = 0
    run_id = "t"

    def __init__(self, run_dir: str) -> None:
        self.run_dir = run_dir
        self.session = type("Session", (), {"declare_queryable": lambda _s, key, cb: None})()
        self.payloads: list[bytes] = []
        self.handler: Any = None

    def publisher(self, key: str, cls: type, **_: Any) -> Any:
        node = self
        return type("Pub", (), {"put_bytes": lambda _s, b, t=None: node.payloads.append(bytes(b)),
                                "put": lambda _s, m, t=None: node.payloads.append(
                                    m.SerializeToString())})()

    def subscribe(self, key: str, cls: type, handler: Any, **_: Any) -> None:
        self.handler = handler

    def every(self, *_: Any) -> None:
        pass

    def log(self, *_: Any) -> None:
        pass

    def reject(self, *_: Any) -> None:
        pass

    def note_processing(self, *_: Any) -> None:
        pass


def test_sim_fields_are_forwarded_with_their_pixels_and_header(tmp_path: Any) -> None:
    node = FakeNode(str(tmp_path))
    Grabber(node, {"background_frames": 2})
    rng = np.random.default_rng(1)
    sent = []
    for seq in range(4):
        pixels = rng.integers(0, 256, 350 * 270, dtype=np.uint8).tobytes()
        sent.append(pixels)
        node.handler(Frame(header=FrameHeader(seq=seq, exposure_ns=1000 + seq, width=350,
                                              height=270, camera="cam0", source="sim"),
                           encoding="mono8", data=pixels))
    assert len(node.payloads) == 4
    for seq, (payload, pixels) in enumerate(zip(node.payloads, sent)):
        out = Frame()
        out.ParseFromString(payload)
        assert out.data == pixels and out.encoding == "mono8"
        h = out.header
        assert (h.seq, h.exposure_ns, h.width, h.height, h.camera, h.source, h.background) == (
            seq, 1000 + seq, 350, 270, "cam0", "sim", seq < 2)
        assert out.SerializeToString() == payload       # canonical: what put() would send
