"""The sequencer's state machine (swingstrike.arm.sequencing.StrikeSequencer), clock in hand.

No bus and no process: every input carries its time, and every setpoint ``step`` gives is
checked again here against the arm's limits.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swingstrike.arm.sequencing import CommittedPlan, StrikeSequencer
from swingstrike.arm.strike_line import CarriedPath
from swingstrike.planning.plan import Plan

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "planning"))
import plan_helpers as helpers  # noqa: E402

PERIOD_S = 0.01
T0_S = 100.0


def _sequencer() -> tuple[StrikeSequencer, list[tuple[str, str]]]:
    logs: list[tuple[str, str]] = []
    seq = StrikeSequencer(helpers.arm(), log=lambda level, text: logs.append((level, text)))
    return seq, logs


def _plan(strike_in_s: float = 1.5, plan_id: int = 1, trial: int = 0,
          carried: bool = True) -> CommittedPlan:
    """The planner's target strike, due ``strike_in_s`` after T0_S + 1 s (when it arrives),
    committed: with its strike line's path (``carried``) or without (an old log's)."""
    planner = helpers.planner()
    plan = planner.plan(helpers.target_case(), "target", 0.0, helpers.q_ready())
    assert isinstance(plan, Plan), plan
    path = planner.commit(plan).path if carried else None
    return CommittedPlan(trial=trial, plan_id=plan_id, q_p0=tuple(plan.q_p0),
                         q_impact=tuple(plan.q_impact), q_p1=tuple(plan.q_p1),
                         strike_time_s=T0_S + 1.0 + max(plan.t_s, strike_in_s),
                         racket_speed_m_s=plan.racket_speed_m_s,
                         path=None if path is None else CarriedPath(
                             tuple(path.s_m), tuple(path.q_samples.ravel())))


def _stream(seq: StrikeSequencer, t_from_s: float, t_to_s: float, *, estimates: bool = True,
            every=None) -> list[tuple[float, list[float], list[float], list[float]]]:
    """Step every PERIOD_S from t_from_s to t_to_s; estimates arrive every 4th step."""
    out = []
    n = int(round((t_to_s - t_from_s) / PERIOD_S))
    for k in range(n):
        now = t_from_s + k * PERIOD_S
        if estimates and k % 4 == 0:
            seq.estimate(now)
        if every is not None:
            every(now)
        sp = seq.step(now)
        if sp is not None:
            out.append((now, *(list(v) for v in sp)))
    return out


def _within_limits(seq: StrikeSequencer, stream) -> None:
    lim = seq.arm.limits
    k = 1.0 + 1e-6
    for _, q, dq, ddq in stream:
        assert np.all(np.asarray(q) >= lim.q_min - 1e-9) and np.all(np.asarray(q) <= lim.q_max + 1e-9)
        assert np.all(np.abs(dq) <= lim.dq_max * k) and np.all(np.abs(ddq) <= lim.ddq_max * k)


def _ready(seq: StrikeSequencer) -> None:
    """The first arm state at the ready pose, and the (empty) return streamed out."""
    seq.arm_state(helpers.q_ready().tolist(), T0_S)
    _stream(seq, T0_S, T0_S + 1.0)
    assert seq.phase == "idle" and seq.trajectory is None


def test_nothing_is_sent_before_the_first_valid_arm_state() -> None:
    seq, _ = _sequencer()
    assert seq.step(T0_S) is None
    with pytest.raises(ValueError, match="6 finite"):
        seq.arm_state([0.0, math.nan, 0.0, 0.0, 0.0, 0.0], T0_S)
    with pytest.raises(ValueError, match="6 finite"):
        seq.arm_state([0.0] * 5, T0_S)
    assert seq.hold is None and seq.step(T0_S) is None


def test_the_first_arm_state_holds_there_and_returns_to_the_ready_pose() -> None:
    seq, _ = _sequencer()
    q0 = helpers.q_ready() + np.array([0.05, -0.03, 0.02, 0.0, 0.01, 0.0])
    seq.arm_state(q0.tolist(), T0_S)
    assert seq.phase == "return"
    first = seq.step(T0_S)
    assert first is not None and np.allclose(first[0], q0, atol=1e-9)
    seq.arm_state((q0 + 0.3).tolist(), T0_S + 0.01)     # later states change nothing
    stream = _stream(seq, T0_S + 0.01, T0_S + 4.0)
    _within_limits(seq, stream)
    assert seq.phase == "idle" and seq.guard.violations == 0
    np.testing.assert_allclose(seq.hold, seq.home, atol=1e-9)
    assert stream[-1][2] == [0.0] * 6                      # holding: at rest


@pytest.mark.parametrize("carried", [True, False], ids=["carried path", "walked"])
def test_a_committed_plan_is_struck_at_its_time_and_the_arm_returns(carried: bool) -> None:
    seq, logs = _sequencer()
    _ready(seq)
    plan = _plan(carried=carried)
    assert seq.plan(plan, T0_S + 1.0) == ""
    assert seq.phase == "wait" and seq.plan_id == 1
    phases = []
    stream = _stream(seq, T0_S + 1.0, plan.strike_time_s + 4.0,
                     every=lambda now: phases.append(seq.phase))
    _within_limits(seq, stream)
    assert seq.guard.violations == 0 and seq.phase == "idle"
    seen = [p for i, p in enumerate(phases) if i == 0 or phases[i - 1] != p]
    assert seen[:4] == ["wait", "to_p0", "hold", "strike"] and "return" in seen
    assert any("executing plan 1" in text for _, text in logs)
    # the racket is at the impact configuration at the strike time (the arm lags the
    # setpoints by the command lead, so the setpoint sent lead_s earlier puts it there)
    t_send = plan.strike_time_s - seq.lead_s
    q_at = min(stream, key=lambda s: abs(s[0] - t_send))[1]
    np.testing.assert_allclose(q_at, plan.q_impact, atol=0.02)
    assert seq.plan(plan, plan.strike_time_s + 5.0) == ""     # the same plan: done once
    assert seq.phase == "idle"


@pytest.mark.parametrize("change, why", [
    ({"q_p0": (0.0, math.nan, 0.0, 0.0, 0.0, 0.0)}, "NaN or malformed"),
    ({"q_impact": (0.0, 0.0, 0.0)}, "NaN or malformed"),
    ({"strike_time_s": math.inf}, "NaN or malformed"),
    ({"q_p1": (0.0, 0.0, 9.0, 0.0, 0.0, 0.0)}, "outside the joint limits"),
    ({"path": CarriedPath((0.0, 0.1), (0.0,) * 12)}, "invalid input: the plan's strike path"),
])
def test_a_bad_plan_is_refused_and_nothing_moves(change: dict, why: str) -> None:
    seq, _ = _sequencer()
    _ready(seq)
    hold = seq.hold.copy()
    assert why in seq.plan(replace(_plan(), **change), T0_S + 1.0)
    assert seq.plans_rejected == 1 and seq.phase == "idle" and seq.motion is None
    stream = _stream(seq, T0_S + 1.0, T0_S + 1.5)
    assert all(q == hold.tolist() and dq == [0.0] * 6 for _, q, dq, _ in stream)


def test_a_plan_while_the_arm_is_still_moving_back_is_refused() -> None:
    seq, _ = _sequencer()
    q0 = helpers.q_ready() + np.array([0.3, -0.2, 0.2, 0.0, 0.1, 0.0])
    seq.arm_state(q0.tolist(), T0_S)
    _stream(seq, T0_S, T0_S + 0.2)
    assert seq.phase == "return"
    assert "still moving back" in seq.plan(_plan(), T0_S + 0.2)


@pytest.mark.parametrize("cause", ["reset", "abort", "other plan", "stale"])
def test_a_withdrawn_or_stale_plan_is_stopped_within_the_limits(cause: str) -> None:
    seq, logs = _sequencer()
    _ready(seq)
    plan = _plan(strike_in_s=2.5)
    assert seq.plan(plan, T0_S + 1.0) == ""
    stop_s = plan.strike_time_s - 1.5

    def interfere(now: float) -> None:
        if abs(now - stop_s) < PERIOD_S / 2:
            if cause in ("reset", "abort"):
                seq.withdraw(cause, now)
            elif cause == "other plan":
                seq.plan(replace(plan, plan_id=2), now)

    # "stale": no estimate after T0_S + 1 s, so the motion stops stale_estimate_s later
    stream = _stream(seq, T0_S + 1.0, plan.strike_time_s + 3.0, every=interfere,
                     estimates=cause != "stale")
    _within_limits(seq, stream)
    assert seq.guard.violations == 0 and seq.phase == "idle" and seq.motion is None
    assert any(level == "warning" and "stopped" in text for level, text in logs), logs
    # the racket never reached the impact: the strike did not happen
    assert min(np.max(np.abs(np.asarray(q) - plan.q_impact)) for _, q, _, _ in stream) > 1e-3


def test_a_setpoint_beyond_the_limits_is_withheld_and_the_arm_held() -> None:
    seq, logs = _sequencer()
    _ready(seq)
    plan = _plan()
    assert seq.plan(plan, T0_S + 1.0) == ""
    _stream(seq, T0_S + 1.0, plan.strike_time_s - 0.6)      # moving towards P0
    assert seq.phase in ("to_p0", "hold", "strike")
    sent = seq.last_sent
    seq.guard._v_rad_s = [1e-9] * 6        # now every moving setpoint is beyond the limit
    assert seq.step(plan.strike_time_s - 0.6) is None
    assert seq.guard.violations >= 1
    assert any(level == "error" and "withheld" in text for level, text in logs)
    # the stop motion is beyond that limit too: the last good setpoint is held
    for k in range(1, 20):
        sp = seq.step(plan.strike_time_s - 0.6 + k * PERIOD_S)
        if sp is not None:
            assert sp[0] == seq.hold.tolist() and sp[1] == [0.0] * 6
    assert seq.phase == "idle" and seq.motion is None
    np.testing.assert_array_equal(seq.hold, sent[0])
