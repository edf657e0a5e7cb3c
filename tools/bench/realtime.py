"""Real time on this machine: what the whole stand costs, and whether the world keeps time.

Three bench stages, each running the real stand (every process of launch.toml, recorder
on) under the supervisor:

- ``budget``: at 25, 100, 250, 500 and 1000 fields/s, each process's CPU (% of one core,
  user + sys from /proc, startup left out), the total, field drops per hop, per-hop latency
  p50/p99 beside the raw zenoh floor measured at the same rate in the same run, and the
  simulated world's lag behind the clock (p50/p99/max), all read back from the run's MCAP.
- ``isolation``: the tracker's latency with the planner idle, then with the planner's
  heaviest search (fresh operation-3 plans, back to back) running on the planner's cores:
  the vision loop must not notice.
- ``load``: a campaign of operation 1 quiet, then the same campaign with two busy processes
  at normal priority that the stage starts and stops itself: success and the world's lag.

Budgets (ARCHITECTURE.md, "CPU budget and cores"), % of one core at 25 fields/s: the whole
stand <= 50, the simulated stand <= 15, the recorder <= 8, every other process <= 5.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swingstrike.resources import default_launch
from swingstrike.runtime import topics
from swingstrike.tools.bench.loop import _free_port

#: % of one core at 25 fields/s (ARCHITECTURE.md); "other" is every process not named.
BUDGET_PERCENT = {"total": 50.0, "sim_stand": 15.0, "recorder": 8.0, "other": 5.0}
RATES_HZ = (25.0, 100.0, 250.0, 500.0, 1000.0)
#: Processes the budget does not bind while they burst (the planner while it plans).
BURSTY = ("planner",)
WORLD_LATE_MS = 5.0


def _say(text: str) -> None:
    print(f"  {text}", flush=True)


# -- the stand under test --------------------------------------------------------------------

def stand_launch(out: Path, port: int, *, template: Path | None = None) -> Path:
    """A copy of the default launch file on its own hub ``port``."""
    text = (template or default_launch()).read_text()
    text, n = re.subn(r'hub = "tcp/127\.0\.0\.1:\d+"', f'hub = "tcp/127.0.0.1:{port}"', text)
    if n != 1:
        raise RuntimeError("launch.toml: no [bus] hub on loopback to move to a free port")
    path = out / f"launch-{port}.toml"
    path.write_text(text)
    return path


def _proc_tree(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for t in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{t}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except OSError:
            pass
    return out


def cpu_seconds_by_process(root_pid: int) -> dict[tuple[int, str], float]:
    """CPU time (user + sys, s) of the supervisor ``root_pid`` and each process under it,
    keyed by (pid, launch.toml name); the supervisor is "supervisor"."""
    tick = os.sysconf("SC_CLK_TCK")
    res = {}
    for p in _proc_tree(root_pid):
        try:
            with open(f"/proc/{p}/stat") as f:
                st = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{p}/cmdline") as f:
                cmd = f.read().split("\0")
        except OSError:
            continue
        name = next((cmd[i + 1] for i, c in enumerate(cmd[:-1]) if c == "--name"),
                    "supervisor" if p == root_pid else f"pid{p}")
        res[(p, name)] = (int(st[11]) + int(st[12])) / tick
    return res


@dataclass
class StandRun:
    """One run of the stand: its exit status, output, CPU per process and its log."""

    returncode: int
    output: str
    cpu_percent: dict[str, float]
    log: Path | None
    seconds: float
    started_ns: int                 # monotonic clock when ``swingstrike run`` was started


def run_stand(launch: Path, log_dir: Path, *, seconds: float | None, warmup_s: float = 6.0,
              args: tuple[str, ...] = (), during: Callable[[float], None] | None = None,
              timeout_s: float = 900.0) -> StandRun:
    """Run ``swingstrike run`` on ``launch``; measure each process's CPU from ``warmup_s``
    after the start until ``seconds`` (or until the run ends by itself, for campaigns).
    ``during(t)`` is called about every 0.5 s with the time since the start."""
    cmd = [sys.executable, "-m", "swingstrike", "run", "--launch", str(launch), "--no-live",
           "--log-dir", str(log_dir), *args]
    if seconds is not None:
        cmd += ["--duration", str(seconds + 2.0)]
    out_path = log_dir / "stand-output.txt"
    log_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    started_ns = time.monotonic_ns()
    with out_path.open("wb") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
        a: dict | None = None
        ta = tb = t0
        b: dict = {}
        try:
            while proc.poll() is None:
                t = time.monotonic() - t0
                if a is None and t >= warmup_s:
                    a, ta = cpu_seconds_by_process(proc.pid), time.monotonic()
                if a is not None and (seconds is None or t <= seconds):
                    snap = cpu_seconds_by_process(proc.pid)
                    if len(snap) > 1:
                        # each process's latest reading: one that has already ended (a
                        # campaign's stand stopping) keeps its last one
                        b.update(snap)
                        tb = time.monotonic()
                if during is not None:
                    during(t)
                if t > timeout_s:
                    raise RuntimeError(f"the stand ran past {timeout_s:.0f} s")
                time.sleep(0.5)
        finally:
            if proc.poll() is None:
                proc.send_signal(2)
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
    per: dict[str, float] = {}
    if a is not None and tb > ta:
        for k, v in b.items():
            per[k[1]] = per.get(k[1], 0.0) + 100.0 * (v - a.get(k, 0.0)) / (tb - ta)
    logs = sorted(log_dir.glob("*.mcap"))
    return StandRun(proc.returncode, out_path.read_text(errors="replace"), per,
                    logs[-1] if logs else None, tb - ta, started_ns)


def startup_s(log: Path, started_ns: int) -> dict[str, float]:
    """Seconds from ``swingstrike run`` to the tracker's first observation of a field, and
    to its first field with a ball found (the balls hang ``balls_hung_after_s`` after the
    simulated stand starts)."""
    first = found = math.nan
    for _t, _lt, m in _messages(log, {topics.OBSERVATIONS}):
        if math.isnan(first):
            first = (m.processed_ns - started_ns) * 1e-9
        if any(b.found for b in m.balls):
            found = (m.processed_ns - started_ns) * 1e-9
            break
    return {"to_first_tracked_field_s": first, "to_first_ball_found_s": found}


# -- reading the run back --------------------------------------------------------------------

def _messages(log: Path, wanted: set[str]):
    from mcap.reader import make_reader

    from swingstrike.msgs import message_class

    with log.open("rb") as f:
        reader = make_reader(f)
        for schema, channel, msg in reader.iter_messages(topics=sorted(wanted)):
            yield channel.topic, msg.log_time, message_class(schema.name).FromString(msg.data)


def _pct(values: list[float]) -> dict[str, float]:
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
    for topic, log_time, m in _messages(log, want):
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
        hops[name] = _pct(lat)
        if name != "tracker->estimator(+recorder)":
            drops[name] = sum(1 for e in prev if e not in b)
        prev = [e for e in prev if e in b]
    e2e = [(obs[e] - e) / 1e3 for e in fields if e in obs]
    return {"fields": len(fields), "drops": drops, "hops_us": hops,
            "exposure_to_observation_us": _pct(e2e), "world_lag_ms": _pct(lag_ms),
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


# -- the stages -------------------------------------------------------------------------------

def _camera_exposure_s() -> float:
    from swingstrike.procs.sim_stand import camera_config

    return camera_config(None).exposure_s


def _field_bytes() -> int:
    from swingstrike.procs.sim_stand import camera_config

    c = camera_config(None)
    return int(c.width_px * c.height_px)


def check_budget(cpu: dict[str, float]) -> list[str]:
    """The budget lines a CPU table (% of one core at 25 fields/s) breaks."""
    over = []
    total = sum(cpu.values())
    if total > BUDGET_PERCENT["total"]:
        over.append(f"total {total:.1f} % > {BUDGET_PERCENT['total']:g} %")
    for name, c in cpu.items():
        limit = BUDGET_PERCENT.get(name, BUDGET_PERCENT["other"])
        if name not in BURSTY and c > limit:
            over.append(f"{name} {c:.1f} % > {limit:g} %")
    return over


def cpu_table(results: dict[str, Any]) -> str:
    """The CPU table as text: one column per field rate, one row per process, then drops,
    per-hop latency beside the zenoh floor, and the world's lag."""
    lines: list[str] = []
    print = lines.append  # noqa: A001 - the table is built line by line
    rates = [k for k in results if k.endswith("Hz")]
    names = sorted({n for r in rates for n in results[r]["cpu_percent"]},
                   key=lambda n: -results[rates[0]]["cpu_percent"].get(n, 0.0))
    head = f"{'% of one core':<34}" + "".join(f"{r:>16}" for r in rates)
    print(head)
    for n in names:
        lim = "" if n in BURSTY else f" (<= {BUDGET_PERCENT.get(n, BUDGET_PERCENT['other']):g})"
        print(f"{n + lim:<34}" + "".join(f"{results[r]['cpu_percent'].get(n, 0.0):>16.1f}"
                                         for r in rates))
    print(f"{'total (<= 50)':<34}" + "".join(f"{results[r]['cpu_total_percent']:>16.1f}"
                                           for r in rates))
    rows = [("fields", lambda r: f"{r['fields']}"),
            ("dropped world->grabber", lambda r: f"{r['drops']['world->grabber']}"),
            ("dropped grabber->tracker", lambda r: f"{r['drops']['grabber->tracker']}"),
            ("inbox drops (heartbeats)", lambda r: f"{sum(r['inbox_drops'].values())}")]
    for hop in ("world->grabber", "grabber->tracker", "tracker->estimator(+recorder)"):  # noqa
        rows.append((f"{hop} p50/p99 us",
                     lambda r, h=hop: f"{r['hops_us'][h]['p50']:.0f}/{r['hops_us'][h]['p99']:.0f}"))
    rows += [("zenoh floor frame shm p50/p99", lambda r: f"{r['floor_frame_shm_us']['p50_us']:.0f}/"
                                                          f"{r['floor_frame_shm_us']['p99_us']:.0f}"),
             ("zenoh floor 8 B p50/p99", lambda r: f"{r['floor_8B_us']['p50_us']:.0f}/"
                                                  f"{r['floor_8B_us']['p99_us']:.0f}"),
             ("exposure->observation p50/p99", lambda r: f"{r['exposure_to_observation_us']['p50']:.0f}/"
                                                        f"{r['exposure_to_observation_us']['p99']:.0f}"),
             ("world lag ms p50/p99/max", lambda r: f"{r['world_lag_ms']['p50']:.2f}/"
                                                   f"{r['world_lag_ms']['p99']:.2f}/"
                                                   f"{r['world_lag_ms']['max']:.2f}"),
             ("startup to first field s (<= 3)",
              lambda r: f"{r['startup']['to_first_tracked_field_s']:.2f}")]
    for label, fn in rows:
        cells = []
        for r in rates:
            try:
                cells.append(fn(results[r]))
            except (KeyError, TypeError):
                cells.append("-")
        print(f"{label:<34}" + "".join(f"{c:>16}" for c in cells))
    return "\n".join(lines)


