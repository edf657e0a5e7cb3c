"""The arm of a stand file: ``Puma560`` built from its [arm.base] and [racket] tables."""

from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path

from swingstrike.arm.puma560 import Puma560
from swingstrike.arm.puma560_config import ArmBase, Puma560Config, RacketPlate
from swingstrike.resources import default_stand

DEFAULT_STAND = default_stand()


def load_arm(stand_path: str | Path | None = None) -> Puma560:
    """The PUMA-560 placed and tooled as the stand file says (default: the packaged stand)."""
    raw = tomllib.loads(Path(stand_path or DEFAULT_STAND).read_text())

    def pick(cls: type, table: dict) -> dict:
        names = {f.name for f in fields(cls)}
        return {k: (tuple(v) if isinstance(v, list) else v) for k, v in table.items() if k in names}

    base = ArmBase(**pick(ArmBase, raw.get("arm", {}).get("base", {})))
    racket = RacketPlate(**pick(RacketPlate, raw.get("racket", {})))
    return Puma560(Puma560Config(base=base, racket=racket))


# The ready pose: where the racket waits between strikes, clear of both balls' swings
# (ball 1 reaches y = -0.30 m at its largest drawn amplitude) and 0.2 m above them.
READY_CONTACT_M = (-0.40, -0.45, 0.40)
READY_NORMAL = (0.0, 1.0, 0.0)
# The elbow-up branch the IK starts from (rad): the nominal configuration of the stand's arm.
NOMINAL_SEED = (0.0, 0.6, -2.3, 0.0, -0.6, 0.0)


def ready_configuration(arm: Puma560) -> "np.ndarray":
    """Joint angles of the ready pose (closed-form IK nearest the nominal elbow-up seed)."""
    import numpy as np

    sol = arm.ik(np.array(READY_CONTACT_M), np.array(READY_NORMAL), np.array(NOMINAL_SEED))
    q = getattr(sol, "q", None)
    if q is None:
        raise ValueError(f"the ready pose {READY_CONTACT_M} is unreachable: {sol.detail}")
    return np.asarray(q, dtype=float)
