"""A bench run's log read back: per-hop latency, drops, the world's lag, startup, inbox drops."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from swingstrike.runtime import topics


def messages(log: Path, wanted: set[str]) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time ns, decoded message) of every message on the ``wanted`` topics."""
    from mcap.reader import make_reader

    from swingstrike.msgs import message_class

    with log.open("rb") as f:
        reader = make_reader(f)
        for schema, channel, msg in reader.iter_messages(topics=sorted(wanted)):
            yield channel.topic, msg.log_time, message_class(schema.name).FromString(msg.data)


def percentiles(values: list[float]) -> dict[str, float]:
    """n, p50, p99 and max of ``values`` (NaN when there are none)."""
    if not values:
        return {"n": 0, "p50": math.nan, "p99": math.nan, "max": math.nan}
    a = np.asarray(values, dtype=float)
    return {"n": int(a.size), "p50": float(np.percentile(a, 50)),
            "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def analyse_log(log: Path, *, camera: str = "cam0", exposure_s: float,
                skip_s: float = 4.0) -> dict[str, Any]:
    """Per-hop latency (us), drops per hop and the world's lag (ms) of a recorded run.

    A field is followed by its exposure time through the hops: the simulated stand's
    camera cable (``published_ns``), the grabber's frame (``published_ns``), the tracker's
    observations (``processed_ns``) and the estimator's motion estimate (received by the
    recorder: that hop includes the recorder's own receive). The world's lag of a field is
    how late the stand sent it after its exposure ended (at most one 1 ms physics step late
    when the world keeps time). Fields of the first ``skip_s`` are left out (startup).
    """
    sim_key = topics.SIM_CAMERA.format(camera=camera)
    frames_key = topics.FRAMES.format(camera=camera)
    want = {sim_key, frames_key, topics.OBSERVATIONS, topics.MOTION, topics.TRUTH}
    sim: dict[int, int] = {}
    grab: dict[int, int] = {}
    obs: dict[int, int] = {}
    motion: dict[int, int] = {}
    truth_lag_ms: list[float] = []
    first_ns: int | None = None
    for topic, log_time, m in messages(log, want):
        first_ns = log_time if first_ns is None else first_ns
        if log_time - first_ns < skip_s * 1e9:
            continue
        if topic == sim_key:
            sim[m.header.exposure_ns] = m.header.published_ns
        elif topic == frames_key:
            grab[m.header.exposure_ns] = m.header.published_ns
        elif topic == topics.OBSERVATIONS:
            obs[m.exposure_ns] = m.processed_ns
        elif topic == topics.MOTION:
            motion.setdefault(m.t_ns, log_time)
        elif topic == topics.TRUTH:
            truth_lag_ms.append(m.world_lag_max_s * 1e3)
    fields = sorted(sim)
    if len(fields) > 2:
        fields = fields[1:-1]          # the run's edges: a field may be cut by the stop
    lag_ms = [(sim[e] - e) / 1e6 - 0.5e3 * exposure_s for e in fields]
    hops: dict[str, dict[str, float]] = {}
    pairs = (("world->grabber", sim, grab), ("grabber->tracker", grab, obs),
             ("tracker->estimator(+recorder)", obs, motion))
    drops: dict[str, int] = {}
    prev = fields
    for name, a, b in pairs:
        lat = [(b[e] - a[e]) / 1e3 for e in prev if e in b and e in a]
        hops[name] = percentiles(lat)
        if name != "tracker->estimator(+recorder)":
            drops[name] = sum(1 for e in prev if e not in b)
        prev = [e for e in prev if e in b]
    e2e = [(obs[e] - e) / 1e3 for e in fields if e in obs]
    return {"fields": len(fields), "drops": drops, "hops_us": hops,
            "exposure_to_observation_us": percentiles(e2e), "world_lag_ms": percentiles(lag_ms),
            "world_lag_truth_max_ms": max(truth_lag_ms, default=math.nan)}


def heartbeat_drops(log: Path, skip_s: float = 4.0) -> dict[str, int]:
    """Messages each process dropped from its inboxes (keep-latest streams) over the run,
    from its heartbeats, startup left out."""
    first: dict[str, int] = {}
    last: dict[str, int] = {}
    t0: int | None = None
    prefix = topics.HEARTBEAT.split("{")[0]
    from mcap.reader import make_reader

    from swingstrike.msgs import Heartbeat

    with log.open("rb") as f:
        for _s, ch, msg in make_reader(f).iter_messages():
            if not ch.topic.startswith(prefix):
                continue
            t0 = msg.log_time if t0 is None else t0
            hb = Heartbeat.FromString(msg.data)
            if msg.log_time - t0 < skip_s * 1e9:
                first[hb.process] = hb.dropped
                continue
            first.setdefault(hb.process, hb.dropped)
            last[hb.process] = hb.dropped
    return {p: last[p] - first.get(p, 0) for p in sorted(last)}


def startup_s(log: Path, started_ns: int) -> dict[str, float]:
    """Seconds from ``swingstrike run`` to the tracker's first observation of a field, and
    to its first field with a ball found (the balls hang ``balls_hung_after_s`` after the
    simulated stand starts)."""
    first = found = math.nan
    for _t, _lt, m in messages(log, {topics.OBSERVATIONS}):
        if math.isnan(first):
            first = (m.processed_ns - started_ns) * 1e-9
        if any(b.found for b in m.balls):
            found = (m.processed_ns - started_ns) * 1e-9
            break
    return {"to_first_tracked_field_s": first, "to_first_ball_found_s": found}


def tracker_latency_us(log: Path, t_from_ns: int, t_to_ns: int) -> dict[str, float]:
    """The tracker's latency (exposure -> observation processed, us) over the fields exposed
    in [t_from_ns, t_to_ns)."""
    lat = [(m.processed_ns - m.exposure_ns) / 1e3
           for _t, _lt, m in messages(log, {topics.OBSERVATIONS})
           if t_from_ns <= m.exposure_ns < t_to_ns]
    return percentiles(lat)
