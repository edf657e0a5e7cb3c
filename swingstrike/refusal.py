"""Why there is no strike: one refusal type for the planner (plans) and the arm (motions)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

# A neutral module of its own: the planning package imports the arm package, never the
# reverse, and both refuse with these. It imports nothing of swingstrike.


class RefusalReason(str, Enum):
    """Why no plan or no motion. The values are the reason texts that reach the wire
    (StrikePlan.refusal, the sequencer's "plan refused" events, logs, summaries): never
    change one. A str enum, so a reason also compares ``==`` to its text."""

    # the planner's inputs
    NO_MODEL = "no model"
    NAN_MODEL = "NaN in model"
    ABSURD_MODEL = "model out of range"
    STALE_MODEL = "model too old"
    UNCERTAIN = "model too uncertain"
    INVALID_INPUT = "invalid input"
    UNKNOWN_OPERATION = "unknown operation"
    NO_TARGET = "no target for this operation"
    # a root (planner) or a strike motion (arm)
    NO_ROOT = "no feasible root within horizon"
    UNREACHABLE = "unreachable"
    JOINT_LIMIT = "joint limit"
    SINGULAR = "singular"
    TOO_FAST = "racket speed beyond the arm's limits"
    HEIGHTS = "balls at different heights"
    RACKET_IN_PATH = "racket in the ball's path"
    TOO_LATE = "too late"
    # the arm's strike motion only
    TOO_SLOW = "racket speed so low the strike takes too long"
    LINE_UNREACHABLE = "strike line unreachable"
    INCONSISTENT = "inconsistent configurations"
    STALE_STATE = "stale start state"
    TRAJECTORY = "trajectory generation failed"


@dataclass(frozen=True)
class Refusal:
    """No plan or no motion: ``reason``, a sentence ``detail``, and (a plan refusal) the
    per-candidate reasons tried (``candidates``: (t_s, "reason: detail") pairs, earliest
    first). False in a boolean context."""

    reason: RefusalReason
    detail: str
    candidates: tuple[tuple[float, str], ...] = ()

    def __bool__(self) -> bool:
        return False
