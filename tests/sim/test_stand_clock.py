"""The simulated world on the machine's clock: its step grid, how many steps it merges
after a tick (late or not), and how its lag behind real time is told."""

from __future__ import annotations

import pytest

from sim.sim_helpers import plate, swinging_world
from swingstrike.sim import WORLD_LATE_S
from swingstrike.sim.clock import (
    COARSE_STEPS,
    CONTACT_CHECK_AHEAD,
    LATE_STATUS_HOLD_S,
    LagMonitor,
    StepBatcher,
    on_step_grid,
    steps_until,
)
from swingstrike.sim.config import load_stand_config

DT = 0.001
CFG = load_stand_config()


def test_an_instant_is_reached_at_the_first_physics_step_at_or_after_it() -> None:
    assert on_step_grid(10.0, 10.0025, DT) == pytest.approx(10.003)
    assert on_step_grid(10.0, 10.003, DT) == pytest.approx(10.003)     # on the grid itself
    assert on_step_grid(10.0, 9.5, DT) == 10.0                         # already passed: now


def test_steps_never_pass_now_nor_the_next_due_instant() -> None:
    far = [20.0]
    assert steps_until(10.0, 10.0035, DT, far) == 3                    # up to now
    assert steps_until(10.0, 10.1, DT, far) == COARSE_STEPS            # merged, at most 5
    assert steps_until(10.0, 10.1, DT, [10.002, 20.0]) == 2            # stops at a field end
    assert steps_until(10.0, 10.1, DT, [10.0001]) == 1                 # at least one to reach it
    assert steps_until(10.0, 10.1, DT, [9.0, 10.0]) == COARSE_STEPS    # past instants: ignored


def test_after_a_late_tick_the_world_catches_up_in_merged_steps_on_the_grid() -> None:
    # the tick came 40 ms late: the world is 40 steps behind, and catches up five at a
    # time, except where an output is due (every 10 ms here), which it reaches exactly
    t, now, due = 10.0, 10.040, 10.010
    taken = []
    while t + DT <= now + 1e-12:
        k = steps_until(t, now, DT, [due])
        taken.append(k)
        t += k * DT
        if t >= due - 1e-9:
            due += 0.010
    assert sum(taken) == 40 and max(taken) == COARSE_STEPS
    assert t == pytest.approx(now)


def test_a_world_far_from_any_contact_merges_steps_and_trusts_one_check_while_still() -> None:
    world = swinging_world(CFG, (0.02, 0.0))
    calls = []
    original = world.contact_free_for

    def counted(h_s, racket=None):
        calls.append(h_s)
        return original(h_s, racket)

    world.contact_free_for = counted   # type: ignore[method-assign]
    batcher = StepBatcher(DT)
    now = world.t_s + 1.0
    assert batcher.steps_to_take(world, now, [now], None, motion_count=0) == COARSE_STEPS
    assert calls == [pytest.approx(CONTACT_CHECK_AHEAD * DT)]
    world.step(COARSE_STEPS * DT)
    assert batcher.steps_to_take(world, now, [now], None, motion_count=0) == COARSE_STEPS
    assert len(calls) == 1              # the arm did not move: the first check still covers it
    assert batcher.steps_to_take(world, now, [now], None, motion_count=1) == COARSE_STEPS
    assert len(calls) == 2              # it moved: checked again
    batcher.forget()                    # a new trial
    batcher.steps_to_take(world, now, [now], None, motion_count=1)
    assert len(calls) == 3


def test_near_a_contact_the_world_keeps_its_single_steps() -> None:
    world = swinging_world(CFG, (0.0, 0.0))
    x, y, z = world.ball_position(0)
    racket = plate((x, y - CFG.balls[0].radius_m - 0.01, z), (0.0, 1.0, 0.0), (0.0, 0.0, 0.0))
    batcher = StepBatcher(DT)
    now = world.t_s + 1.0
    assert batcher.steps_to_take(world, now, [now], None, motion_count=0) == COARSE_STEPS
    assert batcher.steps_to_take(world, now, [now], racket, motion_count=1) == 1


class _Host:
    def __init__(self) -> None:
        self.status = "ok"
        self.logs: list[tuple[str, str]] = []
        self.latencies_us: list[float] = []

    def log(self, level: str, text: str) -> None:
        self.logs.append((level, text))

    def note_latency(self, latency_us: float) -> None:
        self.latencies_us.append(latency_us)


def test_a_late_output_is_counted_told_once_a_second_and_held_in_the_status() -> None:
    host, clock = _Host(), [100.0]
    lag = LagMonitor(host, lambda: clock[0])
    lag.note(due_s=100.0, hung_at_s=99.0)                 # on time
    assert host.latencies_us == [0.0] and lag.late_outputs == 0 and host.status == "ok"
    clock[0] = 100.020
    lag.note(due_s=100.0, hung_at_s=99.0)                 # 20 ms late, balls hung
    assert lag.late_outputs == 1 and host.status == "world behind real time (20 ms)"
    assert [level for level, _ in host.logs] == ["error"]
    lag.note(due_s=100.0, hung_at_s=99.0)                 # again within the second: not told
    assert lag.late_outputs == 2 and len(host.logs) == 1
    assert lag.take_since_truth_s() == pytest.approx(0.020)
    assert lag.take_since_truth_s() == 0.0                # starts anew after a truth message
    clock[0] += LATE_STATUS_HOLD_S / 2
    lag.clear_status_if_over()
    assert host.status.startswith("world behind")
    clock[0] += LATE_STATUS_HOLD_S
    lag.clear_status_if_over()
    assert host.status == "ok"


def test_a_late_output_before_the_balls_are_hung_is_a_warning() -> None:
    host = _Host()
    lag = LagMonitor(host, lambda: 10.0 + 2 * WORLD_LATE_S)
    lag.note(due_s=10.0, hung_at_s=11.0)
    assert host.logs[0][0] == "warning" and "while the stand starts" in host.logs[0][1]
