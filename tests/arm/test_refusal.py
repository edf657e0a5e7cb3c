"""One refusal type: its reason texts (they reach the wire) and the IK failures it is made of."""

from __future__ import annotations

import pytest

from swingstrike.arm.puma560 import IkFailure, IkFailureReason
from swingstrike.refusal import Refusal, RefusalReason

# Published in StrikePlan.refusal, the sequencer's events, logs and summaries: never change.
WIRE_TEXTS = {
    "NO_MODEL": "no model", "NAN_MODEL": "NaN in model", "ABSURD_MODEL": "model out of range",
    "STALE_MODEL": "model too old", "UNCERTAIN": "model too uncertain",
    "INVALID_INPUT": "invalid input", "UNKNOWN_OPERATION": "unknown operation",
    "NO_TARGET": "no target for this operation", "NO_ROOT": "no feasible root within horizon",
    "UNREACHABLE": "unreachable", "JOINT_LIMIT": "joint limit", "SINGULAR": "singular",
    "TOO_FAST": "racket speed beyond the arm's limits",
    "HEIGHTS": "balls at different heights", "RACKET_IN_PATH": "racket in the ball's path",
    "TOO_LATE": "too late", "TOO_SLOW": "racket speed so low the strike takes too long",
    "LINE_UNREACHABLE": "strike line unreachable",
    "INCONSISTENT": "inconsistent configurations", "STALE_STATE": "stale start state",
    "TRAJECTORY": "trajectory generation failed",
}


def test_the_reason_texts_are_the_wire_texts() -> None:
    assert {r.name: r.value for r in RefusalReason} == WIRE_TEXTS
    assert RefusalReason.TOO_LATE == "too late"           # a str enum: compares to its text
    assert not Refusal(RefusalReason.TOO_LATE, "")       # false in a boolean context
    assert Refusal(RefusalReason.NO_ROOT, "none").candidates == ()


@pytest.mark.parametrize(("ik", "planner", "arm"), [
    (IkFailureReason.UNREACHABLE, RefusalReason.UNREACHABLE, RefusalReason.LINE_UNREACHABLE),
    (IkFailureReason.NOT_CONVERGED, RefusalReason.UNREACHABLE, RefusalReason.LINE_UNREACHABLE),
    (IkFailureReason.JOINT_LIMIT, RefusalReason.JOINT_LIMIT, RefusalReason.JOINT_LIMIT),
    (IkFailureReason.SINGULAR, RefusalReason.SINGULAR, RefusalReason.SINGULAR),
    (IkFailureReason.INVALID_INPUT, RefusalReason.INVALID_INPUT, RefusalReason.INVALID_INPUT),
])
def test_an_ik_failure_becomes_the_callers_refusal(ik: IkFailureReason, planner: RefusalReason,
                                                    arm: RefusalReason) -> None:
    f = IkFailure(ik, "no solution")
    assert f.refusal("stroke") == Refusal(planner, "stroke: no solution")
    assert f.refusal("P0", RefusalReason.LINE_UNREACHABLE) == Refusal(arm, "P0: no solution")