def measure_budget(rate_hz: float, seconds: float, tmp: Path) -> dict[str, Any]:
    """One run of the default stand at ``rate_hz`` fields/s (recorder on), then the zenoh
    floor at the same rate."""
    from swingstrike.tools.bench.floor import measure

    port = _free_port()
    launch = stand_launch(tmp, port)
    run = run_stand(launch, tmp / f"logs-{rate_hz:g}", seconds=seconds,
                    args=("--set", f"sim_stand.field_rate_hz={rate_hz:g}"))
    if run.log is None:
        raise RuntimeError(f"the stand at {rate_hz:g} fields/s wrote no log:\n{run.output[-3000:]}")
    res: dict[str, Any] = {"rate_hz": rate_hz, "seconds": round(run.seconds, 1),
                           "exit": run.returncode,
                           "cpu_percent": {k: round(v, 2) for k, v in
                                           sorted(run.cpu_percent.items(), key=lambda kv: -kv[1])},
                           "cpu_total_percent": round(sum(run.cpu_percent.values()), 2)}
    res.update(analyse_log(run.log, exposure_s=_camera_exposure_s()))
    res["startup"] = startup_s(run.log, run.started_ns)
    res["inbox_drops"] = heartbeat_drops(run.log)
    count = int(min(max(rate_hz * 4, 100), 2000))
    res["floor_frame_shm_us"] = measure(_field_bytes(), rate_hz, count, shm=True,
                                        hub=f"tcp/127.0.0.1:{_free_port()}")
    res["floor_8B_us"] = measure(8, rate_hz, count, shm=False, hub=f"tcp/127.0.0.1:{_free_port()}")
    return res


