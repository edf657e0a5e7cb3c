"""A campaign's summary: success rate, failures by mode, strike errors, the world's lag.

What the experiment process logs and writes as JSON after its last trial. The simulated
stand reports in every truth message how late its world's outputs went out: the summary
counts the trials with any output later than ``SIM_BEHIND_S`` (5 ms, "trials_world_late"),
the void ones ("trials_void", swingstrike.evaluation.trials.conclude) and gives the worst
lag of the campaign.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swingstrike.evaluation.trials import Trial
from swingstrike.sim import WORLD_LATE_S, WORLD_VOID_S

#: A trial during which the simulated world sent an output this much after its due time (s)
#: did not run in real time: it is void (never a success) and counted in the summary.
SIM_BEHIND_S = WORLD_LATE_S


@dataclass(frozen=True)
class SummaryLine:
    """The summary as one log line, at "error" level when a trial was void."""

    level: str
    text: str


def _stats(v: list[float]) -> dict[str, float] | None:
    if not v:
        return None
    a = np.asarray(v)
    return {"n": len(a), "mean": float(a.mean()), "std": float(a.std()),
            "p50": float(np.median(a)), "max_abs": float(np.abs(a).max())}


def summarize(trials: list[Trial], operation: str, seed: int) -> dict[str, Any]:
    """The summary (the JSON's content) of the concluded trials (those with an outcome)."""
    done = [t for t in trials if t.outcome_s is not None]
    succ = [t for t in done if t.success]
    modes: dict[str, int] = {}
    for t in done:
        if not t.success:
            key = t.failure_mode.split(" (")[0]
            modes[key] = modes.get(key, 0) + 1
    te = [t.strike_time_error_s for t in done if t.strike_time_error_s is not None]
    pe = [t.strike_position_error_m for t in done if t.strike_position_error_m is not None]
    lags = [t.sim_lag_max_s for t in done]
    return {"operation": operation, "trials": len(done), "successes": len(succ),
            "success_rate": len(succ) / len(done) if done else 0.0,
            "failures_by_mode": modes, "seed": seed,
            "trials_world_late": sum(lag > SIM_BEHIND_S for lag in lags),
            "trials_void": sum(t.failure_mode.startswith("void:") for t in done),
            "setpoints_late": sum(t.setpoints_late for t in done),
            "world_lag_max_s": max(lags, default=0.0),
            "strike_time_error_s": _stats(te), "strike_position_error_m": _stats(pe),
            "per_trial": [asdict(t) for t in done]}


def summary_line(s: dict[str, Any]) -> SummaryLine:
    """The summary's log line: successes, failures by mode, the world's lag, void trials."""
    late, void = s["trials_world_late"], s["trials_void"]
    return SummaryLine("error" if void else "info",
                       f"{s['operation']}: {s['successes']}/{s['trials']} succeeded "
                       f"({100 * s['success_rate']:.0f}%); failures {s['failures_by_mode']}; "
                       f"simulated world at worst {s['world_lag_max_s'] * 1e3:.1f} ms behind real "
                       f"time, {late} trial(s) with an output more than "
                       f"{SIM_BEHIND_S * 1e3:.0f} ms late"
                       + (f", {void} trial(s) VOID (world behind by more than "
                          f"{WORLD_VOID_S * 1e3:.0f} ms or a setpoint after its moment)"
                          if void else ""))


def write_summary(path: Path, s: dict[str, Any]) -> None:
    """The summary as indented JSON at ``path`` (its folder made if need be)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(s, indent=2))
