"""Real time on this machine: what the whole stand costs, and whether the world keeps time.

Three bench stages, each running the real stand (every process of launch.toml, recorder
on) under the supervisor (swingstrike.tools.bench.stand_run) and reading its log back
(swingstrike.tools.bench.run_log):

- ``budget`` (swingstrike.tools.bench.budget): at 25 to 1000 fields/s, each process's CPU,
  drops and latency per hop beside the zenoh floor, and the simulated world's lag.
- ``isolation``: the tracker's latency with the planner idle, then with the planner's
  heaviest search (fresh operation-3 plans, back to back) running on the planner's cores:
  the vision loop must not notice.
- ``load``: a campaign of operation 1 quiet, then the same campaign with two busy processes
  at normal priority that the stage starts and stops itself: success and the world's lag.

``python -m swingstrike.tools.bench.realtime planner-burst SECONDS CORES`` is the isolation
stage's load, run as its own process.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from swingstrike.tools.bench.loop import _free_port
from swingstrike.tools.bench.run_log import percentiles, tracker_latency_us
from swingstrike.tools.bench.stand_run import run_stand, say, stand_launch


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

        say(f"the stand for {2 * half + 6:g} s: planner idle, then its heaviest search "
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
        idle = tracker_latency_us(run.log, marks["idle"], marks["busy"])
        busy = tracker_latency_us(run.log, busy_from, busy_from + int((half - 2.0) * 1e9))
    ratio = busy["p99"] / idle["p99"] if idle["p99"] > 0 else math.nan
    say(f"tracker latency p99: idle {idle['p99']:.0f} us, planner busy {busy['p99']:.0f} us "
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
            "world_lag_ms": percentiles(lags),
            "cpu_percent": {k: round(v, 1) for k, v in run.cpu_percent.items()},
            "cpu_total_percent": round(sum(run.cpu_percent.values()), 1)}


def bench_load(quick: bool = False) -> dict[str, Any]:
    """Operation 1, 20 trials (5 quick), quiet and then beside two busy processes."""
    trials = 5 if quick else 20
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="ss-load-") as tmp:
        for label, hogs in (("quiet", 0), ("two_busy_processes", 2)):
            say(f"operation 1, {trials} trials, {label.replace('_', ' ')} ...")
            r = campaign("target", trials, 100, Path(tmp), busy_processes=hogs)
            out[label] = r
            say(f"  {r['successes']}/{r['trials']} succeeded; world lag per trial max "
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
