"""The stand as a lab measures it: one loader and one dataclass tree for stand.toml.

What is here is what a lab knows of its stand without the simulator: what it measured with
a tape or read off a data sheet. That is the geometry (pivot height, nominal string length,
rest positions, ball diameter, the target's size and places), the camera mounting and
field geometry, the arm's base placement, the racket plate on its flange, and the impact
coefficients the lab measured (``[impacts]``). Every process that needs one of these
reads it from here (``load_stand``), and no module writes one of
these values as a literal of its own.

The simulated world's physical truth (drag, impact coefficients and their scatter, masses,
the strings' true lengths) is in the same file but is not part of this description: only
the simulator reads it (``swingstrike.sim.config``), on top of this one.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from swingstrike.resources import default_stand

if TYPE_CHECKING:  # pragma: no cover - typing only
    import numpy as np
    import pinocchio as pin

Vec3 = tuple[float, float, float]


class StandError(ValueError):
    """stand.toml is missing, unreadable or has an invalid entry; the message says which."""


def finite_floats(value: Any, n: int, name: str) -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` finite floats (TOML gives lists); ValueError if not."""
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {n} numbers, got {value!r}") from None
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name}: expected {n} numbers, all finite, got {value!r}")
    return out


def _positive(owner: object, *names: str) -> None:
    for name in names:
        v = getattr(owner, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{type(owner).__name__}.{name} must be a finite number > 0, "
                             f"got {v!r}")


@dataclass(frozen=True)
class CameraMount:
    """The camera's mounting and field geometry ([camera], docs/conventions.md).

    ``optical_centre_m``: where the lens is in the stand frame (nominally straight above the
    stand origin at the pivot height; a real mounting is a few mm off). ``yaw_rad``: the
    camera's rotation about the vertical. ``width_px`` x ``height_px``: one field (the lines
    of one parity). ``pixel_pitch_mm``: sp, the image-plane size of one pixel.
    ``focal_length_mm``: f. ``field_rate_hz``: fields per second.
    """

    optical_centre_m: Vec3
    yaw_rad: float
    width_px: int
    height_px: int
    pixel_pitch_mm: float
    focal_length_mm: float
    field_rate_hz: float

    def __post_init__(self) -> None:
        c = finite_floats(self.optical_centre_m, 3, "CameraMount.optical_centre_m")
        object.__setattr__(self, "optical_centre_m", (c[0], c[1], c[2]))
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 8:
                raise ValueError(f"CameraMount.{name} must be an integer >= 8, got {v!r}")
        if not math.isfinite(self.yaw_rad):
            raise ValueError(f"CameraMount.yaw_rad must be finite, got {self.yaw_rad!r}")
        _positive(self, "pixel_pitch_mm", "focal_length_mm", "field_rate_hz")
        if self.optical_centre_m[2] <= 0.0:
            raise ValueError("CameraMount.optical_centre_m must be above the table (z > 0)")

    @property
    def focal_length_px(self) -> float:
        """f / sp: the focal length in pixels (659 px on the paper's stand)."""
        return self.focal_length_mm / self.pixel_pitch_mm


@dataclass(frozen=True)
class ArmBase:
    """Placement of Corke's DH base frame O1XYZ in the stand frame (``[arm.base]``).

    ``position_m`` is the DH base origin, which for ``p560`` (d1 = 0) is the shoulder: the
    intersection of the joint 1 and joint 2 axes. ``yaw_rad`` rotates the base about the
    stand z axis: base X = (cos yaw, sin yaw, 0). The physical mounting flange is
    ``mount_to_shoulder_m`` below the shoulder (0.672 m in Corke's ``Puma560.py``); it is
    documentation for whoever draws or places the arm, the kinematics do not use it.

    The packaged stand puts the column (joint 1 axis) 0.70 m from ball 1's rest position on
    the -y side, 40 deg round towards -x, outside the camera's field, with the shoulder
    0.32 m above the table (the arm stands on a pedestal beside it). Straight strikes along
    +y then pass beside the column instead of towards it, which is what lets a 40 cm stroke
    fit in the arm's reach; see docs/arm.md, "Base placement", for the coverage figures.
    """

    position_m: tuple[float, ...]
    yaw_rad: float
    mount_to_shoulder_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m",
                           finite_floats(self.position_m, 3, "ArmBase.position_m"))
        object.__setattr__(self, "yaw_rad", float(self.yaw_rad))
        object.__setattr__(self, "mount_to_shoulder_m", float(self.mount_to_shoulder_m))
        if not math.isfinite(self.yaw_rad):
            raise ValueError("ArmBase.yaw_rad must be finite")

    def transform(self) -> pin.SE3:
        """The base frame's pose in the stand frame: p_stand = R p_base + t."""
        import numpy as np
        import pinocchio as pin

        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return pin.SE3(rot, np.array(self.position_m))


