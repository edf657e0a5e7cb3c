"""The published motion model of one ball, and the one implementation of evaluating it."""

from __future__ import annotations

from dataclasses import dataclass, field
from math import cos, exp, floor, sin, sqrt
from typing import Any

import numpy as np

from swingstrike.estimation.dynamics import PendulumParams, acceleration, constants, rk4_step

KINDS = ("linear", "nonlinear")

#: Seconds of trajectory table first built for the nonlinear kind (then it doubles as needed:
#: the tracker's first look, two fields ahead, needs 3 nodes: ~10 us; a 5 s planner query ~0.5 ms).
_TABLE_BLOCK_S = 0.1
#: The table never grows beyond this many seconds either side of the epoch.
_TABLE_LIMIT_S = 120.0


@dataclass(eq=False)
class MotionModel:
    """Motion model of one ball, as the estimator publishes it (paper section 3, and beyond).

    Times are float seconds of the monotonic clock; tau = t - epoch_s.

    kind "linear" (3.1): params = (c1, c2, c3, c4) m at the epoch,
        dx(tau) = exp(-alpha tau) (c1 cos omega tau + c2 sin omega tau),
        dy(tau) = exp(-alpha tau) (c3 cos omega tau + c4 sin omega tau).
    kind "nonlinear": params = (dx0, dy0, vx0, vy0), the deflection (m) and velocity (m/s)
        at the epoch; the motion is the spherical pendulum of
        :func:`swingstrike.estimation.dynamics.acceleration` with string_length_m,
        alpha_per_s, g/l = omega^2 + alpha^2 and quad_drag_per_m, integrated by RK4 with
        step step_s on the grid epoch + j step_s (a table built lazily, then cubic
        Hermite interpolation between nodes).

    covariance: 4 x 4 covariance of params (row-major when flattened), from the fit
    residuals. residual_rms_m: RMS of the fit residuals per coordinate. n_measurements:
    pseudo-measurements in the fit; first_time_s, last_time_s: their time span.
    rest_x_m, rest_y_m: the rest position, stand frame; positions returned by
    :func:`evaluate` are absolute (rest + deflection).

    Treat it as immutable: params and covariance are read-only arrays, and the scalar
    paths cache Python floats and the nonlinear trajectory table on the object at
    construction, so derive a changed model with ``dataclasses.replace`` (which re-runs
    the constructor), never by assigning fields. (Not a frozen dataclass only because
    that costs 5 us per construction, once per measurement in the estimator.)
    """

    kind: str
    ball: int
    epoch_s: float
    alpha_per_s: float
    omega_rad_s: float
    params: np.ndarray
    rest_x_m: float
    rest_y_m: float
    covariance: np.ndarray
    residual_rms_m: float
    n_measurements: int
    first_time_s: float
    last_time_s: float
    string_length_m: float = 0.0
    quad_drag_per_m: float = 0.0
    step_s: float = 0.04
    _p: tuple[float, float, float, float] = field(init=False, repr=False)
    _csum: tuple[float, float, float] = field(init=False, repr=False)
    _table: _Table | None = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"MotionModel.kind must be one of {KINDS}, got {self.kind!r}")
        params = np.array(self.params, dtype=float)
        cov = np.array(self.covariance, dtype=float)
        if params.shape != (4,):
            params = params.reshape(4)
        if cov.shape != (4, 4):
            cov = cov.reshape(4, 4)
        params.flags.writeable = False
        cov.flags.writeable = False
        if self.kind == "nonlinear":
            if not self.string_length_m > 0.0:
                raise ValueError("a nonlinear MotionModel needs string_length_m > 0")
            if not self.step_s > 0.0:
                raise ValueError("a nonlinear MotionModel needs step_s > 0")
        self.params = params
        self.covariance = cov
        p = params.tolist()
        self._p = (p[0], p[1], p[2], p[3])
        c = cov.ravel().tolist()
        # sums over the x-axis and y-axis param pairs (i, j), in the params' order:
        # linear (c1, c2 | c3, c4), nonlinear (dx0, vx0 | dy0, vy0)
        if self.kind == "linear":
            self._csum = (c[0] + c[10], c[1] + c[11], c[5] + c[15])
        else:
            self._csum = (c[0] + c[5], c[2] + c[7], c[10] + c[15])
        self._table = None

    def pendulum(self) -> PendulumParams:
        """The pendulum constants of the nonlinear kind."""
        return PendulumParams(self.string_length_m, self.alpha_per_s, self.omega_rad_s,
                              self.quad_drag_per_m)

    def to_fields(self) -> dict[str, Any]:
        """Plain fields (str, int, float, flat float lists) for a protobuf or TOML mapping."""
        return {
            "kind": self.kind,
            "ball": int(self.ball),
            "epoch_s": float(self.epoch_s),
            "alpha_per_s": float(self.alpha_per_s),
            "omega_rad_s": float(self.omega_rad_s),
            "params": [float(v) for v in self.params],
            "rest_x_m": float(self.rest_x_m),
            "rest_y_m": float(self.rest_y_m),
            "covariance": [float(v) for v in self.covariance.reshape(16)],
            "residual_rms_m": float(self.residual_rms_m),
            "n_measurements": int(self.n_measurements),
            "first_time_s": float(self.first_time_s),
            "last_time_s": float(self.last_time_s),
            "string_length_m": float(self.string_length_m),
            "quad_drag_per_m": float(self.quad_drag_per_m),
            "step_s": float(self.step_s),
        }

    @classmethod
    def from_fields(cls, fields: dict[str, Any]) -> MotionModel:
        """Inverse of :meth:`to_fields` (covariance as a flat row-major list of 16)."""
        names = ("kind", "ball", "epoch_s", "alpha_per_s", "omega_rad_s", "params", "rest_x_m",
                 "rest_y_m", "covariance", "residual_rms_m", "n_measurements", "first_time_s",
                 "last_time_s", "string_length_m", "quad_drag_per_m", "step_s")
        missing = [n for n in names[:13] if n not in fields]
        if missing:
            raise ValueError(f"MotionModel fields missing: {missing}")
        kw = {n: fields[n] for n in names if n in fields}
        params = np.asarray(kw["params"], dtype=float)
        cov = np.asarray(kw["covariance"], dtype=float)
        if params.size != 4 or cov.size != 16:
            raise ValueError(f"MotionModel needs 4 params and 16 covariance entries, got "
                             f"{params.size} and {cov.size}")
        kw["params"] = params
        kw["covariance"] = cov.reshape(4, 4)
        return cls(**kw)


