"""The planner's failure memory: what a re-plan of the same trial finds again, and what not."""

from __future__ import annotations

import numpy as np

from swingstrike.planning.memory import (
    KINEMATIC_MATCH_M,
    MAX_KINEMATIC,
    MAX_STICKY,
    STICKY_MATCH_S,
    FailureMemory,
    is_sticky,
)
from swingstrike.planning.plan import Fragile
from swingstrike.refusal import Refusal, RefusalReason

CONTACT = np.array([-0.3, -0.1, 0.2])
LIMIT = Refusal(RefusalReason.JOINT_LIMIT, "stroke: joint 5")


def test_a_kinematic_failure_is_found_again_for_the_same_root_and_contact_point() -> None:
    mem = FailureMemory()
    assert not mem and mem.kinematic("ball", 2.0, CONTACT, 0.25) is None
    mem.remember_kinematic("ball", 2.0, CONTACT, LIMIT)
    assert mem
    again = mem.kinematic("ball", 2.1, CONTACT + 0.5 * KINEMATIC_MATCH_M, 0.25)
    assert again == Refusal(RefusalReason.JOINT_LIMIT, "stroke: joint 5 (as at the previous call)")
    assert mem.kinematic("ball", 2.3, CONTACT, 0.25) is None                 # another root
    assert mem.kinematic("ball", 2.0, CONTACT + 2 * KINEMATIC_MATCH_M, 0.25) is None
    assert mem.kinematic("combo", 2.0, CONTACT, 0.25) is None                # another operation


def test_the_remembered_contact_point_is_a_copy() -> None:
    mem = FailureMemory()
    contact = CONTACT.copy()
    mem.remember_kinematic("target", 1.0, contact, LIMIT)
    contact += 1.0
    assert mem.kinematic("target", 1.0, CONTACT, 0.25) is not None


def test_only_failures_a_newer_estimate_cannot_cure_are_sticky() -> None:
    assert is_sticky(Fragile("misses by +3.0 mm"))
    for reason in (RefusalReason.TOO_LATE, RefusalReason.TOO_FAST, RefusalReason.HEIGHTS,
                   RefusalReason.RACKET_IN_PATH, RefusalReason.UNREACHABLE,
                   RefusalReason.JOINT_LIMIT, RefusalReason.SINGULAR):
        assert is_sticky(Refusal(reason, ""))
    for reason in (RefusalReason.UNCERTAIN, RefusalReason.NO_ROOT, RefusalReason.ABSURD_MODEL):
        assert not is_sticky(Refusal(reason, ""))
    mem = FailureMemory()
    mem.remember_if_sticky("ball", 0, 2.0, Refusal(RefusalReason.UNCERTAIN, "sigma"))
    assert not mem and mem.sticky("ball", 0, 2.0, True) is None


def test_a_sticky_failure_is_per_operation_table_and_root_and_fragile_only_when_robust() -> None:
    mem = FailureMemory()
    fast = Refusal(RefusalReason.TOO_FAST, "racket speed 1.700 m/s > 1.500 m/s")
    fragile = Fragile("misses by +3.0 mm at a corner of the impact scatter")
    mem.remember_if_sticky("ball", 0, 2.0, fast)
    mem.remember_if_sticky("ball", 0, 3.0, fragile)
    assert mem.sticky("ball", 0, 2.0 + 0.5 * STICKY_MATCH_S, False) is fast
    assert mem.sticky("ball", 1, 2.0, True) is None                          # another table
    assert mem.sticky("ball", 0, 2.0 + 2 * STICKY_MATCH_S, True) is None     # another root
    assert mem.sticky("ball", 0, 3.0, True) is fragile
    assert mem.sticky("ball", 0, 3.0, False) is None     # the fallback pass re-checks it


def test_another_operation_or_a_reset_forgets_and_the_stores_are_bounded() -> None:
    mem = FailureMemory()
    mem.remember_kinematic("ball", 2.0, CONTACT, LIMIT)
    mem.remember_if_sticky("ball", 0, 2.0, LIMIT)
    mem.keep_only("ball")
    assert mem.kinematic("ball", 2.0, CONTACT, 0.25) is not None
    mem.keep_only("combo")
    assert not mem
    for k in range(MAX_KINEMATIC + 1):
        mem.remember_kinematic("ball", float(k), CONTACT, LIMIT)
    for k in range(MAX_STICKY + 1):
        mem.remember_if_sticky("ball", 0, float(k), LIMIT)
    assert mem.kinematic("ball", 0.0, CONTACT, 0.25) is None                 # the oldest went
    assert mem.kinematic("ball", 1.0, CONTACT, 0.25) is not None
    assert mem.sticky("ball", 0, 0.0, True) is None
    assert mem.sticky("ball", 0, 1.0, True) is not None
    mem.reset()
    assert not mem
