"""Strike geometry (paper section 6): impact point, strike line, racket normal, P0/P1, impacts."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from swingstrike.stand import ImpactConfig, StandDescription, packaged_stand

if TYPE_CHECKING:  # pragma: no cover - typing only
    from swingstrike.arm.puma560 import Puma560

Vec = NDArray[np.float64]
Vec3 = tuple[float, float, float]

_EZ = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class BallGeometry:
    """One ball on its string, stand frame.

    ``rest_m``: where the ball centre hangs at rest (x, y, z) m; the pivot is
    ``string_length_m`` (l) above it. ``radius_m``: ball radius R. A deflection (dx, dy)
    puts the centre at (x_rest + dx, y_rest + dy, z_pivot - sqrt(l^2 - dx^2 - dy^2)).
    """

    rest_m: Vec3
    string_length_m: float
    radius_m: float

    def __post_init__(self) -> None:
        rest = tuple(float(v) for v in self.rest_m)
        if len(rest) != 3 or not all(math.isfinite(v) for v in rest):
            raise ValueError(f"BallGeometry.rest_m must be 3 finite numbers, got {self.rest_m!r}")
        object.__setattr__(self, "rest_m", rest)
        if not (math.isfinite(self.string_length_m) and self.string_length_m > 0.0):
            raise ValueError("BallGeometry.string_length_m must be > 0")
        if not (math.isfinite(self.radius_m) and 0.0 < self.radius_m < self.string_length_m):
            raise ValueError("BallGeometry.radius_m must be in (0, l)")

    @property
    def pivot_z_m(self) -> float:
        """Height of the suspension point, z_rest + l (m)."""
        return self.rest_m[2] + self.string_length_m


@dataclass(frozen=True)
class StandGeometry:
    """What the planner knows of the stand: the two balls and the target per operation.

    ``balls[0]`` is ball 1 (struck by the racket), ``balls[1]`` ball 2. ``targets_m``:
    target axis point at ball-centre height per operation name ("target", "combo"), stand
    frame (m). ``target_radius_m``: the skittle's radius. The balls' horizontal rest
    positions used by the strike equations are the motion models' (the estimator's
    calibration); ``rest_m`` here supplies the heights and is the fallback for drawing.
    """

    balls: tuple[BallGeometry, BallGeometry]
    targets_m: Mapping[str, Vec3] = field(default_factory=dict)
    target_radius_m: float = 0.020

    def __post_init__(self) -> None:
        if len(self.balls) != 2:
            raise ValueError("StandGeometry needs exactly two balls")
        clean: dict[str, Vec3] = {}
        for name, p in dict(self.targets_m).items():
            v = tuple(float(x) for x in p)
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"StandGeometry.targets_m[{name!r}] must be 3 finite numbers")
            clean[str(name)] = (v[0], v[1], v[2])
        object.__setattr__(self, "targets_m", clean)
        if not (math.isfinite(self.target_radius_m) and self.target_radius_m >= 0.0):
            raise ValueError("StandGeometry.target_radius_m must be >= 0")

    @classmethod
    def default(cls) -> StandGeometry:
        """The packaged stand's geometry (swingstrike.stand.packaged_stand)."""
        return cls.from_description(packaged_stand())

    @classmethod
    def from_description(cls, stand: StandDescription) -> StandGeometry:
        """From a stand description: what a lab measured (rest positions, the nominal string
        length, the ball diameters, the target's places and size); no I/O here."""
        balls = tuple(BallGeometry(b.rest_position_m, stand.string_length_m, b.radius_m)
                      for b in stand.balls)
        return cls(balls=(balls[0], balls[1]), targets_m=stand.target.positions_m,
                   target_radius_m=stand.target.radius_m)