class _Table:
    """RK4 nodes of a nonlinear model at tau_j = j h (j >= 0 forward list, j <= 0 backward list).

    Each node holds (x, y, vx, vy, ax, ay); between nodes the position is the cubic
    Hermite interpolant of (x, v) and the velocity that of (v, a): error about
    h^4 omega^4 A / 384 = 7e-8 m at h = 0.04 s, A = 0.5 m.
    """

    __slots__ = ("h", "inv_h", "consts", "f", "b", "_arrays")

    def __init__(self, m: MotionModel) -> None:
        self.h = m.step_s
        self.inv_h = 1.0 / m.step_s
        self.consts = constants(m.pendulum())
        x, y, vx, vy = m._p
        if not x * x + y * y < self.consts[0]:
            raise ValueError(f"nonlinear model deflection ({x}, {y}) is off its sphere")
        ax, ay = acceleration(x, y, vx, vy, *self.consts)
        node = (x, y, vx, vy, ax, ay)
        self.f: list[tuple[float, ...]] = [node]
        self.b: list[tuple[float, ...]] = [node]
        self._arrays: tuple[int, int, np.ndarray] | None = None

    def _extend(self, nodes: list[tuple[float, ...]], h: float, count: int) -> None:
        l2, g, ta, beta = self.consts
        x, y, vx, vy, ax, ay = nodes[-1]
        try:
            for _ in range(count):
                x, y, vx, vy, _, _ = rk4_step(x, y, vx, vy, h, l2, g, ta, beta, ax, ay)
                ax, ay = acceleration(x, y, vx, vy, l2, g, ta, beta)
                nodes.append((x, y, vx, vy, ax, ay))
        except (ValueError, ZeroDivisionError, OverflowError):   # sqrt of a negative
            raise ValueError("nonlinear model left the pendulum's sphere: "
                             "its params are not physical") from None

    def cover(self, j_lo: int, j_hi: int) -> None:
        """Make nodes j_lo..j_hi exist, growing each side by at least its length (doubling)."""
        limit = int(_TABLE_LIMIT_S * self.inv_h)
        if j_hi > limit or -j_lo > limit:
            raise ValueError(f"nonlinear model evaluated more than {_TABLE_LIMIT_S} s "
                             "from its epoch")
        block = max(1, int(_TABLE_BLOCK_S * self.inv_h))
        need = j_hi - (len(self.f) - 1)
        if need > 0:
            self._extend(self.f, self.h, max(need, block, len(self.f) - 1))
        need = -j_lo - (len(self.b) - 1)
        if need > 0:
            self._extend(self.b, -self.h, max(need, block, len(self.b) - 1))

    def node(self, j: int) -> tuple[float, ...]:
        return self.f[j] if j >= 0 else self.b[-j]

    def arrays(self) -> tuple[int, np.ndarray]:
        """(offset, nodes) with nodes[j + offset] = node j, as a (n, 6) array (cached)."""
        nb, nf = len(self.b), len(self.f)
        if self._arrays is None or self._arrays[0] != nb or self._arrays[1] != nf:
            rows = self.b[:0:-1] + self.f
            self._arrays = (nb, nf, np.asarray(rows, dtype=float))
        return nb - 1, self._arrays[2]


