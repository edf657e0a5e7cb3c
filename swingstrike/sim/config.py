"""The simulated stand's configuration: stand.toml -> typed, validated dataclasses (the
world's physics on top of the stand description of ``swingstrike.stand``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from swingstrike.resources import default_stand
from swingstrike.stand import (
    ArmBase,
    CameraMount,
    RacketPlate,
    StandDescription,
    StandError,
    parse_stand,
    read_stand_toml,
)

Vec3 = tuple[float, float, float]
Pair = tuple[float, float]

DEFAULT_STAND_PATH = default_stand()


#: stand.toml is missing, unreadable or has an invalid entry; the message says which (one
#: error for the description and the simulated world's tables alike).
StandConfigError = StandError


@dataclass(frozen=True)
class WorldConfig:
    """Stand-wide physics constants.

    ``pivot_height_m`` and ``string_length_m`` (the nominal pivot-to-ball-centre distance
    l) are the stand description's (``swingstrike.stand``, the same keys); each ball's own
    length is ``string_length_m + BallConfig.string_extra_m``. ``impact_duration_s`` is
    the contact time of an impact: during it the standing tension (~ m g) cancels an
    inward radial velocity up to g * impact_duration_s, so only a harder push towards
    the pivot slackens the string.
    """

    pivot_height_m: float
    string_length_m: float
    gravity_m_s2: float = 9.8156
    dt_max_s: float = 0.001
    impact_duration_s: float = 0.004


@dataclass(frozen=True)
class BallConfig:
    """One tennis ball on its string.

    Drag force F = -c_lin v - c_quad |v| v with c_lin = 2 m alpha (so alpha is the
    exponential amplitude decay rate of the linearised pendulum, paper section 3).
    Spin about the string decays as exp(-spin_damping_per_s t); its moment of inertia
    is I = spin_inertia_factor m R^2.
    """

    rest_position_m: Vec3
    diameter_m: float
    mass_kg: float = 0.057
    spin_inertia_factor: float = 0.55
    string_extra_m: float = 0.0
    linear_drag_alpha_per_s: float = 0.005
    quadratic_drag_kg_m: float = 1.16e-3
    spin_damping_per_s: float = 0.08

    @property
    def radius_m(self) -> float:
        """Ball radius R = diameter / 2 (m)."""
        return 0.5 * self.diameter_m

    @property
    def spin_inertia_kg_m2(self) -> float:
        """Moment of inertia about the string, I = k m R^2 (kg m^2)."""
        return self.spin_inertia_factor * self.mass_kg * self.radius_m ** 2

    @property
    def linear_drag_kg_s(self) -> float:
        """c_lin = 2 m alpha (kg/s)."""
        return 2.0 * self.mass_kg * self.linear_drag_alpha_per_s


@dataclass(frozen=True)
class ContactConfig:
    """Nominal impact coefficients of one pair of bodies and their scatter.

    ``scatter`` is the per-trial relative spread (uniform in [1 - s, 1 + s]);
    ``per_impact_scatter`` a further relative spread drawn at each impact.
    """

    restitution: float
    friction: float
    scatter: float = 0.0
    per_impact_scatter: float = 0.0


@dataclass(frozen=True)
class TargetConfig:
    """The light skittle: a vertical capsule of radius ``radius_m`` around the axis from
    ``base_z_m`` to ``base_z_m + height_m``.

    It is knocked down when a ball would deliver a normal impulse of at least
    ``knock_impulse_N_s`` to it if it were fixed: J_fixed = (1 + e) |v_n| / w_n with w_n
    the ball's inverse effective mass along the normal.
    """

    radius_m: float = 0.020
    height_m: float = 0.25
    base_z_m: float = 0.0
    mass_kg: float = 0.015
    restitution: float = 0.5
    knock_impulse_N_s: float = 0.005


@dataclass(frozen=True)
class OperationConfig:
    """How trials of one operation are drawn (see ``swingstrike.sim.trial``).

    Per-ball pairs are (ball 1, ball 2). ``target_position_m`` is the point of the
    target's axis at ball-centre height, or None when the operation has no target.
    """

    name: str
    amplitude_min_m: Pair
    amplitude_max_m: Pair
    spin_max_rad_s: Pair
    ellipticity_max: float = 1.0
    clearance_m: float = 0.02
    clearance_horizon_s: float = 10.0
    max_draw_attempts: int = 1000
    target_position_m: Vec3 | None = None


@dataclass(frozen=True)
class StandConfig:
    """The simulated stand: the world's physics, impacts, target, trial draws, plus the
    stand description (``swingstrike.stand``) the world is built to match."""

    world: WorldConfig
    balls: tuple[BallConfig, BallConfig]
    racket_contact: ContactConfig
    ball_contact: ContactConfig
    string_radius_m: float
    target: TargetConfig
    operations: Mapping[str, OperationConfig]
    description: StandDescription

    @property
    def camera(self) -> CameraMount:
        """The camera mounting and field geometry of the stand description."""
        return self.description.camera

    @property
    def racket(self) -> RacketPlate:
        """The racket plate of the stand description."""
        return self.description.racket

    @property
    def arm_base(self) -> ArmBase:
        """The arm's base placement of the stand description."""
        return self.description.arm_base

    def string_length_m(self, ball: int) -> float:
        """Pivot-to-centre distance l_i of ball ``ball`` (0 or 1), in metres."""
        return self.world.string_length_m + self.balls[ball].string_extra_m

    def pivot_m(self, ball: int) -> Vec3:
        """Suspension point of ball ``ball``: above its rest position at pivot height."""
        x, y, _ = self.balls[ball].rest_position_m
        return (x, y, self.world.pivot_height_m)

    def hanging_position_m(self, ball: int) -> Vec3:
        """Where ball ``ball`` hangs at rest: pivot - (0, 0, l_i) (includes string_extra_m)."""
        x, y, z = self.pivot_m(ball)
        return (x, y, z - self.string_length_m(ball))

    def operation(self, name: str) -> OperationConfig:
        """The trial settings of operation ``name``; StandConfigError lists the valid ones."""
        try:
            return self.operations[name]
        except KeyError:
            raise StandConfigError(f"unknown operation {name!r} "
                                   f"(have: {', '.join(self.operations)})") from None


