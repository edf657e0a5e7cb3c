"""What a lab configures for the PUMA-560: joint limits (rad, rad/s, rad/s^2, rad/s^3) and
the IK settings, with the base placement and the racket plate of the stand description
(``swingstrike.stand``, re-exported here); frozen dataclasses that can all be given from
TOML tables."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from swingstrike.stand import ArmBase, RacketPlate, finite_floats, packaged_stand

if TYPE_CHECKING:  # pragma: no cover - typing only
    from swingstrike.arm.puma560 import FloatArray

N_JOINTS = 6

_D = math.pi / 180.0

_T = TypeVar("_T")


def _sub(cls: type[_T], value: Any, default: _T | None = None) -> _T:
    """Build a nested config dataclass from a TOML table (a dict) or pass one through; a
    table over a ``default`` changes only the keys it gives."""
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        return replace(default, **value) if default is not None else cls(**value)
    raise ValueError(f"{cls.__name__}: expected a table, got {value!r}")


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A config dataclass as a plain TOML-shaped dict (tuples as lists, nested tables)."""
    out: dict[str, Any] = {}
    for f in fields(cfg):
        v = getattr(cfg, f.name)
        if is_dataclass(v):
            out[f.name] = config_to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out

@dataclass(frozen=True)
class JointLimits:
    """Joint limits of the arm, per joint 1..6 (Corke's DH joint angles).

    Sources (details in docs/arm.md, "Joint limits"):

    - position ``q_min_rad``/``q_max_rad``: Corke's ``p560`` ``qlim`` (Robotics Toolbox
      for Python, ``models/DH/Puma560.py``, citing Wang & Chen, IEEE Trans. Robotics and
      Automation 7(4), 1991): [-160, 160], [-45, 225], [-225, 45], [-110, 170],
      [-100, 100], [-266, 266] deg.
    - velocity ``dq_max_rad_s`` (2.5, 2.0, 3.0, 5, 5, 5 rad/s): ESTIMATE, no primary joint
      speed table was available; of the order the motors' back-EMF allows through Corke's
      gear ratios (62.6, 107.8, 53.7, 76.0, 71.9, 76.7), consistent with the 1.0 m/s
      maximum tool speed quoted for the PUMA 500 series and the paper's strikes.
    - acceleration ``ddq_max_rad_s2`` (12, 15, 30, 50, 50, 50 rad/s^2): ESTIMATE, about
      half (a third for joint 3) of the single-joint capacity (tau_max - |g|) / M_jj over
      the strike postures, computed with Corke's p560 inertial parameters (incl. motor
      inertia Jm G^2) and the commonly quoted PUMA 560 torque limits
      (97.6, 186.4, 89.4, 24.2, 20.1, 21.3) N m: 20-30, 27-40, 86-95, 110-126 rad/s^2.
    - jerk ``dddq_max_rad_s3``: a CHOICE for trajectory generation (the controller has no
      jerk limit): 8 x the acceleration limit, 0.125 s to build up full acceleration.
    """

    q_min_rad: tuple[float, ...] = tuple(v * _D for v in (-160.0, -45.0, -225.0, -110.0,
                                                            -100.0, -266.0))
    q_max_rad: tuple[float, ...] = tuple(v * _D for v in (160.0, 225.0, 45.0, 170.0, 100.0,
                                                           266.0))
    dq_max_rad_s: tuple[float, ...] = (2.5, 2.0, 3.0, 5.0, 5.0, 5.0)
    ddq_max_rad_s2: tuple[float, ...] = (12.0, 15.0, 30.0, 50.0, 50.0, 50.0)
    dddq_max_rad_s3: tuple[float, ...] = (96.0, 120.0, 240.0, 400.0, 400.0, 400.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, finite_floats(getattr(self, f.name), N_JOINTS,
                                                     f"JointLimits.{f.name}"))
        for j in range(N_JOINTS):
            if not self.q_min_rad[j] < self.q_max_rad[j]:
                raise ValueError(f"JointLimits: joint {j + 1} needs q_min < q_max")
            for name in ("dq_max_rad_s", "ddq_max_rad_s2", "dddq_max_rad_s3"):
                if not getattr(self, name)[j] > 0.0:
                    raise ValueError(f"JointLimits.{name}: joint {j + 1} must be > 0")

    @property
    def q_min(self) -> FloatArray:
        """Lower position limits (rad), array of 6."""
        return np.array(self.q_min_rad)

    @property
    def q_max(self) -> FloatArray:
        """Upper position limits (rad), array of 6."""
        return np.array(self.q_max_rad)

    @property
    def dq_max(self) -> FloatArray:
        """Velocity limits (rad/s), array of 6."""
        return np.array(self.dq_max_rad_s)

    @property
    def ddq_max(self) -> FloatArray:
        """Acceleration limits (rad/s^2), array of 6."""
        return np.array(self.ddq_max_rad_s2)

    @property
    def dddq_max(self) -> FloatArray:
        """Jerk limits for trajectory generation (rad/s^3), array of 6."""
        return np.array(self.dddq_max_rad_s3)


@dataclass(frozen=True)
class IkConfig:
    """Inverse kinematics settings.

    A solution is accepted when it reproduces the contact point within
    ``position_tol_m`` and the normal within ``normal_tol_rad``, keeps every joint
    ``limit_margin_rad`` inside its limits, and the task Jacobian's smallest singular value
    (linear rows in m/rad, normal-rotation rows scaled by ``sigma_length_m``) is at least
    ``min_sigma_m`` (the singularity margin: near it a small racket motion needs a large
    joint motion). ``dls_*`` configure the damped-least-squares solver; ``roll_grid``
    (grid size over the free rotation about the normal) and ``roll_refine_points``
    (points of each of the two nested refinement grids around the best coarse roll) the
    closed-form solver.
    """

    position_tol_m: float = 1e-6
    normal_tol_rad: float = 1e-6
    limit_margin_rad: float = 0.01
    min_sigma_m: float = 0.02
    sigma_length_m: float = 0.15
    dls_damping: float = 1e-3
    dls_max_iterations: int = 200
    roll_grid: int = 72
    roll_refine_points: int = 33


@dataclass(frozen=True)
class Puma560Config:
    """The whole arm model: base placement, racket, limits, IK settings.

    The base placement and the racket are the stand's (``swingstrike.stand``): by default
    the packaged stand's, and a TOML table for either changes only the keys it gives."""

    base: ArmBase = field(default_factory=lambda: packaged_stand().arm_base)
    racket: RacketPlate = field(default_factory=lambda: packaged_stand().racket)
    limits: JointLimits = field(default_factory=JointLimits)
    ik: IkConfig = field(default_factory=IkConfig)

    def __post_init__(self) -> None:
        stand = packaged_stand()
        object.__setattr__(self, "base", _sub(ArmBase, self.base, stand.arm_base))
        object.__setattr__(self, "racket", _sub(RacketPlate, self.racket, stand.racket))
        object.__setattr__(self, "limits", _sub(JointLimits, self.limits))
        object.__setattr__(self, "ik", _sub(IkConfig, self.ik))