def bench_budget(quick: bool = False, rates_hz: tuple[float, ...] = RATES_HZ) -> dict[str, Any]:
    """The CPU table at every rate; 60 s at 25 fields/s (20 s quick), 25 s at the others."""
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="ss-budget-") as tmp:
        for rate in rates_hz:
            secs = (20.0 if quick else 60.0) if rate == 25.0 else (12.0 if quick else 25.0)
            _say(f"{rate:g} fields/s: the whole stand for {secs:g} s ...")
            r = measure_budget(rate, secs, Path(tmp))
            out[f"{rate:g}Hz"] = r
            _say(f"  total {r['cpu_total_percent']:.1f} % of one core, drops "
                 f"{sum(r['drops'].values())}, world lag p99 {r['world_lag_ms']['p99']:.2f} ms")
    if "25Hz" in out:
        over = check_budget(out["25Hz"]["cpu_percent"])
        out["budget_25Hz_met"] = not over
        out["budget_25Hz_over"] = over
    clean = [float(k[:-2]) for k, r in out.items() if k.endswith("Hz")
             and sum(r["drops"].values()) == 0 and r["fields"] > 0]
    out["highest_rate_without_drops_hz"] = max(clean, default=0.0)
    out["table"] = cpu_table(out)
    return out


# -- isolation: the vision loop with the planner's heaviest search beside it ------------------