def _vec(value: Any, n: int, where: str) -> tuple[float, ...]:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise StandConfigError(f"{where}: must be a list of {n} numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _build(cls: type, table: Any, where: str, strict: bool = True, **extra: Any) -> Any:
    """Instantiate dataclass ``cls`` from a TOML table, converting lists and numbers."""
    if not isinstance(table, dict):
        raise StandConfigError(f"{where}: must be a table")
    known = {f.name: f for f in fields(cls) if f.name not in extra}
    unknown = sorted(set(table) - set(known))
    if unknown and strict:
        raise StandConfigError(f"{where}: unknown key(s) {', '.join(unknown)} "
                               f"(valid: {', '.join(known)})")
    values: dict[str, Any] = dict(extra)
    for name, f in known.items():
        if name not in table:
            continue
        v = table[name]
        kind = str(f.type)
        key = f"{where} {name}"
        if kind.startswith("Vec3"):
            values[name] = _vec(v, 3, key)
        elif kind.startswith("Pair"):
            values[name] = _vec(v, 2, key)
        elif kind == "int":
            if not isinstance(v, int) or isinstance(v, bool):
                raise StandConfigError(f"{key}: must be an integer, got {v!r}")
            values[name] = v
        elif kind == "float":
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise StandConfigError(f"{key}: must be a finite number, got {v!r}")
            values[name] = float(v)
        else:
            values[name] = v
    try:
        return cls(**values)
    except TypeError as exc:
        raise StandConfigError(f"{where}: {exc}") from None


def _check(cond: bool, message: str) -> None:
    if not cond:
        raise StandConfigError(message)


def _validate(cfg: StandConfig, where: str) -> None:
    w = cfg.world
    _check(w.gravity_m_s2 > 0 and w.string_length_m > 0 and w.dt_max_s > 0,
           f"{where} [world]: gravity_m_s2, string_length_m and dt_max_s must be > 0")
    _check(w.dt_max_s <= 0.01, f"{where} [world]: dt_max_s must be <= 0.01 s")
    _check(w.impact_duration_s >= 0, f"{where} [world]: impact_duration_s must be >= 0")
    for i, b in enumerate(cfg.balls):
        tab = f"{where} [ball{i + 1}]"
        _check(b.mass_kg > 0 and b.diameter_m > 0 and b.spin_inertia_factor > 0,
               f"{tab}: mass_kg, diameter_m and spin_inertia_factor must be > 0")
        _check(b.linear_drag_alpha_per_s >= 0 and b.quadratic_drag_kg_m >= 0
               and b.spin_damping_per_s >= 0, f"{tab}: drag and damping must be >= 0")
        _check(abs(b.string_extra_m) < 0.05, f"{tab}: |string_extra_m| must be < 0.05 m")
        rest_z = b.rest_position_m[2]
        _check(abs(rest_z + w.string_length_m - w.pivot_height_m) < 1e-6,
               f"{tab}: rest_position_m z ({rest_z}) + string_length_m must equal "
               f"pivot_height_m ({w.pivot_height_m})")
    (x1, y1, _), (x2, y2, _) = (b.rest_position_m for b in cfg.balls)
    gap = math.hypot(x2 - x1, y2 - y1)
    _check(gap > cfg.balls[0].radius_m + cfg.balls[1].radius_m,
           f"{where}: the balls' rest positions overlap")
    for name, c in (("contact.racket", cfg.racket_contact),
                    ("contact.ball_ball", cfg.ball_contact)):
        _check(0.0 <= c.restitution <= 1.0 and c.friction >= 0.0,
               f"{where} [{name}]: restitution must be in [0, 1] and friction >= 0")
        _check(0.0 <= c.scatter < 1.0 and 0.0 <= c.per_impact_scatter < 1.0,
               f"{where} [{name}]: scatter and per_impact_scatter must be in [0, 1)")
    t = cfg.target
    _check(t.radius_m > 0 and t.height_m > 0 and t.mass_kg > 0 and t.knock_impulse_N_s >= 0
           and 0.0 <= t.restitution <= 1.0, f"{where} [target]: invalid dimensions or "
           "coefficients (radius, height, mass > 0; knock_impulse >= 0; restitution in [0, 1])")
    for name, op in cfg.operations.items():
        tab = f"{where} [operations.{name}]"
        for i in range(2):
            _check(0.0 <= op.amplitude_min_m[i] <= op.amplitude_max_m[i] < w.string_length_m,
                   f"{tab}: need 0 <= amplitude_min_m <= amplitude_max_m < string length")
            _check(op.spin_max_rad_s[i] >= 0, f"{tab}: spin_max_rad_s must be >= 0")
        _check(0.0 <= op.ellipticity_max <= 1.0, f"{tab}: ellipticity_max must be in [0, 1]")
        _check(op.max_draw_attempts >= 1 and op.clearance_horizon_s >= 0,
               f"{tab}: max_draw_attempts >= 1 and clearance_horizon_s >= 0")
        if op.target_position_m is not None:
            z = op.target_position_m[2]
            _check(t.base_z_m <= z <= t.base_z_m + t.height_m,
                   f"{tab}: target_position_m z must lie on the target's axis "
                   f"[{t.base_z_m}, {t.base_z_m + t.height_m}]")
    _check(cfg.string_radius_m >= 0, f"{where} [contact.string]: radius_m must be >= 0")


_TOP_LEVEL = ("world", "ball1", "ball2", "contact", "target", "operations", "racket", "arm",
              "camera", "impacts")


def parse_stand_config(raw: Mapping[str, Any], where: str = "stand.toml") -> StandConfig:
    """Build and validate a StandConfig from an already parsed TOML document."""
    raw = dict(raw)
    unknown = sorted(set(raw) - set(_TOP_LEVEL))
    if unknown:
        raise StandConfigError(f"{where}: unknown table(s) {', '.join(unknown)} "
                               f"(valid: {', '.join(_TOP_LEVEL)})")
    description = parse_stand(raw, where)       # the measured part first: its errors are clearer
    world = _build(WorldConfig, raw.get("world", {}), f"{where} [world]")
    balls = []
    for key in ("ball1", "ball2"):
        if key not in raw:
            raise StandConfigError(f"{where}: missing table [{key}]")
        balls.append(_build(BallConfig, raw[key], f"{where} [{key}]"))
    contact = raw.get("contact", {})
    _check(isinstance(contact, dict), f"{where} [contact]: must be a table")
    unknown = sorted(set(contact) - {"racket", "ball_ball", "string"})
    _check(not unknown, f"{where} [contact]: unknown table(s) {', '.join(unknown)} "
           "(valid: racket, ball_ball, string)")
    for key in ("racket", "ball_ball"):
        _check(key in contact, f"{where}: missing table [contact.{key}]")
    racket_contact = _build(ContactConfig, contact["racket"], f"{where} [contact.racket]")
    ball_contact = _build(ContactConfig, contact["ball_ball"], f"{where} [contact.ball_ball]")
    string = contact.get("string", {})
    _check(isinstance(string, dict) and set(string) <= {"radius_m"},
           f"{where} [contact.string]: only radius_m is valid")
    string_radius = float(string.get("radius_m", 0.0005))
    target = _build(TargetConfig, raw.get("target", {}), f"{where} [target]")
    ops_raw = raw.get("operations", {})
    _check(isinstance(ops_raw, dict) and len(ops_raw) > 0,
           f"{where}: need at least one [operations.NAME] table")
    operations = {name: _build(OperationConfig, table, f"{where} [operations.{name}]",
                               name=name) for name, table in ops_raw.items()}
    arm = raw.get("arm", {})
    _check(isinstance(arm, dict) and set(arm) <= {"base"},
           f"{where} [arm]: only the table [arm.base] is valid")
    cfg = StandConfig(world=world, balls=(balls[0], balls[1]), racket_contact=racket_contact,
                      ball_contact=ball_contact, string_radius_m=string_radius, target=target,
                      operations=operations, description=description)
    _validate(cfg, where)
    return cfg


def load_stand_config(path: Path | None = None) -> StandConfig:
    """Load and validate stand.toml; ``None`` loads the packaged default
    (``swingstrike/data/stand.toml``). Raises StandConfigError with a one-line reason."""
    raw, where = read_stand_toml(path)
    return parse_stand_config(raw, where)