@dataclass(frozen=True)
class RacketPlate:
    """The racket: a flat plate rigidly held at the flange (``[racket]``).

    The racket frame is the flange frame (Corke's frame 6, at the wrist centre since
    d6 = 0) moved by Tz(``tool_offset_m``) Ry(``normal_tilt_rad``): its origin, on the
    flange axis, is the centre of the striking face; its z axis is the plate normal
    (pointing away from the arm), tilted from the flange axis by ``normal_tilt_rad`` about
    the flange y axis; its x/y axes span the face with half-sizes ``plate_half_size_m``.

    Why a tilt (30 deg on the packaged stand): with the normal along the flange axis the
    straight-wrist posture (q5 = 0) is a singularity of the strike task (joints 4 and 6
    both just spin the plate about its normal) and strikes across the arm (normal towards
    +x, operations 2 and 3) need the wrist bent past its 100 deg limit; tilting the plate
    moves that singularity out of the strike postures and makes the free rotation about the
    normal (the paper fixes only the contact point and the normal) a real redundancy the IK
    uses. ``normal_tilt_rad = 0`` gives the plain face plate (then joint 6 alone is the
    free rotation). Coverage figures for both: docs/arm.md.
    """

    tool_offset_m: float
    normal_tilt_rad: float
    plate_half_size_m: tuple[float, ...]
    plate_half_thickness_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "tool_offset_m", float(self.tool_offset_m))
        object.__setattr__(self, "normal_tilt_rad", float(self.normal_tilt_rad))
        object.__setattr__(self, "plate_half_size_m",
                           finite_floats(self.plate_half_size_m, 2,
                                         "RacketPlate.plate_half_size_m"))
        object.__setattr__(self, "plate_half_thickness_m", float(self.plate_half_thickness_m))
        if not (math.isfinite(self.tool_offset_m) and self.tool_offset_m >= 0.0):
            raise ValueError("RacketPlate.tool_offset_m must be finite and >= 0")
        if not (math.isfinite(self.normal_tilt_rad) and abs(self.normal_tilt_rad) < math.pi):
            raise ValueError("RacketPlate.normal_tilt_rad must be finite, |tilt| < pi")
        _positive(self, "plate_half_thickness_m")
        if not all(h > 0.0 for h in self.plate_half_size_m):
            raise ValueError("RacketPlate.plate_half_size_m must be > 0")

    def tool_transform(self) -> np.ndarray:
        """Racket frame in the flange frame (4x4): Tz(tool_offset) Ry(normal_tilt)."""
        import numpy as np

        c, s = math.cos(self.normal_tilt_rad), math.sin(self.normal_tilt_rad)
        t = np.eye(4)
        t[:3, :3] = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        t[2, 3] = self.tool_offset_m
        return t


@dataclass(frozen=True)
class BallMount:
    """One ball as measured: where its centre hangs at rest and its diameter (m)."""

    rest_position_m: Vec3
    diameter_m: float

    def __post_init__(self) -> None:
        r = finite_floats(self.rest_position_m, 3, "BallMount.rest_position_m")
        object.__setattr__(self, "rest_position_m", (r[0], r[1], r[2]))
        _positive(self, "diameter_m")

    @property
    def radius_m(self) -> float:
        """Ball radius R = diameter / 2 (m)."""
        return 0.5 * self.diameter_m


