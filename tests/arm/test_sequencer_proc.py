"""The arm sequencer process without a bus: its limit guard and the setpoints it streams.

A fake node and a fake clock drive ``swingstrike.procs.sequencer.Sequencer`` (its
``StrikeSequencer`` logic from swingstrike.arm.sequencing) tick by tick; every published
setpoint is compared exactly with what the motion it executes gives.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swingstrike.msgs import ArmSetpoint, ArmState, ExperimentCommand, MotionEstimate
from swingstrike.planning.plan import Plan
from swingstrike.procs import sequencer as seq_mod
from swingstrike.planning.plan_message import plan_msg
from swingstrike.arm.sequencing import LimitGuard
from swingstrike.procs.sequencer import Sequencer

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "planning"))
import plan_helpers as helpers  # noqa: E402

PERIOD_S = 0.01


class FakeClock:
    """Stands in for the ``time`` module of the sequencer: monotonic time set by the test."""

    def __init__(self, t_s: float) -> None:
        self.t_s = t_s

    def monotonic(self) -> float:
        return self.t_s

    def monotonic_ns(self) -> int:
        return int(round(self.t_s * 1e9))


class FakePublisher:
    def __init__(self) -> None:
        self.payloads: list[bytes] = []

    def put(self, msg: Any, data_time_ns: int | None = None) -> None:
        self.payloads.append(msg.SerializeToString())

    def put_bytes(self, payload: bytes, data_time_ns: int | None = None) -> None:
        self.payloads.append(bytes(payload))


class FakeSubscriber:
    def __init__(self, callback: Any) -> None:
        self.callback = callback
        self.undeclared = False

    def undeclare(self) -> None:
        self.undeclared = True


class FakeSession:
    def __init__(self) -> None:
        self.subscribers: dict[str, FakeSubscriber] = {}

    def declare_subscriber(self, key: str, callback: Any) -> FakeSubscriber:
        self.subscribers[key] = FakeSubscriber(callback)
        return self.subscribers[key]


class FakeNode:
    name = "sequencer"
    status = ""

    def __init__(self) -> None:
        self.session = FakeSession()
        self.publishers: dict[str, FakePublisher] = {}
        self.handlers: dict[str, Any] = {}
        self.logs: list[tuple[str, str]] = []
        self.rejections: list[tuple[str, str]] = []

    def publisher(self, key: str, cls: type, **_: Any) -> FakePublisher:
        return self.publishers.setdefault(key, FakePublisher())

    def subscribe(self, key: str, cls: type, handler: Any, **_: Any) -> None:
        self.handlers[key] = handler

    def every(self, period_s: float, fn: Any) -> None:
        pass

    def log(self, level: str, text: str) -> None:
        self.logs.append((level, text))

    def reject(self, where: str, reason: str) -> None:
        self.rejections.append((where, reason))

    def note_processing(self, *_: Any) -> None:
        pass


class Sample:
    """A zenoh sample of a message, as far as ``swingstrike.runtime.bus.decode`` looks."""

    def __init__(self, msg: Any, key: str) -> None:
        payload = msg.SerializeToString()
        self.encoding = f"application/protobuf;{msg.DESCRIPTOR.full_name}"
        self.key_expr = key
        self.payload = type("Payload", (), {"to_bytes": lambda _self: payload})()


def ArmSample(state: ArmState) -> Sample:  # noqa: N802 - reads as the sample it builds
    return Sample(state, "ss/arm/state")


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> FakeClock:
    fake = FakeClock(100.0)
    monkeypatch.setattr(seq_mod, "time", fake)
    return fake


def _setpoints(node: FakeNode) -> list[ArmSetpoint]:
    out = []
    for payload in node.publishers["ss/arm/setpoint"].payloads:
        sp = ArmSetpoint()
        sp.ParseFromString(payload)
        out.append(sp)
    return out


def _expected(seq: Sequencer, now_s: float) -> tuple[list[float], list[float], list[float]] | None:
    """What the sequencer should send at now_s, from the motion it executes (read before
    the tick); None at the tick that ends a strike (the return it starts is checked from
    the next tick on)."""
    t_arm = now_s + seq.logic.lead_s
    if seq.logic.motion is not None:
        if seq.logic.motion.phase(t_arm) == "done":
            return None
        q, dq, ddq = seq.logic.motion.setpoint(now_s)
    elif seq.logic.trajectory is not None and seq.logic.motion is None:
        q, dq, ddq = seq.logic.trajectory.sample(t_arm)
        if t_arm >= seq.logic.trajectory.t_end_s:
            dq, ddq = np.zeros(6), np.zeros(6)
    else:
        assert seq.logic.hold is not None
        q, dq, ddq = seq.logic.hold, np.zeros(6), np.zeros(6)
    return q.tolist(), dq.tolist(), ddq.tolist()


# -- the limit guard ---------------------------------------------------------------------------
def test_the_guard_names_what_is_wrong() -> None:
    guard = LimitGuard(helpers.arm())
    q = helpers.q_ready()
    z = np.zeros(6)
    assert guard.check(0.0, q, z, z) == ""
    assert guard.check(0.0, q[:5], z, z) == "q is not 6 finite numbers"
    assert guard.check(0.0, q, [0.0, math.nan, 0, 0, 0, 0], z) == "dq is not 6 finite numbers"
    assert guard.check(0.0, q, z, np.full(6, np.inf)) == "ddq is not 6 finite numbers"
    high = q.copy()
    high[2] = guard.q_max[2] + 1e-6
    assert guard.check(0.0, high, z, z) == "position outside the joint limits"
    assert guard.check(0.0, q, guard.v * 1.001, z) == "velocity beyond the limit"
    assert guard.check(0.0, q, z, -guard.a * 1.001) == "acceleration beyond the limit"
    guard.accept(0.0, z)
    jump = np.zeros(6)
    jump[0] = guard.j[0] * 1.5 * PERIOD_S * 1.01
    assert guard.check(PERIOD_S, q, z, jump) == "jerk beyond the limit"
    jump[0] = guard.j[0] * 1.5 * PERIOD_S * 0.99
    assert guard.check(PERIOD_S, q, z, jump) == ""


def test_a_repeated_setpoint_passes_and_a_changed_one_is_checked_again() -> None:
    guard = LimitGuard(helpers.arm())
    q = helpers.q_ready().tolist()
    z = [0.0] * 6
    acc = [0.0] * 6
    acc[1] = float(guard.a[1]) * 0.5
    assert guard.check(0.0, q, z, acc) == ""
    guard.accept(0.0, acc)
    assert guard.check(1.0, q, z, acc) == ""           # the same setpoint again: still fine
    guard.accept(1.0, acc)
    assert guard.check(1.001, q, z, z) == "jerk beyond the limit"   # ddq dropped at once
    nan = list(q)
    nan[0] = math.nan
    assert guard.check(2.0, nan, z, acc) == "q is not 6 finite numbers"


# -- the streaming ----------------------------------------------------------------------------
def _run(clock: FakeClock, *, until_s: float, plan: Any = None, plan_at_s: float = math.inf,
         reset_at_s: float = math.inf, estimates_until_s: float = math.inf,
         q_start: np.ndarray | None = None) -> tuple[FakeNode, Sequencer, list[tuple]]:
    node = FakeNode()
    seq = Sequencer(node, {})
    q0 = helpers.q_ready() + np.array([0.05, -0.03, 0.02, 0.0, 0.01, 0.0]) if q_start is None \
        else q_start
    arm_sub = node.session.subscribers["ss/arm/state"]
    clock.t_s = 100.0
    arm_sub.callback(ArmSample(ArmState(q=[math.nan] * 6)))
    seq.tick()                                        # an invalid state: rejected, no setpoint
    assert node.rejections and not arm_sub.undeclared
    clock.t_s = 100.0037
    arm_sub.callback(ArmSample(ArmState(q=q0.tolist(), dq=[0.0] * 6)))
    expected: list[tuple] = []
    k = 1
    while clock.t_s < until_s:
        now = 100.0 + k * PERIOD_S
        clock.t_s = now - 0.005
        if now < estimates_until_s and k % 4 == 0:
            node.session.subscribers["ss/estimator/motion"].callback(
                Sample(MotionEstimate(t_ns=clock.monotonic_ns()), "ss/estimator/motion"))
        if abs(now - plan_at_s) < PERIOD_S / 2:
            node.handlers["ss/planner/plan"](plan)
        if abs(now - reset_at_s) < PERIOD_S / 2:
            node.handlers["ss/experiment/command"](ExperimentCommand(action="reset", trial=1))
        clock.t_s = now
        want = _expected(seq, now) if seq.logic.hold is not None and seq.logic.phase != "stopping" else None
        expected.append((now, *(want or (None, None, None))))
        seq.tick()
        k += 1
    return node, seq, expected


def _check_stream(node: FakeNode, expected: list[tuple], *, until_phase_s: float) -> None:
    sent = _setpoints(node)
    assert [sp.seq for sp in sent] == list(range(len(sent)))
    by_time = {sp.t_ns: sp for sp in sent}
    checked = 0
    for now, q, dq, ddq in expected:
        sp = by_time[int(round(now * 1e9))]
        if q is None or now > until_phase_s:
            continue
        assert list(sp.q) == q and list(sp.dq) == dq and list(sp.ddq) == ddq, now
        fresh = ArmSetpoint(t_ns=sp.t_ns, seq=sp.seq, plan_id=sp.plan_id, q=q, dq=dq, ddq=ddq)
        assert fresh.SerializeToString() == sp.SerializeToString()
        checked += 1
    assert checked > 100


def test_the_first_arm_state_starts_the_return_and_ends_the_subscription(clock: FakeClock) -> None:
    node, seq, expected = _run(clock, until_s=103.0)
    assert node.session.subscribers["ss/arm/state"].undeclared
    assert seq.logic.trajectory is None and seq.logic.phase == "idle"
    # the return was planned from the state's arrival (100.0037 s), not from the next tick
    first = _setpoints(node)[0]
    assert first.t_ns == int(round(100.01 * 1e9))
    _check_stream(node, expected, until_phase_s=math.inf)
    np.testing.assert_array_equal(seq.logic.hold, helpers.q_ready())


def test_a_malformed_estimate_is_rejected_and_does_not_count(clock: FakeClock) -> None:
    node = FakeNode()
    seq = Sequencer(node, {})
    estimates = node.session.subscribers["ss/estimator/motion"]
    clock.t_s = 5.0
    estimates.callback(Sample(ArmState(), "ss/estimator/motion"))
    seq.tick()
    assert seq.logic.last_estimate_s == -math.inf and len(node.rejections) == 1
    estimates.callback(Sample(MotionEstimate(t_ns=1), "ss/estimator/motion"))
    clock.t_s = 5.004
    seq.tick()
    assert seq.logic.last_estimate_s == 5.0               # when it arrived, not when it was seen
    seq.close()
    assert estimates.undeclared and node.session.subscribers["ss/arm/state"].undeclared


def _target_plan() -> Any:
    plan = helpers.planner().plan(helpers.target_case(), "target", 0.0, helpers.q_ready())
    assert isinstance(plan, Plan), plan
    return plan


def _streamed(clock: FakeClock, plan: Plan) -> tuple[FakeNode, Sequencer, list[tuple]]:
    t0 = 100.0 + 1.0                                  # the plan arrives 1 s in
    msg = plan_msg(plan, 0, True, 1.0, 0)
    msg.strike_time_s = plan.t_s + t0
    return _run(clock, until_s=msg.strike_time_s + 4.0, plan=msg, plan_at_s=t0,
                q_start=helpers.q_ready())


@pytest.mark.parametrize("carried", [False, True], ids=["walked", "carried"])
def test_a_strike_is_streamed_as_planned(clock: FakeClock, carried: bool) -> None:
    plan = _target_plan()
    if carried:
        plan = helpers.planner().commit(plan)          # the strike line's path in the plan
        assert plan.path is not None
    node, seq, expected = _streamed(clock, plan)
    assert any("executing plan" in text for _, text in node.logs), node.logs
    assert not any(level == "warning" for level, _ in node.logs), node.logs
    assert seq.logic.phase == "idle" and seq.logic.motion is None and seq.logic.guard.violations == 0
    _check_stream(node, expected, until_phase_s=math.inf)


def test_the_carried_path_streams_the_setpoints_of_the_walked_one(clock: FakeClock) -> None:
    plan = _target_plan()
    walked, _, _ = _streamed(clock, plan)
    carried, _, _ = _streamed(clock, helpers.planner().commit(plan))
    sent = [[sp.SerializeToString() for sp in _setpoints(n)] for n in (walked, carried)]
    assert len(sent[0]) > 500 and sent[0] == sent[1]


@pytest.mark.parametrize("cause", ["reset", "stale"])
def test_an_aborted_strike_stops_within_the_limits(clock: FakeClock, cause: str) -> None:
    plan = _target_plan()
    t0 = 101.0
    msg = plan_msg(plan, 0, True, 1.0, 0)
    msg.strike_time_s = plan.t_s + t0
    stop_s = msg.strike_time_s - 1.5
    node, seq, expected = _run(clock, until_s=msg.strike_time_s + 3.0, plan=msg, plan_at_s=t0,
                               q_start=helpers.q_ready(),
                               reset_at_s=stop_s if cause == "reset" else math.inf,
                               estimates_until_s=stop_s if cause == "stale" else math.inf)
    want = "plan withdrawn (reset)" if cause == "reset" else "motion estimate stale"
    assert any(want in text for _, text in node.logs), node.logs
    assert seq.logic.guard.violations == 0 and seq.logic.phase == "idle"
    _check_stream(node, expected, until_phase_s=stop_s - 0.1)
