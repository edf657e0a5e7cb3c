"""One process under the supervisor: its record (:class:`Child`), its CPU share, and the
live status table of all of them (:func:`status_table`)."""

from __future__ import annotations

import os
import subprocess
import time
from collections import deque
from dataclasses import dataclass, field

from rich.table import Table
from rich.text import Text

from swingstrike.msgs import Heartbeat
from swingstrike.runtime.config import ProcessConfig
from swingstrike.runtime.restart import RestartBudget

_CLK_TCK = os.sysconf("SC_CLK_TCK")
COLOURS = ("cyan", "green", "magenta", "yellow", "blue", "bright_red", "bright_cyan",
           "bright_green", "bright_magenta")
# the states a process ends in (the run ends when every process is in one)
ENDED = ("exited", "failed", "stopped")
_STATE_STYLES = {"running": "green", "failed": "bold red", "backoff": "yellow",
                 "stalled": "bold red", "killed": "red"}
_COLUMNS = ("process", "state", "pid", "restarts", "rate Hz", "proc p50/p99 us",
            "lat p50/p99 us", "in", "out", "drop", "rej", "CPU %", "status")


def _cpu_ticks(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            parts = f.read().rsplit(b")", 1)[1].split()
        return int(parts[11]) + int(parts[12])
    except (OSError, IndexError, ValueError):
        return None


@dataclass
class Child:
    """One supervised process and its history."""

    cfg: ProcessConfig
    colour: str
    popen: subprocess.Popen | None = None
    state: str = "pending"        # pending running backoff exited failed stopping stopped killed
    restarts: int = 0             # restarts over the whole run (the status table's column)
    budget: RestartBudget | None = None   # the restart rate limit; made from cfg if None
    started_at: float = 0.0
    released: bool = False         # past its start gate (or started without one): it ran
    next_start_at: float = 0.0
    backoff_s: float = 0.0
    exit_code: int | None = None
    heartbeat: Heartbeat | None = None
    heartbeat_at: float = 0.0
    ready: bool = False
    cpu_percent: float = 0.0
    _cpu_prev: tuple[float, int] | None = None
    lines: deque = field(default_factory=lambda: deque(maxlen=50))
    killed: bool = False           # needed SIGKILL at the last stop

    def __post_init__(self) -> None:
        if self.budget is None:
            self.budget = RestartBudget(self.cfg.max_restarts, self.cfg.restart_window_s)

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen else None

    @property
    def alive(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def update_cpu(self) -> None:
        """Its CPU share (% of one core) since the last call, from /proc (0 once it ended)."""
        if not self.alive:
            self.cpu_percent = 0.0
            return
        ticks = _cpu_ticks(self.pid)  # type: ignore[arg-type]
        now = time.monotonic()
        if ticks is None:
            return
        if self._cpu_prev is not None:
            t0, k0 = self._cpu_prev
            self.cpu_percent = 100.0 * (ticks - k0) / _CLK_TCK / max(now - t0, 1e-3)
        self._cpu_prev = (now, ticks)


def status_table(children: list[Child], title: str, now_s: float,
                 heartbeat_timeout_s: float) -> Table:
    """The status table: one row per process, from its last heartbeat; a running one whose
    heartbeat is older than ``heartbeat_timeout_s`` at ``now_s`` shows as "stalled"."""
    t = Table(title=title, expand=False, pad_edge=False)
    for col in _COLUMNS:
        t.add_column(col, justify="left" if col in ("process", "state", "status") else "right")
    for c in children:
        hb = c.heartbeat
        stale = (c.state == "running" and now_s - c.started_at > heartbeat_timeout_s
                 and now_s - c.heartbeat_at > heartbeat_timeout_s)
        state = "stalled" if stale else c.state
        style = _STATE_STYLES.get(state, "")
        row = [Text(c.cfg.name, style=c.colour), Text(state, style=style), str(c.pid or "-"),
               str(c.restarts)]
        if hb is not None:
            row += [f"{hb.loop_rate_hz:.1f}",
                    f"{hb.processing_us.p50:.0f}/{hb.processing_us.p99:.0f}",
                    f"{hb.latency_us.p50:.0f}/{hb.latency_us.p99:.0f}",
                    str(hb.msgs_in), str(hb.msgs_out), str(hb.dropped), str(hb.rejected)]
        else:
            row += ["-"] * 7
        row += [f"{c.cpu_percent:.0f}", hb.status if hb is not None else ""]
        t.add_row(*row)
    return t