def planner_burst(seconds: float, cores: list[int]) -> int:
    """Fresh operation-3 plans back to back for ``seconds`` on ``cores`` (the planner's
    heaviest search, the real planner code): the load a busy planner puts on its cores.
    Returns the number of plans searched."""
    from swingstrike.arm.puma560 import Puma560
    from swingstrike.arm.stand_arm import ready_configuration
    from swingstrike.tools.bench.planning import random_models
    from swingstrike.planning.geometry import StandGeometry
    from swingstrike.planning.config import PlannerConfig
    from swingstrike.planning.planner import StrikePlanner

    if cores:
        os.sched_setaffinity(0, [c for c in cores if c in os.sched_getaffinity(0)] or cores)
    arm = Puma560()
    stand = StandGeometry.default()
    planner = StrikePlanner(PlannerConfig(), arm, stand)
    q0 = ready_configuration(arm)
    rng = np.random.default_rng(3)
    n = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        planner.reset()
        planner.plan(random_models(rng, "combo", stand), "combo", 0.0, q0)
        n += 1
    return n


def _tracker_latency_us(log: Path, t_from_ns: int, t_to_ns: int) -> dict[str, float]:
    lat = [(m.processed_ns - m.exposure_ns) / 1e3
           for _t, _lt, m in _messages(log, {topics.OBSERVATIONS})
           if t_from_ns <= m.exposure_ns < t_to_ns]
    return _pct(lat)


