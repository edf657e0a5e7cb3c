"""The restart budget is a rate: at most max_restarts restarts within restart_window_s.

Driven with a fake clock: no process is started.
"""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from rich.console import Console

from swingstrike.runtime.config import load_launch
from swingstrike.runtime.restart import RestartBudget, next_backoff_s, wants_restart
from swingstrike.supervisor import Supervisor

from conftest import FAKE_LAUNCH

HOUR_S = 3600.0


def test_budget_allows_max_restarts_within_the_window() -> None:
    budget = RestartBudget(max_restarts=3, window_s=60.0)
    assert [budget.take(t) for t in (0.0, 1.0, 2.0)] == [True, True, True]
    assert not budget.take(3.0)             # a 4th within 60 s of the first
    assert not budget.take(59.9)
    assert budget.in_window(59.9) == 3
    assert budget.take(60.0)                # the first has left the window (0, 60]
    assert not budget.take(60.5)
    assert budget.take(61.0)                # the second has left
    assert budget.in_window(61.0) == 3


def test_budget_refills_so_crashes_spread_over_a_day_are_always_restarted() -> None:
    budget = RestartBudget(max_restarts=5, window_s=60.0)
    assert all(budget.take(k * HOUR_S) for k in range(24))      # one crash an hour, a day long


def test_a_refused_restart_is_not_counted() -> None:
    budget = RestartBudget(max_restarts=1, window_s=10.0)
    assert budget.take(0.0)
    assert not any(budget.take(t) for t in (1.0, 5.0, 9.0))
    assert budget.take(10.0)                # refusals did not extend the window


def test_zero_restarts_never_restarts() -> None:
    budget = RestartBudget(max_restarts=0, window_s=60.0)
    assert not budget.take(0.0) and not budget.take(1e6)


@pytest.mark.parametrize("max_restarts, window_s", [(-1, 60.0), (5, 0.0), (5, float("nan"))])
def test_budget_refuses_nonsense(max_restarts: int, window_s: float) -> None:
    with pytest.raises(ValueError):
        RestartBudget(max_restarts, window_s)


def test_the_policy_and_the_doubling_backoff() -> None:
    assert [wants_restart(p, True) for p in ("always", "on-failure", "never")] == [True, True,
                                                                                   False]
    assert [wants_restart(p, False) for p in ("always", "on-failure", "never")] == [True, False,
                                                                                    False]
    backoff = {"stable_after_s": 10.0, "first_s": 0.2, "max_s": 1.0}
    waits = [0.0]
    for _ in range(5):
        waits.append(next_backoff_s(waits[-1], 1.0, **backoff))
    assert waits[1:] == [0.2, 0.4, 0.8, 1.0, 1.0]
    assert next_backoff_s(1.0, 11.0, **backoff) == 0.2          # after a stable run: afresh


# -- the supervisor's restart decision ------------------------------------------------------
class FakeClock:
    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s


def _supervisor(tmp_path: Path, extra: str) -> tuple[Supervisor, FakeClock, io.StringIO]:
    text = FAKE_LAUNCH.read_text().replace(
        'module = "fakes.fake_consumer"',
        f'module = "fakes.fake_consumer"\n{extra}')
    path = tmp_path / "launch.toml"
    path.write_text(text)
    out = io.StringIO()
    clock = FakeClock()
    sup = Supervisor(load_launch(path), log_dir=tmp_path / "logs", run_id="run",
                     console=Console(file=out, width=200), live=False, clock=clock)
    return sup, clock, out


def _crash_and_restart(sup: Supervisor, name: str, clock: FakeClock, run_s: float) -> str:
    """The child ran ``run_s`` then exited with status 3; the supervisor decides; if it
    restarts, the restart happens (as run() does it, minus the process). Its new state."""
    child = sup._by_name[name]
    child.state, child.started_at = "running", clock.now_s
    clock.now_s += run_s
    sup._on_exit(child, 3)
    if child.state == "backoff":
        clock.now_s = max(clock.now_s, child.next_start_at)
        child.restarts += 1
    return child.state


def test_a_crash_now_and_then_is_restarted_all_day(tmp_path: Path) -> None:
    sup, clock, out = _supervisor(tmp_path, "max_restarts = 5\nrestart_window_s = 60.0")
    states = [_crash_and_restart(sup, "consumer", clock, run_s=2 * HOUR_S) for _ in range(12)]
    assert states == ["backoff"] * 12
    assert sup._by_name["consumer"].restarts == 12         # the status table's total
    assert sup._stop_reason is None
    assert "restart 1 of at most 5 within 60 s" in out.getvalue()


def test_crashing_faster_than_the_window_allows_fails_the_process(tmp_path: Path) -> None:
    sup, clock, out = _supervisor(tmp_path, "max_restarts = 5\nrestart_window_s = 60.0")
    states = [_crash_and_restart(sup, "consumer", clock, run_s=1.0) for _ in range(6)]
    assert states == ["backoff"] * 5 + ["failed"]
    assert sup._stop_reason is not None
    assert sup._failed_required == ("consumer exited with status 3 after 5 restarts "
                                    "(5 restarts within 60 s is its limit)")


def test_the_budget_refills_after_a_quiet_window(tmp_path: Path) -> None:
    sup, clock, _ = _supervisor(tmp_path, "max_restarts = 2\nrestart_window_s = 10.0")
    assert [_crash_and_restart(sup, "consumer", clock, run_s=1.0) for _ in range(2)] == \
        ["backoff"] * 2
    clock.now_s += 10.0                                       # quiet for a window
    assert _crash_and_restart(sup, "consumer", clock, run_s=1.0) == "backoff"
    assert sup._by_name["consumer"].restarts == 3


def test_never_restart_and_clean_exits_are_unchanged(tmp_path: Path) -> None:
    sup, clock, _ = _supervisor(tmp_path, 'restart = "never"\nrequired = false')
    assert _crash_and_restart(sup, "consumer", clock, run_s=1.0) == "failed"
    assert sup._stop_reason is None                           # not required
