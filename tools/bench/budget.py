"""The ``budget`` bench stage: the whole stand's CPU per process, drops, latency and lag per rate.

At 25, 100, 250, 500 and 1000 fields/s, each process's CPU (% of one core, user + sys from
/proc, startup left out), the total, field drops per hop, per-hop latency p50/p99 beside
the raw zenoh floor measured at the same rate in the same run, and the simulated world's
lag behind the clock (p50/p99/max), all read back from the run's MCAP.

Budgets (ARCHITECTURE.md, "CPU budget and cores"), % of one core at 25 fields/s: the whole
stand <= 50, the simulated stand <= 15, the recorder <= 8, every other process <= 5.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from swingstrike.tools.bench.loop import _free_port
from swingstrike.tools.bench.run_log import analyse_log, heartbeat_drops, startup_s
from swingstrike.tools.bench.stand_run import run_stand, say, stand_launch

#: % of one core at 25 fields/s (ARCHITECTURE.md); "other" is every process not named.
BUDGET_PERCENT = {"total": 50.0, "sim_stand": 15.0, "recorder": 8.0, "other": 5.0}
RATES_HZ = (25.0, 100.0, 250.0, 500.0, 1000.0)
#: Processes the budget does not bind while they burst (the planner while it plans).
BURSTY = ("planner",)


def _camera_exposure_s() -> float:
    from swingstrike.sim.stand_file import camera_config

    return camera_config(None).exposure_s


def _field_bytes() -> int:
    from swingstrike.sim.stand_file import camera_config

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
            say(f"{rate:g} fields/s: the whole stand for {secs:g} s ...")
            r = measure_budget(rate, secs, Path(tmp))
            out[f"{rate:g}Hz"] = r
            say(f"  total {r['cpu_total_percent']:.1f} % of one core, drops "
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