def _cross(a: Vec, b: Vec) -> Vec:
    """a x b for 3-vectors (np.cross costs ~20 us of dispatch on small arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


# --------------------------------------------------------------------------- points
def ball_centre(ball: BallGeometry, rest_xy: tuple[float, float], dx: float, dy: float) -> Vec:
    """3-D ball centre (m) at deflection (dx, dy) about ``rest_xy``:
    (x_b + dx, y_b + dy, z_pivot - sqrt(l^2 - dx^2 - dy^2)) (paper section 6, z up).

    NaN coordinates when the deflection is off the sphere (dx^2 + dy^2 >= l^2)."""
    h2 = ball.string_length_m ** 2 - dx * dx - dy * dy
    z = ball.pivot_z_m - math.sqrt(h2) if h2 > 0.0 else math.nan
    return np.array([rest_xy[0] + dx, rest_xy[1] + dy, z])


def ball_velocity(ball: BallGeometry, dx: float, dy: float, vx: float, vy: float) -> Vec:
    """3-D velocity (m/s) of a ball on its sphere: vz = (dx vx + dy vy) / sqrt(l^2 - dx^2 - dy^2)
    (the time derivative of -sqrt(l^2 - dx^2 - dy^2))."""
    h = math.sqrt(max(ball.string_length_m ** 2 - dx * dx - dy * dy, 1e-12))
    return np.array([vx, vy, (dx * vx + dy * vy) / h])


def unit_xy(vx: float, vy: float) -> tuple[float, float] | None:
    """Unit horizontal vector along (vx, vy); None for a (near) zero or non-finite vector."""
    n = math.hypot(vx, vy)
    if not math.isfinite(n) or n < 1e-9:
        return None
    return vx / n, vy / n


def strike_direction(operation: str, ball1_xy: tuple[float, float],
                     rest1_xy: tuple[float, float], target_xy: tuple[float, float] | None,
                     ball2_xy: tuple[float, float] | None) -> tuple[float, float] | None:
    """Horizontal unit strike direction u (the racket pushes ball 1 along +u), per operation.

    - "target" (section 5, operation 1): along the line through ball 1's rest position
      and the target, towards the target: u = (x_c - x_b, y_c - y_b) / |.|.
    - "ball" (operation 2): from ball 1 at t_s towards ball 2 at t_s + tau:
      u = (P2(t_s + tau) - P1(t_s)) / |.|.
    - "combo" (operation 3): from ball 1 at t_s towards the target:
      u = (x_c - x1(t_s), y_c - y1(t_s)) / |.| (the paper: the racket moves along the line
      through (x_c, y_c) and the first ball).
    None when the points coincide or the operation lacks its target/ball.
    """
    if operation == "target":
        if target_xy is None:
            return None
        return unit_xy(target_xy[0] - rest1_xy[0], target_xy[1] - rest1_xy[1])
    if operation == "ball":
        if ball2_xy is None:
            return None
        return unit_xy(ball2_xy[0] - ball1_xy[0], ball2_xy[1] - ball1_xy[1])
    if operation == "combo":
        if target_xy is None:
            return None
        return unit_xy(target_xy[0] - ball1_xy[0], target_xy[1] - ball1_xy[1])
    return None


def racket_normal(direction_xy: tuple[float, float], dx: float, dy: float,
                  string_length_m: float) -> Vec:
    """Unit racket normal n in the plane tangent to the ball's sphere at the strike point.

    The aiming fixes n_x : n_y = u_x : u_y and their signs (n_x u_x + n_y u_y > 0: the
    normal points along the strike, away from the arm). Tangency to the sphere of radius
    l about the pivot: n . (ball - pivot) = 0 with ball - pivot = (dx, dy, -h),
    h = sqrt(l^2 - dx^2 - dy^2), i.e. (z up)

        n_x dx + n_y dy - n_z h = 0   =>   n_z = (u . d) / h  (before normalisation).

    The paper writes n_x dx + n_y dy + n_z sqrt(l^2 - dx^2 - dy^2) = 0: its z there is the
    depth below the pivot (z down); our n_z is minus the paper's. A ball deflected along
    the strike (u . d > 0) is struck slightly upwards, one deflected against it slightly
    downwards; either way the string neither slackens nor is jerked.
    """
    ux, uy = direction_xy
    h = math.sqrt(max(string_length_m ** 2 - dx * dx - dy * dy, 1e-12))
    nz = (ux * dx + uy * dy) / h
    a = 1.0 / math.sqrt(1.0 + nz * nz)
    return np.array([a * ux, a * uy, a * nz])


def tangent_residual(normal: Vec, dx: float, dy: float, string_length_m: float) -> float:
    """The paper's tangency residual in its z-down form, n_x dx + n_y dy + n'_z h with
    n'_z = -n_z (0 for a normal in the tangent plane)."""
    h = math.sqrt(max(string_length_m ** 2 - dx * dx - dy * dy, 0.0))
    return float(normal[0] * dx + normal[1] * dy - normal[2] * h)


def contact_point(centre: Vec, normal: Vec, radius_m: float) -> Vec:
    """Racket face centre at the impact: the ball centre minus R along the normal, so the
    plate (moving along +n) touches the ball at its point nearest the arm."""
    return np.asarray(centre, dtype=float) - radius_m * np.asarray(normal, dtype=float)


def stroke_points(contact: Vec, normal: Vec, half_length_m: float = 0.20) -> tuple[Vec, Vec]:
    """(P0, P1) on the strike line through the contact point along the racket normal:
    P0 = c - L n (start, behind the ball), P1 = c + L n (stop); |P0P1| = 2L (paper: 40 cm)
    with the impact at the middle. The racket moves along its own normal, whose horizontal
    projection is the strike direction."""
    c = np.asarray(contact, dtype=float)
    n = np.asarray(normal, dtype=float)
    return c - half_length_m * n, c + half_length_m * n


