"""A supervised process's record and the status table (swingstrike.runtime.supervised),
without starting any process."""

from __future__ import annotations

import io

from rich.console import Console

from swingstrike.msgs import Heartbeat
from swingstrike.runtime.config import ProcessConfig
from swingstrike.runtime.supervised import Child, status_table


def _render(children: list[Child], now_s: float) -> str:
    out = io.StringIO()
    Console(file=out, width=200, color_system=None).print(
        status_table(children, "swingstrike run-1", now_s, heartbeat_timeout_s=3.0))
    return out.getvalue()


def test_rows_show_heartbeats_and_stalled_processes() -> None:
    fresh = Child(ProcessConfig(name="tracker", module="x"), "cyan", state="running",
                  started_at=0.0, heartbeat_at=9.0, restarts=2)
    hb = Heartbeat(process="tracker", loop_rate_hz=25.04, msgs_in=7, status="ok")
    hb.processing_us.p50, hb.processing_us.p99 = 1200.4, 3400.6
    fresh.heartbeat = hb
    stale = Child(ProcessConfig(name="planner", module="x"), "green", state="running",
                  started_at=0.0, heartbeat_at=1.0)
    waiting = Child(ProcessConfig(name="scene", module="x"), "blue")
    text = _render([fresh, stale, waiting], now_s=10.0)
    assert "swingstrike run-1" in text
    cells = [[c.strip() for c in line.split("│")[1:-1]] for line in text.splitlines()
             if line.startswith("│")]
    rows = {row[0]: row for row in cells}
    assert rows["tracker"][:8] == ["tracker", "running", "-", "2", "25.0", "1200/3401", "0/0",
                                   "7"]
    assert rows["tracker"][-1] == "ok"
    assert rows["planner"][1] == "stalled" and rows["planner"][4] == "-"
    assert rows["scene"][1] == "pending"


def test_a_child_gets_its_restart_budget_from_its_config_and_no_cpu_once_ended() -> None:
    child = Child(ProcessConfig(name="estimator", module="x", max_restarts=2,
                                restart_window_s=7.0), "cyan")
    assert child.budget is not None
    assert (child.budget.max_restarts, child.budget.window_s) == (2, 7.0)
    assert child.pid is None and not child.alive
    child.cpu_percent = 50.0
    child.update_cpu()
    assert child.cpu_percent == 0.0
