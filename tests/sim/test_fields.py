"""When the simulated stand's outputs fall due, and when a render is put off."""

from __future__ import annotations

import pytest

from swingstrike.sim.fields import RENDER_GUARD_MIN_S, RENDER_MARGIN, OutputSchedule, RenderGuard


def _schedule() -> OutputSchedule:
    return OutputSchedule(field_period_s=0.04, exposure_s=0.004, arm_period_s=0.01,
                          truth_period_s=0.04, dt_s=0.001)


def test_the_first_field_is_at_the_next_multiple_of_the_period_the_rest_a_step_later() -> None:
    s = _schedule()
    s.start(100.013)
    assert s.next_field_s == pytest.approx(100.04)
    assert s.field_end_s() == pytest.approx(100.042)         # complete half an exposure later
    assert s.next_arm_s == pytest.approx(100.014) and s.next_truth_s == pytest.approx(100.014)
    assert s.next_instants_s(None) == [s.field_end_s(), s.next_arm_s, s.next_truth_s]
    assert s.next_instants_s(100.5) == [s.field_end_s(), s.next_arm_s, s.next_truth_s, 100.5]


def test_each_output_is_due_once_then_one_period_later() -> None:
    s = _schedule()
    s.start(100.0)
    assert not s.arm_state_due(100.0)
    assert s.arm_state_due(100.001 - 1e-10)                  # within the grid's tolerance
    assert not s.arm_state_due(100.001)
    assert s.next_arm_s == pytest.approx(100.011)
    assert s.truth_due(100.001) and s.next_truth_s == pytest.approx(100.041)
    s.field_rendered()
    assert s.next_field_s == pytest.approx(100.04)


def test_the_render_guard_is_the_80th_percentile_of_recent_renders_with_a_margin() -> None:
    g = RenderGuard()
    assert g.guard_s() == RENDER_GUARD_MIN_S
    for ms in (1, 2, 3, 4, 5, 6, 7, 8, 9, 100):               # one stalled render
        g.note(ms * 1e-3)
    assert g.guard_s() == pytest.approx(RENDER_MARGIN * 0.008 + RENDER_GUARD_MIN_S)


def test_a_render_waits_for_an_output_due_before_it_would_end() -> None:
    g = RenderGuard()
    g.note(0.002)
    guard = g.guard_s()                                       # 3.5 ms
    now = 10.0
    assert g.should_wait(now, own_due_s=now + 0.010, next_due_s=now + guard / 2)
    assert not g.should_wait(now, own_due_s=now + 0.010, next_due_s=None)
    assert not g.should_wait(now, own_due_s=now + 0.010, next_due_s=now + 2 * guard)
    # its own output is as close: it renders now
    assert not g.should_wait(now, own_due_s=now + guard / 2, next_due_s=now + guard / 4)