def to_base_frame(arm: Puma560, point_m: Vec, vector: Vec | None = None
                  ) -> tuple[Vec, Vec | None]:
    """A stand-frame point (and optionally a free vector) in the arm's base frame O1XYZ,
    with the arm model's base placement: p_b = R^T (p_s - t), v_b = R^T v_s (paper
    section 6: X = X0 + a_ij (dx, dy, z))."""
    p = arm.stand_to_base_point(point_m)
    v = None if vector is None else arm.stand_to_base_vector(vector)
    return p, v


def bisector_plane(rest1_xy: tuple[float, float], rest2_xy: tuple[float, float]
                   ) -> tuple[tuple[float, float], float]:
    """The vertical plane bisecting the rest positions (paper, improved aiming of operation 2):

        (x_b - x_b0) x + (y_b - y_b0) y = (x_b^2 + y_b^2 - x_b0^2 - y_b0^2) / 2,

    returned normalised as (unit normal m pointing from ball 1's rest to ball 2's, offset c)
    so that the signed distance of a point p is m . p - c (> 0 on ball 2's side)."""
    ex, ey = rest2_xy[0] - rest1_xy[0], rest2_xy[1] - rest1_xy[1]
    d = math.hypot(ex, ey)
    mx, my = ex / d, ey / d
    c = 0.5 * (rest2_xy[0] ** 2 + rest2_xy[1] ** 2 - rest1_xy[0] ** 2 - rest1_xy[1] ** 2) / d
    return (mx, my), c


# --------------------------------------------------------------------------- speeds
def target_ball_speed(s0_m: float, s_hit_m: float, omega_rad_s: float,
                      arrival_speed_m_s: float) -> float:
    """Speed ball 1 needs right after the strike to reach ``s_hit_m`` along the strike line
    with ``arrival_speed_m_s`` left, starting at ``s0_m`` (both signed distances from its
    rest position along u): the linear pendulum's energy along the line,
    v0^2 + w^2 s0^2 = v_hit^2 + w^2 s_hit^2 (damping over < 1 s neglected)."""
    v2 = arrival_speed_m_s ** 2 + omega_rad_s ** 2 * (s_hit_m ** 2 - s0_m ** 2)
    return math.sqrt(max(v2, 0.0))


def required_velocity(d0: tuple[float, float], d_arrive: tuple[float, float],
                      flight_s: float, alpha_per_s: float, omega_rad_s: float
                      ) -> tuple[float, float] | None:
    """Horizontal velocity a ball needs at deflection d0 so that the linear model (3.1) puts it
    at deflection ``d_arrive`` after ``flight_s`` (shooting, both axes independent):

        d(T) = e^{-aT} [d0 (cos wT + (a/w) sin wT) + (v0/w) sin wT]
        =>  v0 = w (d_arrive e^{aT} - d0 (cos wT + (a/w) sin wT)) / sin wT.

    None when sin wT ~ 0 (flight of half a period: every speed arrives at the mirror point)."""
    a, w, t = alpha_per_s, omega_rad_s, flight_s
    s = math.sin(w * t)
    if abs(s) < 1e-3 or t <= 0.0:
        return None
    c = math.cos(w * t) + (a / w) * s
    ea = math.exp(a * t)
    return (w * (d_arrive[0] * ea - d0[0] * c) / s, w * (d_arrive[1] * ea - d0[1] * c) / s)


def racket_speed_for(ball_normal_speed_after: float, ball_normal_speed_before: float,
                     restitution: float) -> float:
    """Racket speed V along n that gives the ball the normal speed v'_n after the impact:
    a kinematic (infinitely massive) plate and Newton's law v'_n - V = -e (v_n - V)
    give V = (v'_n + e v_n) / (1 + e)."""
    return (ball_normal_speed_after + restitution * ball_normal_speed_before) / (1.0 + restitution)


