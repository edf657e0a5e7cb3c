"""The vision loop end to end: exposure -> observation received by a subscriber.

Starts the real stand (sim stand, grabber, tracker, estimator; optionally the recorder) as
processes under the supervisor at a given field rate, subscribes to the tracker's
observations from this process, and measures the latency from each field's exposure time
to its arrival here, and the fields lost between the camera and the observations.
"""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import zenoh

from swingstrike.msgs import BallObservations
from swingstrike.resources import default_launch
from swingstrike.runtime import topics
from swingstrike.runtime.bus import decode, open_session
from swingstrike.runtime.config import BusConfig


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def loop_launch(rate_hz: float, record: bool, port: int, out: Path) -> Path:
    """A copy of launch.toml at ``rate_hz`` fields/s on ``port``, recorder on or off."""
    text = default_launch().read_text()
    text = re.sub(r'hub = "tcp/127\.0\.0\.1:\d+"', f'hub = "tcp/127.0.0.1:{port}"', text)
    text, n = re.subn(r"truth_rate_hz = (\d+) \}", rf"truth_rate_hz = \1, field_rate_hz = {rate_hz} }}",
                      text)
    if n != 1:
        raise RuntimeError("launch.toml: no sim_stand params ending in truth_rate_hz to extend")
    text = text.replace('operation = "free"', 'operation = "calibration"')
    if not record:
        text = text.replace("[process.recorder]", "[process.recorder]\nenabled = false")
    path = out / f"loop-{rate_hz:g}-{int(record)}.toml"
    path.write_text(text)
    return path


def measure_loop(rate_hz: float, *, record: bool, seconds: float = 8.0,
                 warmup_s: float = 4.0) -> dict[str, float]:
    """Latency percentiles (us) and drops of the live loop at ``rate_hz``."""
    port = _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        launch = loop_launch(rate_hz, record, port, Path(tmp))
        proc = subprocess.Popen([sys.executable, "-m", "swingstrike", "run", "--launch",
                                 str(launch), "--duration", str(seconds + warmup_s + 3),
                                 "--log-dir", tmp, "--no-live"],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        lat: list[tuple[int, int, int]] = []
        lock = threading.Lock()

        def on_sample(sample: zenoh.Sample) -> None:
            now = time.monotonic_ns()
            obs = decode(sample, BallObservations)
            with lock:
                lat.append((now, obs.exposure_ns, obs.frame_seq))

        out_lines: list[str] = []
        reader = threading.Thread(target=lambda: out_lines.extend(
            line.decode(errors="replace") for line in proc.stdout), daemon=True)  # type: ignore[union-attr]
        reader.start()
        try:
            time.sleep(1.0)
            with open_session(BusConfig(hub=f"tcp/127.0.0.1:{port}")) as session:
                sub = session.declare_subscriber(topics.OBSERVATIONS, on_sample)
                time.sleep(warmup_s + seconds)
                sub.undeclare()
            proc.wait(60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        reader.join(2)
    with lock:
        rows = np.array(lat, dtype=np.int64)
    if len(rows) < 10:
        raise RuntimeError(f"loop at {rate_hz:g} Hz produced {len(rows)} observations:\n"
                           + "".join(out_lines[-20:]))
    t0 = rows[0, 0]
    rows = rows[rows[:, 0] >= t0 + int(warmup_s * 1e9)]
    latency_us = (rows[:, 0] - rows[:, 1]) / 1e3
    seqs = rows[:, 2]
    expected = int(seqs[-1] - seqs[0] + 1)
    return {"rate_hz": rate_hz, "recorder": record, "observations": int(len(rows)),
            "fields_expected": expected, "dropped": int(expected - len(np.unique(seqs))),
            "latency_p50_us": float(np.percentile(latency_us, 50)),
            "latency_p99_us": float(np.percentile(latency_us, 99))}


def bench_loop(quick: bool = False) -> dict[str, dict[str, float]]:
    """25 and 500 fields/s, each with and without the recorder, then 1000 fields/s."""
    secs = 5.0 if quick else 10.0
    out = {}
    for rate in (25.0, 500.0):
        for record in (False, True):
            out[f"loop_{rate:g}Hz_{'rec' if record else 'norec'}"] = measure_loop(
                rate, record=record, seconds=secs)
    out["loop_1000Hz_norec"] = measure_loop(1000.0, record=False, seconds=secs)
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(bench_loop(quick="--quick" in sys.argv), indent=2))


def measure_setpoint_jitter(seconds: float = 6.0) -> dict[str, float]:
    """Period jitter of the sequencer's setpoint stream, received by a subscriber here.

    The stand runs with only the simulated arm and the sequencer (holding its ready pose
    streams setpoints at the controller rate, exactly as during a strike).
    """
    from swingstrike.msgs import ArmSetpoint

    port = _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        launch = loop_launch(25.0, False, port, Path(tmp))
        proc = subprocess.Popen([sys.executable, "-m", "swingstrike", "run", "--launch",
                                 str(launch), "--duration", str(seconds + 6), "--log-dir", tmp,
                                 "--no-live", "--only", "sim_stand", "sequencer"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        sent: list[int] = []
        recv: list[int] = []
        try:
            time.sleep(1.0)
            with open_session(BusConfig(hub=f"tcp/127.0.0.1:{port}")) as session:
                def on_sample(sample: zenoh.Sample) -> None:
                    recv.append(time.monotonic_ns())
                    sent.append(decode(sample, ArmSetpoint).t_ns)

                sub = session.declare_subscriber(topics.SETPOINT, on_sample)
                time.sleep(3.0 + seconds)
                sub.undeclare()
            proc.wait(60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    s = np.array(sent[len(sent) // 4:], dtype=np.int64)
    r = np.array(recv[len(recv) // 4:], dtype=np.int64)
    if len(s) < 50:
        raise RuntimeError(f"only {len(s)} setpoints received")
    period = float(np.median(np.diff(s))) / 1e3
    jit_sent = np.abs(np.diff(s) / 1e3 - period)
    jit_recv = np.abs(np.diff(r) / 1e3 - period)
    return {"setpoints": int(len(s)), "period_us": period,
            "jitter_sent_p50_us": float(np.percentile(jit_sent, 50)),
            "jitter_sent_p99_us": float(np.percentile(jit_sent, 99)),
            "jitter_received_p99_us": float(np.percentile(jit_recv, 99))}