@dataclass(frozen=True)
class TargetMount:
    """The skittle as measured: a vertical capsule of ``radius_m`` around the axis from
    ``base_z_m`` to ``base_z_m + height_m``, standing at ``positions_m[operation]`` (the
    axis point at ball-centre height) in the operations that have a target."""

    radius_m: float
    height_m: float
    base_z_m: float
    positions_m: Mapping[str, Vec3] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _positive(self, "radius_m", "height_m")
        clean: dict[str, Vec3] = {}
        for name, p in dict(self.positions_m).items():
            v = finite_floats(p, 3, f"TargetMount.positions_m[{name!r}]")
            if not self.base_z_m <= v[2] <= self.base_z_m + self.height_m:
                raise ValueError(f"the target's position in operation {name!r}: z must lie on "
                                 f"its axis [{self.base_z_m}, {self.base_z_m + self.height_m}]")
            clean[str(name)] = (v[0], v[1], v[2])
        object.__setattr__(self, "positions_m", clean)


@dataclass(frozen=True)
class ImpactConfig:
    """The impact coefficients the planner assumes (``[impacts]``): what the lab measured
    of its racket and balls (the paper fitted them from the motion before and after
    impacts, and found up to 20 % scatter between strikes).

    Racket on ball: Newton restitution ``racket_restitution`` (e), Coulomb friction
    ``racket_friction`` (mu), relative spread ``racket_scatter`` (used for the
    expected-error spread). Ball on ball: ``ball_restitution``. ``spin_inertia_factor`` k:
    a ball's moment of inertia about its string is k m R^2 (the only free rotation).
    These are the lab's figures; the simulated world's own coefficients are its
    ``[contact.*]`` tables, which only the simulator reads.
    """

    racket_restitution: float
    racket_friction: float
    racket_scatter: float
    ball_restitution: float
    spin_inertia_factor: float

    def __post_init__(self) -> None:
        checks = (0.0 <= self.racket_restitution <= 1.0, self.racket_friction >= 0.0,
                  0.0 <= self.racket_scatter < 1.0, 0.0 <= self.ball_restitution <= 1.0,
                  self.spin_inertia_factor > 0.0)
        if not all(checks) or not all(math.isfinite(float(v)) for v in (
                self.racket_restitution, self.racket_friction, self.racket_scatter,
                self.ball_restitution, self.spin_inertia_factor)):
            raise ValueError(f"ImpactConfig: invalid coefficients {self!r} (restitutions in "
                             "[0, 1], friction >= 0, scatter in [0, 1), inertia factor > 0)")


@dataclass(frozen=True)
class StandDescription:
    """The whole stand as a lab measures it (see the module docstring).

    ``pivot_height_m``: the suspension points above the table. ``string_length_m``: the
    nominal pivot-to-ball-centre distance l, as measured with a tape (each string's true
    length is the simulated world's business; the estimator fits the pendulum frequency).
    """

    pivot_height_m: float
    string_length_m: float
    balls: tuple[BallMount, BallMount]
    target: TargetMount
    camera: CameraMount
    arm_base: ArmBase
    racket: RacketPlate
    impacts: ImpactConfig

    def __post_init__(self) -> None:
        _positive(self, "pivot_height_m", "string_length_m")
        if len(self.balls) != 2:
            raise ValueError("StandDescription needs exactly two balls")
        (x1, y1, _), (x2, y2, _) = (b.rest_position_m for b in self.balls)
        if math.hypot(x2 - x1, y2 - y1) <= self.balls[0].radius_m + self.balls[1].radius_m:
            raise ValueError("the balls' rest positions overlap")

    @property
    def rest_depth_m(self) -> float:
        """D0: from the camera's optical centre down to the rest positions' height (the
        pivots' height minus the nominal string length), m."""
        return self.camera.optical_centre_m[2] - (self.pivot_height_m - self.string_length_m)

    @property
    def tape_distance_m(self) -> float:
        """Horizontal distance between the two rest positions (the paper's tape measure)."""
        (x1, y1, _), (x2, y2, _) = (b.rest_position_m for b in self.balls)
        return math.hypot(x2 - x1, y2 - y1)


# --- the loader ---------------------------------------------------------------------------

