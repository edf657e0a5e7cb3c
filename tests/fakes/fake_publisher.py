"""Fake publisher for tests: publishes swingstrike.Probe messages at a fixed rate.

params: key (default "ss/fake/probe"), rate_hz (100), payload_bytes (8), shm (false),
crash_after_s (none: exit with status 3 after that long, to test restarts), setup_s (0: how
long its setup takes, as a first start that compiles its kernels).
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any

from swingstrike.msgs import Probe
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main

PARAMS = ParamSpec(
    "fake_publisher",
    Param("key", str, "ss/fake/probe", "the key it publishes on"),
    Param("rate_hz", float, 100.0, "messages per second, Hz", gt=0.0, le=10000.0),
    Param("payload_bytes", int, 8, "payload size, bytes", ge=0, le=16 << 20),
    Param("shm", bool, False, "publish through shared memory"),
    Param("crash_after_s", float, None, "exit with status 3 this long after the start, s "
          "(unset: never)", ge=0.0, le=86400.0),
    Param("setup_s", float, 0.0, "how long the setup takes before the first message, s",
          ge=0.0, le=60.0),
)


def setup(node: Node, params: dict[str, Any]) -> None:
    params = PARAMS.check(params)
    time.sleep(params["setup_s"])
    key = params["key"]
    rate = params["rate_hz"]
    payload = bytes(params["payload_bytes"])
    pub = node.publisher(key, Probe, shm=params["shm"])
    crash_after = params["crash_after_s"]
    t0 = time.monotonic()
    seq = [0]

    def tick() -> None:
        t = time.monotonic_ns()
        pub.put(Probe(t_ns=t, seq=seq[0], payload=payload), t)
        node.note_processing(time.monotonic_ns() - t)
        seq[0] += 1
        if crash_after is not None and time.monotonic() - t0 > float(crash_after):
            print("fake_publisher: crashing on purpose", file=sys.stderr, flush=True)
            os._exit(3)

    node.every(1.0 / rate, tick)


if __name__ == "__main__":
    sys.exit(process_main(setup))
