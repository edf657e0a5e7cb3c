"""The arm of a stand: ``Puma560`` placed and tooled as the stand description says."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swingstrike.arm.puma560 import Puma560
from swingstrike.arm.puma560_config import Puma560Config
from swingstrike.stand import StandDescription, load_stand


def arm_of(stand: StandDescription) -> Puma560:
    """The PUMA-560 placed and tooled as an already loaded stand description says."""
    return Puma560(Puma560Config(base=stand.arm_base, racket=stand.racket))


def load_arm(stand_path: str | Path | None = None) -> Puma560:
    """The PUMA-560 with the [arm.base] and [racket] of a stand.toml (default: the packaged
    stand); swingstrike.stand.StandError says what is wrong with the file."""
    return arm_of(load_stand(stand_path))


# The ready pose: where the racket waits between strikes, clear of both balls' swings
# (ball 1 reaches y = -0.30 m at its largest drawn amplitude) and 0.2 m above them.
READY_CONTACT_M = (-0.40, -0.45, 0.40)
READY_NORMAL = (0.0, 1.0, 0.0)
# The elbow-up branch the IK starts from (rad): the nominal configuration of the stand's arm.
NOMINAL_SEED = (0.0, 0.6, -2.3, 0.0, -0.6, 0.0)


def ready_configuration(arm: Puma560) -> np.ndarray:
    """Joint angles of the ready pose (closed-form IK nearest the nominal elbow-up seed)."""
    sol = arm.ik(np.array(READY_CONTACT_M), np.array(READY_NORMAL), np.array(NOMINAL_SEED))
    q = getattr(sol, "q", None)
    if q is None:
        raise ValueError(f"the ready pose {READY_CONTACT_M} is unreachable: {sol.detail}")
    return np.asarray(q, dtype=float)