def ball_after_racket(v_in: Vec, normal: Vec, string_axis: Vec, racket_speed: float,
                      restitution: float, friction: float, spin_inertia_factor: float) -> Vec:
    """Ball-centre velocity right after the racket (kinematic plate moving at V n) hits it.

    The law of ``swingstrike.sim.contact`` (single-phase Routh): relative velocity
    v_rel = v - V n, v_n = v_rel . n < 0; the ball's only free rotation is about its string
    u, so the contact point's inverse mass is K = (1/m)(I + w w^T / k), w = n x u (unit).
    Sticking impulse J/m = (I - w w^T / (1 + k)) (-e v_n n - v_rel) if inside the friction
    cone |J_t| <= mu J_n; otherwise sliding, J/m = -(1 + e) v_n (n - mu t), t the slip
    direction. The ball's spin about its string before the impact is unknown and taken as 0.
    Returns v + J/m (m/s); v itself when the racket does not catch up (v_n >= 0).
    """
    v = np.asarray(v_in, dtype=float)
    n = np.asarray(normal, dtype=float)
    v_rel = v - racket_speed * n
    vn = float(v_rel @ n)
    if vn >= 0.0:
        return v.copy()
    w = _cross(n, np.asarray(string_axis, dtype=float))
    wn = math.sqrt(float(w @ w))
    w = w / wn if wn > 1e-12 else w
    target = -restitution * vn * n - v_rel
    j = target - w * (float(w @ target) / (1.0 + spin_inertia_factor))
    jn = float(j @ n)
    jt = j - jn * n
    if jn > 0.0 and math.sqrt(float(jt @ jt)) <= friction * jn:
        return v + j
    vt = v_rel - vn * n
    vtn = math.sqrt(float(vt @ vt))
    t = vt / vtn if vtn > 1e-12 else np.zeros(3)
    return v - (1.0 + restitution) * vn * (n - friction * t)


def string_axis(ball: BallGeometry, dx: float, dy: float) -> Vec:
    """Unit vector from the ball centre to its pivot (the string direction), (-dx, -dy, h) / l."""
    l = ball.string_length_m
    h = math.sqrt(max(l * l - dx * dx - dy * dy, 0.0))
    return np.array([-dx, -dy, h]) / l


def aim_racket(v_in: Vec, dx: float, dy: float, ball: BallGeometry, want_xy: tuple[float, float],
               impact: ImpactConfig, line_xy: tuple[float, float] | None = None,
               iterations: int = 4) -> tuple[Vec, float, Vec] | None:
    """Racket normal n, racket speed V and the predicted ball velocity after the impact.

    ``want_xy``: the horizontal velocity ball 1 should leave with. With ``line_xy`` given
    (the paper's aiming) the normal's horizontal direction is that unit vector and only the
    speed along it is matched: (v' . u) = (want . u). Without it (ours, "compensate") the
    normal's horizontal direction is chosen too, so that the whole horizontal velocity
    after the impact equals ``want_xy``: v' = v + J/m with J/m = a n + f (a: the normal part,
    f: the friction part, which depends weakly on n and V), so n_h ~ want - v_h - f_h;
    a few fixed-point iterations of (n, V) -> f converge (friction is a correction).
    Either normal satisfies the tangent-plane condition (:func:`racket_normal`).
    None when no racket speed > 0 does it.
    """
    e, mu, k = impact.racket_restitution, impact.racket_friction, impact.spin_inertia_factor
    u_axis = string_axis(ball, dx, dy)
    v = np.asarray(v_in, dtype=float)
    wx, wy = want_xy
    f = np.zeros(3)
    n = None
    speed = 0.0
    for _ in range(max(1, iterations)):
        if line_xy is not None:
            dir_xy = line_xy
        else:
            dir_xy = unit_xy(wx - v[0] - f[0], wy - v[1] - f[1])
            if dir_xy is None:
                return None
        n = racket_normal(dir_xy, dx, dy, ball.string_length_m)
        nh = math.hypot(n[0], n[1])
        if line_xy is not None:
            ux, uy = line_xy
            # (v + a n + f) . u = want . u  (n . u = nh for n along u)
            a = ((wx - v[0] - f[0]) * ux + (wy - v[1] - f[1]) * uy) / nh
        else:
            a = math.hypot(wx - v[0] - f[0], wy - v[1] - f[1]) / nh
        # the normal velocity change a = (1 + e) (V - v_n)
        vn = float(v @ n)
        speed = vn + a / (1.0 + e)
        if a <= 0.0 or speed <= 0.0:
            return None
        after = ball_after_racket(v, n, u_axis, speed, e, mu, k)
        dv = after - v
        f = dv - float(dv @ n) * n
    assert n is not None
    return n, speed, ball_after_racket(v, n, u_axis, speed, e, mu, k)


def ball_after_ball(v1: Vec, v2: Vec, line: Vec, restitution: float) -> tuple[Vec, Vec]:
    """Velocities after a frictionless collision of two equal balls along the unit line of
    centres ``line`` (from ball 1 to ball 2): each gets (1 + e)/2 of the relative normal
    velocity, v2' = v2 + (1 + e)/2 ((v1 - v2) . m) m, v1' = v1 - the same."""
    m = np.asarray(line, dtype=float)
    rel = float((np.asarray(v1) - np.asarray(v2)) @ m)
    if rel <= 0.0:
        return np.asarray(v1, dtype=float), np.asarray(v2, dtype=float)
    dv = 0.5 * (1.0 + restitution) * rel * m
    return np.asarray(v1, dtype=float) - dv, np.asarray(v2, dtype=float) + dv