def bench_isolation(quick: bool = False) -> dict[str, Any]:
    """Tracker latency (exposure -> observation processed, us) with the planner idle and
    with the planner's heaviest search running on the planner's cores, in one run."""
    from swingstrike.runtime.config import load_launch

    half = 15.0 if quick else 30.0
    with tempfile.TemporaryDirectory(prefix="ss-isolation-") as tmp:
        port = _free_port()
        launch = stand_launch(Path(tmp), port)
        cores = list(load_launch(launch).process("planner").cores)
        marks: dict[str, int] = {}
        burst: list[subprocess.Popen] = []
        start_at = 6.0 + half

        def during(t: float) -> None:
            if t >= 6.0 and "idle" not in marks:
                marks["idle"] = time.monotonic_ns()
            if t >= start_at and not burst:
                marks["busy"] = time.monotonic_ns()
                burst.append(subprocess.Popen(
                    [sys.executable, "-m", "swingstrike.tools.bench.realtime", "planner-burst",
                     str(half), ",".join(map(str, cores))], stdout=subprocess.PIPE, text=True))

        _say(f"the stand for {2 * half + 6:g} s: planner idle, then its heaviest search "
             f"on cores {cores} ...")
        try:
            run = run_stand(launch, Path(tmp) / "logs", seconds=6.0 + 2 * half, during=during)
        finally:
            for p in burst:
                if p.poll() is None:
                    p.kill()
        plans = int((burst[0].communicate(timeout=30)[0] or "0").strip().splitlines()[-1]) \
            if burst else 0
        if run.log is None or "busy" not in marks:
            raise RuntimeError(f"isolation run incomplete:\n{run.output[-3000:]}")
        busy_from = marks["busy"] + int(1e9)
        idle = _tracker_latency_us(run.log, marks["idle"], marks["busy"])
        busy = _tracker_latency_us(run.log, busy_from, busy_from + int((half - 2.0) * 1e9))
    ratio = busy["p99"] / idle["p99"] if idle["p99"] > 0 else math.nan
    _say(f"tracker latency p99: idle {idle['p99']:.0f} us, planner busy {busy['p99']:.0f} us "
         f"(x{ratio:.2f}); {plans} combo searches")
    return {"planner_cores": cores, "combo_searches": plans, "tracker_latency_idle_us": idle,
            "tracker_latency_planner_busy_us": busy, "p99_ratio_busy_to_idle": ratio}


# -- load: a campaign quiet and beside two busy processes ------------------------------------

def campaign(operation: str, trials: int, seed: int, tmp: Path, *,
             busy_processes: int = 0) -> dict[str, Any]:
    """A seeded campaign of ``operation`` on the default stand; ``busy_processes`` spinning
    Python processes at normal priority (any core) run beside it all along."""
    port = _free_port()
    launch = stand_launch(tmp, port)
    summary = tmp / f"summary-{operation}-{busy_processes}.json"
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(busy_processes)]
    try:
        run = run_stand(launch, tmp / f"logs-{operation}-{busy_processes}", seconds=None,
                        args=("--op", operation, "--trials", str(trials), "--seed", str(seed),
                              "--summary", str(summary)))
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    if not summary.exists():
        raise RuntimeError(f"campaign wrote no summary:\n{run.output[-3000:]}")
    s = json.loads(summary.read_text())
    lags = [t["sim_lag_max_s"] * 1e3 for t in s["per_trial"]]
    return {"trials": s["trials"], "successes": s["successes"],
            "success_rate": s["success_rate"], "failures_by_mode": s["failures_by_mode"],
            "trials_world_late": s["trials_world_late"],
            "world_lag_ms": _pct(lags),
            "cpu_percent": {k: round(v, 1) for k, v in run.cpu_percent.items()},
            "cpu_total_percent": round(sum(run.cpu_percent.values()), 1)}


def bench_load(quick: bool = False) -> dict[str, Any]:
    """Operation 1, 20 trials (5 quick), quiet and then beside two busy processes."""
    trials = 5 if quick else 20
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="ss-load-") as tmp:
        for label, hogs in (("quiet", 0), ("two_busy_processes", 2)):
            _say(f"operation 1, {trials} trials, {label.replace('_', ' ')} ...")
            r = campaign("target", trials, 100, Path(tmp), busy_processes=hogs)
            out[label] = r
            _say(f"  {r['successes']}/{r['trials']} succeeded; world lag per trial max "
                 f"{r['world_lag_ms']['max']:.2f} ms; {r['trials_world_late']} trials late")
    q, b = out["quiet"], out["two_busy_processes"]
    out["success_points_lost"] = round(100.0 * (q["success_rate"] - b["success_rate"]), 1)
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["planner-burst"]:
        cores = [int(c) for c in argv[2].split(",") if c] if len(argv) > 2 else []
        print(planner_burst(float(argv[1]), cores), flush=True)
        return 0
    print("usage: python -m swingstrike.tools.bench.realtime planner-burst SECONDS CORES",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
