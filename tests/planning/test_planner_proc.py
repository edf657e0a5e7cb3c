"""The planner process without a bus: how it reads the arm states it plans from, and the
committed plan's strike path."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from swingstrike.msgs import ArmState, MotionEstimate
from swingstrike.procs.planner import PlannerProcess
from swingstrike.wire import model_to_msg

from planning import plan_helpers as helpers


class Payload:
    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class Sample:
    key_expr = "ss/arm/state"

    def __init__(self, state: ArmState | bytes, schema: str = "swingstrike.ArmState") -> None:
        self.encoding = f"application/protobuf;{schema}"
        self.payload = Payload(state if isinstance(state, bytes) else state.SerializeToString())


class RingSubscriber:
    """A zenoh subscriber with a ring channel: try_recv gives the oldest sample or None."""

    def __init__(self) -> None:
        self.samples: list[Sample] = []
        self.undeclared = False

    def try_recv(self) -> Sample | None:
        return self.samples.pop(0) if self.samples else None

    def undeclare(self) -> None:
        self.undeclared = True


class FakeNode:
    name = "planner"
    status = ""

    def __init__(self) -> None:
        self.ring = RingSubscriber()
        self.session = type("Session", (), {"declare_subscriber":
                                            lambda _s, key, handler: self.ring})()
        self.handlers: dict[str, Any] = {}
        self.timers: list[tuple[float, Any]] = []
        self.rejections: list[tuple[str, str]] = []
        self.plans: list[Any] = []

    def publisher(self, key: str, cls: type, **_: Any) -> Any:
        node = self
        return type("Pub", (), {"put": lambda _s, msg, t=None: node.plans.append(msg)})()

    def subscribe(self, key: str, cls: type, handler: Any, **_: Any) -> None:
        self.handlers[key] = handler

    def every(self, period_s: float, fn: Any) -> None:
        self.timers.append((period_s, fn))

    def log(self, *_: Any) -> None:
        pass

    def reject(self, where: str, reason: str) -> None:
        self.rejections.append((where, reason))

    def note_processing(self, *_: Any) -> None:
        pass


def _state(q: float, dq: float) -> ArmState:
    return ArmState(q=[q] * 6, dq=[dq] * 6)


@pytest.fixture
def proc() -> tuple[FakeNode, PlannerProcess]:
    node = FakeNode()
    return node, PlannerProcess(node, {"operation": "target"})


def test_the_newest_pose_at_rest_is_taken_from_every_buffered_state(proc: Any) -> None:
    node, planner = proc
    assert [p for p, _ in node.timers] == [0.1]
    node.ring.samples = [Sample(_state(0.1, 0.5)), Sample(_state(0.2, 0.0)),
                         Sample(_state(0.3, 1e-3 / math.sqrt(6) * 0.99)),  # |dq| just below
                         Sample(_state(0.4, 0.2))]                       # moving again
    node.timers[0][1]()
    assert not node.ring.samples
    np.testing.assert_array_equal(planner.q_current, np.full(6, 0.3))


def test_the_first_state_is_taken_even_when_moving(proc: Any) -> None:
    node, planner = proc
    node.ring.samples = [Sample(_state(0.1, 0.5)), Sample(_state(0.2, 0.4))]
    planner.read_arm_states()
    np.testing.assert_array_equal(planner.q_current, np.full(6, 0.1))


def test_invalid_arm_states_are_rejected_and_change_nothing(proc: Any) -> None:
    node, planner = proc
    node.ring.samples = [Sample(_state(0.2, 0.0)), Sample(ArmState(q=[math.nan] * 6)),
                         Sample(ArmState(q=[0.0] * 5)), Sample(b"\xff\xff", ),
                         Sample(_state(0.5, 0.0), schema="swingstrike.Frame")]
    planner.read_arm_states()
    assert len(node.rejections) == 4
    np.testing.assert_array_equal(planner.q_current, np.full(6, 0.2))


def test_a_motion_estimate_reads_the_arm_states_first(proc: Any) -> None:
    node, planner = proc
    node.ring.samples = [Sample(_state(0.2, 0.0))]
    node.handlers["ss/estimator/motion"](MotionEstimate(t_ns=1))
    np.testing.assert_array_equal(planner.q_current, np.full(6, 0.2))
    assert len(node.plans) == 1 and not node.plans[0].feasible     # no models: a refusal
    planner.close()
    assert node.ring.undeclared


def test_only_the_committed_plan_carries_its_strike_path() -> None:
    node = FakeNode()
    planner = PlannerProcess(node, {"operation": "target", "clock": "data"})
    node.ring.samples = [Sample(ArmState(q=helpers.q_ready().tolist(), dq=[0.0] * 6))]

    def estimate(t_ns: int) -> MotionEstimate:
        est = MotionEstimate(t_ns=t_ns)
        for m in helpers.target_case():
            model_to_msg(m, est.models.add())
        return est

    node.handlers["ss/estimator/motion"](estimate(0))
    first = node.plans[-1]
    assert first.feasible and not first.committed and not first.path_s_m   # a re-plan: no walk
    node.handlers["ss/estimator/motion"](estimate(int(first.commit_time_s * 1e9) + 1))
    done = node.plans[-1]
    assert done.feasible and done.committed and done.plan_id == first.plan_id
    assert planner.committed is not None and planner.committed.path is not None
    assert list(done.path_s_m) == planner.committed.path.s_m.tolist()
    assert list(done.path_q_rad) == planner.committed.path.q_samples.ravel().tolist()
    assert list(done.path_q_rad[:6]) == list(done.q_p0)