def _table(m: MotionModel) -> _Table:
    t = m._table
    if t is None:
        t = _Table(m)
        m._table = t
    return t


def _nonlinear_state(m: MotionModel, t_s: float) -> tuple[float, float, float, float]:
    tab = _table(m)
    s = (t_s - m.epoch_s) * tab.inv_h
    j = floor(s)
    u = s - j
    if j < 0 and -j >= len(tab.b) or j + 1 >= len(tab.f):
        tab.cover(j, j + 1)
    x0, y0, vx0, vy0, ax0, ay0 = tab.node(j)
    x1, y1, vx1, vy1, ax1, ay1 = tab.node(j + 1)
    h = tab.h
    um = 1.0 - u
    h00 = (1.0 + 2.0 * u) * um * um
    h10 = u * um * um * h
    h01 = u * u * (3.0 - 2.0 * u)
    h11 = -u * u * um * h
    return (h00 * x0 + h10 * vx0 + h01 * x1 + h11 * vx1,
            h00 * y0 + h10 * vy0 + h01 * y1 + h11 * vy1,
            h00 * vx0 + h10 * ax0 + h01 * vx1 + h11 * ax1,
            h00 * vy0 + h10 * ay0 + h01 * vy1 + h11 * ay1)


def deflection_at(m: MotionModel, t_s: float) -> tuple[float, float]:
    """Fast scalar path: deflection (dx, dy) m from the rest position at time t_s."""
    if m.kind == "linear":
        tau = t_s - m.epoch_s
        w = m.omega_rad_s * tau
        e = exp(-m.alpha_per_s * tau)
        c = cos(w)
        s = sin(w)
        c1, c2, c3, c4 = m._p
        return e * (c1 * c + c2 * s), e * (c3 * c + c4 * s)
    x, y, _, _ = _nonlinear_state(m, t_s)
    return x, y


def position_at(m: MotionModel, t_s: float) -> tuple[float, float]:
    """Fast scalar path: absolute stand-frame position (x, y) m at time t_s (a few us)."""
    dx, dy = deflection_at(m, t_s)
    return m.rest_x_m + dx, m.rest_y_m + dy


def state_at(m: MotionModel, t_s: float) -> tuple[float, float, float, float]:
    """Scalar deflection and velocity (dx, dy, vx, vy) (m, m/s) at time t_s.

    Linear kind: v_x = exp(-alpha tau) [(omega c2 - alpha c1) cos omega tau
    - (omega c1 + alpha c2) sin omega tau], likewise v_y with c3, c4.
    """
    if m.kind == "nonlinear":
        return _nonlinear_state(m, t_s)
    tau = t_s - m.epoch_s
    a, w = m.alpha_per_s, m.omega_rad_s
    e = exp(-a * tau)
    c = cos(w * tau)
    s = sin(w * tau)
    c1, c2, c3, c4 = m._p
    return (e * (c1 * c + c2 * s), e * (c3 * c + c4 * s),
            e * ((w * c2 - a * c1) * c - (w * c1 + a * c2) * s),
            e * ((w * c4 - a * c3) * c - (w * c3 + a * c4) * s))