# The tables that carry a measured value, and of each the keys this description reads.
# Keys in the physics tables ([world], [ballN], [target]) that are not listed are the
# simulated world's and are checked by swingstrike.sim.config. [camera] may also carry the
# simulated camera's sensor settings (exposure, noise: swingstrike.sim.camera.CameraConfig);
# [arm.base] and [racket] are the description's alone, so an unknown key there is an error.
_PARTS = {"camera": (CameraMount, False), "arm.base": (ArmBase, True),
          "racket": (RacketPlate, True), "impacts": (ImpactConfig, True)}


def _table(raw: Mapping[str, Any], dotted: str, where: str) -> Mapping[str, Any]:
    table: Any = raw
    for part in dotted.split("."):
        if not isinstance(table, Mapping):
            raise StandError(f"{where} [{dotted}]: must be a table")
        table = table.get(part)
        if table is None:
            raise StandError(f"{where}: missing table [{dotted}]")
    if not isinstance(table, Mapping):
        raise StandError(f"{where} [{dotted}]: must be a table")
    return table


def _values(cls: type, table: Mapping[str, Any], where: str, *, strict: bool,
            names: tuple[str, ...] | None = None) -> dict[str, Any]:
    """The keys of ``table`` that ``cls`` (or ``names``) takes; every one must be present."""
    wanted = names or tuple(f.name for f in fields(cls))
    if strict:
        unknown = sorted(set(table) - set(wanted))
        if unknown:
            raise StandError(f"{where}: unknown key(s) {', '.join(unknown)} "
                             f"(valid: {', '.join(wanted)})")
    missing = [n for n in wanted if n not in table]
    if missing:
        raise StandError(f"{where}: missing key(s) {', '.join(missing)}")
    out = {}
    for n in wanted:
        v = table[n]
        if isinstance(v, bool) or not isinstance(v, (int, float, list)):
            raise StandError(f"{where} {n}: must be a number or a list of numbers, got {v!r}")
        out[n] = tuple(v) if isinstance(v, list) else v
    return out


def parse_stand(raw: Mapping[str, Any], where: str = "stand.toml") -> StandDescription:
    """The description from an already parsed stand.toml document; StandError says what is
    wrong and where."""
    try:
        world = _values(StandDescription, _table(raw, "world", where), f"{where} [world]",
                        strict=False, names=("pivot_height_m", "string_length_m"))
        balls = tuple(BallMount(**_values(BallMount, _table(raw, key, where),
                                          f"{where} [{key}]", strict=False))
                      for key in ("ball1", "ball2"))
        target_table = _table(raw, "target", where)
        ops = raw.get("operations", {})
        if not isinstance(ops, Mapping):
            raise StandError(f"{where} [operations]: must be a table")
        positions = {name: tuple(op["target_position_m"]) for name, op in ops.items()
                     if isinstance(op, Mapping) and "target_position_m" in op}
        target = TargetMount(**_values(TargetMount, target_table, f"{where} [target]",
                                       strict=False, names=("radius_m", "height_m", "base_z_m")),
                             positions_m=positions)
        parts = {name: cls(**_values(cls, _table(raw, name, where), f"{where} [{name}]",
                                     strict=strict))
                 for name, (cls, strict) in _PARTS.items()}
        return StandDescription(balls=(balls[0], balls[1]), target=target,
                                camera=parts["camera"], arm_base=parts["arm.base"],
                                racket=parts["racket"], impacts=parts["impacts"], **world)
    except StandError:
        raise
    except (TypeError, ValueError) as exc:
        raise StandError(f"{where}: {exc}") from None


def read_stand_toml(path: str | Path | None = None) -> tuple[dict[str, Any], str]:
    """The parsed stand.toml document and its name for messages (``None``: the packaged
    one); StandError when it is missing or not TOML."""
    path = default_stand() if path is None else Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8")), str(path)
    except FileNotFoundError:
        raise StandError(f"stand description not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise StandError(f"{path}: not valid TOML: {exc}") from None


def load_stand(path: str | Path | None = None) -> StandDescription:
    """Load the stand description from ``path`` (``None``: the packaged stand)."""
    if path is None:
        return packaged_stand()
    raw, where = read_stand_toml(path)
    return parse_stand(raw, where)


@cache
def packaged_stand() -> StandDescription:
    """The packaged stand's description (read once per process)."""
    raw, where = read_stand_toml(None)
    return parse_stand(raw, where)
