"""The zenoh floor: raw zenoh-python one-way latency between two processes.

Measured with the same clock on both sides (CLOCK_MONOTONIC is system-wide), for an 8 B
payload and for one camera field, plain and through shared memory, at a given rate. Every
other latency of ``swingstrike bench`` is quoted as a ratio to this floor. The receiving
process also reports its CPU time (user + sys, all its threads: zenoh's included) per
sample between the first and the last: what receiving one sample costs any Python process
of the stand before it does anything with it.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import zenoh

from swingstrike.runtime.bus import open_session
from swingstrike.runtime.config import BusConfig

_T = struct.Struct("<qQ")  # send time ns, sequence


def _receive(hub: str, key: str, count: int, timeout_s: float) -> int:
    """Child side: subscribe, collect recv - send, print the latencies as JSON."""
    bus = BusConfig(hub=hub)
    lat: list[int] = []
    seqs: list[int] = []
    cpu_s: list[float] = []        # process CPU time at the first and the last sample
    done = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()   # the copy a Python consumer always pays
        now = time.monotonic_ns()
        t, seq = _T.unpack_from(data)
        lat.append(now - t)
        seqs.append(seq)
        if len(lat) == 1 or len(lat) >= count:
            times = os.times()
            cpu_s.append(times.user + times.system)
        if len(lat) >= count:
            done.set()

    with open_session(bus) as session:
        sub = session.declare_subscriber(key, on_sample)
        token = session.liveliness().declare_token(f"{key}/ready")
        done.wait(timeout_s)
        token.undeclare()
        sub.undeclare()
    cpu_us = (1e6 * (cpu_s[-1] - cpu_s[0]) / (len(lat) - 1)) if len(cpu_s) > 1 else None
    print(json.dumps({"latency_ns": lat, "seqs": seqs, "cpu_us_per_sample": cpu_us}),
          flush=True)
    return 0


def measure(payload_bytes: int, rate_hz: float, count: int, *, shm: bool,
            hub: str = "tcp/127.0.0.1:7449", warmup: int = 20) -> dict[str, float]:
    """One-way latency percentiles (us) of ``count`` samples at ``rate_hz``."""
    key = f"bench/floor/{payload_bytes}/{int(shm)}"
    bus = BusConfig(hub=hub, shared_memory=True)
    with open_session(bus, hub=True) as session:
        ready = threading.Event()
        lsub = session.liveliness().declare_subscriber(
            f"{key}/ready", lambda s: ready.set() if s.kind == zenoh.SampleKind.PUT else None,
            history=True)
        child = subprocess.Popen(
            [sys.executable, "-m", "swingstrike.tools.bench.floor", "receive", "--hub", hub,
             "--key", key, "--count", str(count + warmup)],
            stdout=subprocess.PIPE, text=True)
        try:
            if not ready.wait(20):
                raise RuntimeError("zenoh floor: the receiving process did not come up")
            time.sleep(0.5)  # let the direct peer link settle
            pub = session.declare_publisher(key)
            provider = zenoh.shm.ShmProvider.default_backend(32 << 20) if shm else None
            policy = zenoh.shm.BlockOn(zenoh.shm.GarbageCollect())
            pad = bytes(max(0, payload_bytes - _T.size))
            period = 1.0 / rate_hz
            next_t = time.monotonic()
            for seq in range(count + warmup):
                next_t += period
                while (d := next_t - time.monotonic()) > 0:
                    time.sleep(d if d > 0.002 else 0)
                head = _T.pack(time.monotonic_ns(), seq)
                if provider is not None:
                    buf = provider.alloc(len(head) + len(pad), policy)
                    buf[:] = head + pad
                    pub.put(buf)
                else:
                    pub.put(head + pad)
            out, _ = child.communicate(timeout=30)
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
            lsub.undeclare()
    result = json.loads(out.strip().splitlines()[-1])
    seqs = result["seqs"]
    lat = np.array([ns for ns, s in zip(result["latency_ns"], seqs) if s >= warmup]) / 1e3
    received = len(lat)
    if received == 0:
        raise RuntimeError("zenoh floor: nothing received")
    return {"payload_bytes": payload_bytes, "rate_hz": rate_hz, "shm": shm,
            "sent": count, "received": received,
            "p50_us": float(np.percentile(lat, 50)), "p99_us": float(np.percentile(lat, 99)),
            "max_us": float(lat.max()),
            "receiver_cpu_us_per_sample": result.get("cpu_us_per_sample")}


def bench_floor(count: int = 300, rate_hz: float = 500.0,
                frame_bytes: int = 350 * 270) -> dict[str, dict[str, float]]:
    """The floor table: 8 B plain, one frame plain, one frame through shared memory."""
    return {
        "zenoh_8B": measure(8, rate_hz, count, shm=False),
        "zenoh_frame_plain": measure(frame_bytes, rate_hz, count, shm=False),
        "zenoh_frame_shm": measure(frame_bytes, rate_hz, count, shm=True),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    sub = parser.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("receive")
    r.add_argument("--hub", required=True)
    r.add_argument("--key", required=True)
    r.add_argument("--count", type=int, required=True)
    r.add_argument("--timeout", type=float, default=60.0)
    sub.add_parser("floor")
    args = parser.parse_args(argv)
    if args.cmd == "receive":
        return _receive(args.hub, args.key, args.count, args.timeout)
    print(json.dumps(bench_floor(), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