def _sensitivity(m: MotionModel, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p, q) with d(dx)/d(param_i) = p, d(dx)/d(param_j) = q for the two params of the x axis.

    Linear kind, params (c1, c2): p = e cos, q = e sin (exact). Nonlinear kind, params
    (dx0, vx0): the damped-oscillator transition p = e (cos + alpha/omega sin),
    q = e sin / omega (the linearised dynamics: a few percent off at 50 cm, enough for an
    uncertainty). The y axis is the same with the y params. e = exp(-alpha tau).
    """
    a, w = m.alpha_per_s, m.omega_rad_s
    e = np.exp(-a * tau)
    c = np.cos(w * tau)
    s = np.sin(w * tau)
    if m.kind == "linear":
        return e * c, e * s
    return e * (c + (a / w) * s), e * s / w


def _position_sigma(m: MotionModel, tau: np.ndarray) -> np.ndarray:
    """1-sigma radial position uncertainty sqrt(var_x + var_y) (m) at tau, from the covariance."""
    p, q = _sensitivity(m, tau)
    cpp, cpq, cqq = m._csum
    var = p * p * cpp + 2.0 * p * q * cpq + q * q * cqq
    return np.sqrt(np.maximum(var, 0.0))


def evaluate(m: MotionModel, t_s: float | np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Evaluate a motion model of either kind at time(s) t_s (s).

    Returns pos_xy (n, 2) absolute stand-frame m, vel_xy (n, 2) m/s and sigma_m (n,),
    the 1-sigma radial position uncertainty sqrt(var_x + var_y) propagated from the
    params covariance (see :func:`_sensitivity`). A scalar t gives n = 1.
    """
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    pos, vel = _pos_vel(m, t, True)
    assert vel is not None
    return pos, vel, _position_sigma(m, t - m.epoch_s)


def positions(m: MotionModel, t_s: float | np.ndarray) -> np.ndarray:
    """Positions only, pos_xy (n, 2) absolute stand-frame m, at time(s) t_s (s): what
    :func:`evaluate` returns first, without the velocities and the uncertainty (the root
    searches sample many times)."""
    return _pos_vel(m, np.atleast_1d(np.asarray(t_s, dtype=float)), False)[0]


def _pos_vel(m: MotionModel, t: np.ndarray, with_velocity: bool
             ) -> tuple[np.ndarray, np.ndarray | None]:
    tau = t - m.epoch_s
    pos = np.empty((t.size, 2))
    vel = np.empty((t.size, 2)) if with_velocity else None
    if m.kind == "linear":
        a, w = m.alpha_per_s, m.omega_rad_s
        c1, c2, c3, c4 = m._p
        e = np.exp(-a * tau)
        c = np.cos(w * tau)
        s = np.sin(w * tau)
        pos[:, 0] = m.rest_x_m + e * (c1 * c + c2 * s)
        pos[:, 1] = m.rest_y_m + e * (c3 * c + c4 * s)
        if vel is not None:
            vel[:, 0] = e * ((w * c2 - a * c1) * c - (w * c1 + a * c2) * s)
            vel[:, 1] = e * ((w * c4 - a * c3) * c - (w * c3 + a * c4) * s)
    elif t.size:
        tab = _table(m)
        sj = tau * tab.inv_h
        j = np.floor(sj).astype(np.int64)
        tab.cover(int(j.min()), int(j.max()) + 1)
        off, nodes = tab.arrays()
        u = sj - j
        um = 1.0 - u
        h = tab.h
        h00 = (1.0 + 2.0 * u) * um * um
        h10 = u * um * um * h
        h01 = u * u * (3.0 - 2.0 * u)
        h11 = -u * u * um * h
        n0 = nodes[j + off]
        n1 = nodes[j + off + 1]
        # columns: x y vx vy ax ay
        pos[:, 0] = m.rest_x_m + h00 * n0[:, 0] + h10 * n0[:, 2] + h01 * n1[:, 0] + h11 * n1[:, 2]
        pos[:, 1] = m.rest_y_m + h00 * n0[:, 1] + h10 * n0[:, 3] + h01 * n1[:, 1] + h11 * n1[:, 3]
        if vel is not None:
            vel[:, 0] = h00 * n0[:, 2] + h10 * n0[:, 4] + h01 * n1[:, 2] + h11 * n1[:, 4]
            vel[:, 1] = h00 * n0[:, 3] + h10 * n0[:, 5] + h01 * n1[:, 3] + h11 * n1[:, 5]
    return pos, vel


def position_sigma_at(m: MotionModel, t_s: float) -> float:
    """Scalar 1-sigma radial position uncertainty (m) at t_s (see :func:`evaluate`)."""
    tau = t_s - m.epoch_s
    a, w = m.alpha_per_s, m.omega_rad_s
    e = exp(-a * tau)
    c = cos(w * tau)
    s = sin(w * tau)
    if m.kind == "linear":
        p, q = e * c, e * s
    else:
        p, q = e * (c + (a / w) * s), e * s / w
    cpp, cpq, cqq = m._csum
    var = p * p * cpp + 2.0 * p * q * cpq + q * q * cqq
    return sqrt(var) if var > 0.0 else 0.0
