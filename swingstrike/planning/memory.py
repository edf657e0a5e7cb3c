"""The planner's failure memory: failures of a trial's roots that re-planning must not redo."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swingstrike.planning.geometry import Vec
from swingstrike.planning.plan import Fragile
from swingstrike.refusal import Refusal, RefusalReason

#: A remembered kinematic failure applies to a root whose contact point is within this (m).
KINEMATIC_MATCH_M = 0.01
#: a root of a new call is the remembered one when its t_s is within this (s)
STICKY_MATCH_S = 0.05
#: Failures of a root that a newer estimate of the same trial does not cure (time only
#: passes, the arm's pose and limits stay): remembered per root, unlike "model too
#: uncertain", which the next measurements may cure. (A Fragile root is sticky too.)
STICKY_REASONS = frozenset({RefusalReason.TOO_LATE, RefusalReason.TOO_FAST,
                            RefusalReason.RACKET_IN_PATH, RefusalReason.HEIGHTS,
                            RefusalReason.UNREACHABLE, RefusalReason.JOINT_LIMIT,
                            RefusalReason.SINGULAR})
#: how many failures of each kind are kept (the oldest is forgotten first)
MAX_KINEMATIC = 32
MAX_STICKY = 64


@dataclass(frozen=True, eq=False)
class _KinematicFailure:
    operation: str
    t_s: float
    contact_m: Vec
    refusal: Refusal


@dataclass(frozen=True)
class _StickyFailure:
    operation: str
    table: int
    t_s: float
    failure: Refusal | Fragile


def is_sticky(failure: Refusal | Fragile) -> bool:
    """Whether a newer estimate of the same trial cannot cure this failure of a root."""
    return isinstance(failure, Fragile) or failure.reason in STICKY_REASONS


class FailureMemory:
    """Two stores, both of one operation at a time (another operation clears them):

    - kinematic failures (:meth:`remember_kinematic`): a failure that costs inverse
      kinematics, found again for the same root (t_s within the caller's tolerance) with the
      contact point within :data:`KINEMATIC_MATCH_M`, so that re-planning on 0.5 mm newer
      estimates does not redo it; too late stays too late;
    - sticky failures (:meth:`remember_if_sticky`): any failure in :data:`STICKY_REASONS`
      and fragile roots, per tau table and root (t_s within :data:`STICKY_MATCH_S`), so
      that re-planning at the estimator's rate does not re-check them at all.
    """

    def __init__(self) -> None:
        self._kinematic: list[_KinematicFailure] = []
        self._sticky: list[_StickyFailure] = []

    def __bool__(self) -> bool:
        return bool(self._kinematic or self._sticky)

    def reset(self) -> None:
        """Forget everything (a new trial)."""
        self._kinematic = []
        self._sticky = []

    def keep_only(self, operation: str) -> None:
        """Forget the failures of another operation than ``operation``."""
        if self._kinematic and self._kinematic[0].operation != operation:
            self._kinematic = []
        if self._sticky and self._sticky[0].operation != operation:
            self._sticky = []

    def remember_kinematic(self, operation: str, t_s: float, contact_m: Vec,
                           refusal: Refusal) -> None:
        """Remember that the root at t_s with this contact point failed with ``refusal``."""
        self._kinematic.append(_KinematicFailure(operation, t_s, contact_m.copy(), refusal))
        if len(self._kinematic) > MAX_KINEMATIC:
            self._kinematic.pop(0)

    def kinematic(self, operation: str, t_s: float, contact_m: Vec,
                  tol_s: float) -> Refusal | None:
        """The first remembered kinematic failure of this root (t_s within ``tol_s``, the
        contact point within :data:`KINEMATIC_MATCH_M`), marked as found before; None if
        there is none."""
        for f in self._kinematic:
            if (f.operation == operation and abs(f.t_s - t_s) < tol_s
                    and float(np.linalg.norm(f.contact_m - contact_m)) < KINEMATIC_MATCH_M):
                return Refusal(f.refusal.reason, f"{f.refusal.detail} (as at the previous call)")
        return None

    def remember_if_sticky(self, operation: str, table: int, t_s: float,
                           failure: Refusal | Fragile) -> None:
        """Remember the failure of the root at t_s of tau table ``table`` if it is sticky."""
        if not is_sticky(failure):
            return
        self._sticky.append(_StickyFailure(operation, table, t_s, failure))
        if len(self._sticky) > MAX_STICKY:
            self._sticky.pop(0)

    def sticky(self, operation: str, table: int, t_s: float,
               robust: bool) -> Refusal | Fragile | None:
        """The first remembered sticky failure of this root (a fragile one only when the
        root is checked for robustness: the fallback pass takes fragile roots); None if
        there is none."""
        for f in self._sticky:
            if (f.operation == operation and f.table == table
                    and abs(f.t_s - t_s) < STICKY_MATCH_S
                    and (robust or not isinstance(f.failure, Fragile))):
                return f.failure
        return None
