"""Fake consumer for tests: counts swingstrike.Probe messages and reports latency.

params: key ("ss/fake/probe"), ignore_signals (list such as ["SIGINT", "SIGTERM"]: to test
the supervisor's escalation to SIGKILL), crash_after_s (exit with status 3), work_us
(busy time per message).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from typing import Any

from swingstrike.msgs import Probe
from swingstrike.runtime.node import Node
from swingstrike.runtime.params import Param, ParamSpec
from swingstrike.runtime.process import process_main

PARAMS = ParamSpec(
    "fake_consumer",
    Param("key", str, "ss/fake/probe", "the key it subscribes to"),
    Param("ignore_signals", list, [], "signals to ignore (to test the escalation to SIGKILL)",
          items=str, choices=("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2")),
    Param("crash_after_s", float, None, "exit with status 3 this long after the start, s "
          "(unset: never)", ge=0.0, le=86400.0),
    Param("work_us", float, 0.0, "busy time per message, us", ge=0.0, le=1e6),
)


def setup(node: Node, params: dict[str, Any]) -> None:
    params = PARAMS.check(params)
    key = params["key"]
    work_ns = int(params["work_us"] * 1000)
    crash_after = params["crash_after_s"]
    t0 = time.monotonic()
    last_seq = [-1]

    def on_probe(msg: Probe) -> None:
        if work_ns:
            end = time.monotonic_ns() + work_ns
            while time.monotonic_ns() < end:
                pass
        if last_seq[0] >= 0 and msg.seq > last_seq[0] + 1:
            node.extra_dropped += msg.seq - last_seq[0] - 1
        last_seq[0] = msg.seq

    node.subscribe(key, Probe, on_probe, time_of=lambda m: m.t_ns)
    for name in params["ignore_signals"]:
        signal.signal(getattr(signal, name), signal.SIG_IGN)
    if crash_after is not None:
        def maybe_crash() -> None:
            if time.monotonic() - t0 > float(crash_after):
                print("fake_consumer: crashing on purpose", file=sys.stderr, flush=True)
                os._exit(3)
        node.every(0.05, maybe_crash)


if __name__ == "__main__":
    sys.exit(process_main(setup))
