"""The paper's linear model (3.1), fitted in O(1) per pseudo-measurement; gate, strike detection."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from math import cos, exp, hypot, sin, sqrt

import numpy as np

from swingstrike.estimation.model import MotionModel, position_sigma_at, deflection_at


@dataclass(frozen=True)
class LinearFitConfig:
    """Options of the per-ball linear fit and of its measurement gate.

    reepoch_after_s: the epoch moves to the newest measurement once it is this far ahead,
      so tau = t - epoch stays small whatever the clock reads (sums rescaled exactly).
    memory_s: None keeps every measurement of the current motion with equal weight (the
      paper); a number weights a measurement by exp(-(t_now - t_i) / memory_s).
    prior_sigma_m, prior_weight: the per-coordinate residual sigma is
      sqrt((RSS + w0 s0^2) / (dof + w0)): a prior of w0 degrees of freedom at s0, so a
      fit of 3 measurements (dof 2) does not claim an absurd accuracy.
    min_measurements, init_window_s: a model is published once this many measurements
      lie within init_window_s (the paper: 3 frames within 0.5 s), and the start is
      self-consistent (residual RMS <= start_rms_max_m).
    gate_sigma, gate_floor_m: a measurement is an outlier when its distance from the
      prediction exceeds max(gate_sigma * sqrt(2 sigma_res^2 + sigma_pred^2), gate_floor_m)
      (2D distance; sigma_pred from the published model's covariance).
    jump_run, jump_min_span_s: this many consecutive outliers, spanning at least
      jump_min_span_s, that fit one new free motion (residual RMS <= start_rms_max_m) mean a
      strike or collision: the fit restarts on them. The span keeps the test the paper's at
      any field rate: 3 fields span 80 ms at 25 fields/s, but 4 ms at 500, where any short
      glitch of the tracker (a ball behind a string, a wrong blob for a few fields) is a
      "free motion" of three nearly collinear points.
    window_max: accepted measurements of the current motion kept (for the nonlinear fit).
    """

    reepoch_after_s: float = 1.0
    memory_s: float | None = None
    prior_sigma_m: float = 3e-4
    prior_weight: float = 2.0
    min_measurements: int = 3
    init_window_s: float = 0.5
    start_rms_max_m: float = 0.003
    gate_sigma: float = 5.0
    gate_floor_m: float = 0.006
    jump_run: int = 3
    jump_min_span_s: float = 0.06
    window_max: int = 128

    def __post_init__(self) -> None:
        if self.min_measurements < 2:
            raise ValueError("LinearFitConfig.min_measurements must be >= 2 "
                             "(4 params, 2 numbers per measurement)")
        if self.jump_run < 2:
            raise ValueError("LinearFitConfig.jump_run must be >= 2")
        if not 0.0 <= self.jump_min_span_s <= 1.0:
            raise ValueError("LinearFitConfig.jump_min_span_s must be in [0, 1] s")
        if not self.reepoch_after_s > 0.0:
            raise ValueError("LinearFitConfig.reepoch_after_s must be > 0")
        if self.memory_s is not None and not self.memory_s > 0.0:
            raise ValueError("LinearFitConfig.memory_s must be None or > 0")


class LinearFit:
    """Least squares for c1..c4 of (3.1) with alpha, omega known, from accumulated normal equations.

    With tau_i = t_i - t0 (t0 the epoch), u_i = exp(-alpha tau_i) cos(omega tau_i),
    v_i = exp(-alpha tau_i) sin(omega tau_i), the paper's normal equations

        [Suu Suv] [c1]   [Sux]        [Suu Suv] [c3]   [Suy]
        [Suv Svv] [c2] = [Svx],       [Suv Svv] [c4] = [Svy]

    share one 2 x 2 Gram matrix G for x and y. Each measurement adds to the sums: O(1).

    Re-epoching to t0' = t0 + D is exact: w = (u, v) becomes w' = exp(alpha D) M w with
    M = [[cos omega D, sin omega D], [-sin omega D, cos omega D]], so G' = exp(2 alpha D) M G M^T,
    S_w' = exp(alpha D) M S_w and the solution c' = exp(-alpha D) M c. The sums of
    squares Sxx, Syy do not change.

    Residual sum of squares RSS = Sxx + Syy - c . S_w (the LS identity). Covariance of
    (c1, c2) and of (c3, c4): sigma^2 G^-1 each (x and y independent), sigma from RSS
    with a prior (see :class:`LinearFitConfig`).
    """

    def __init__(self, alpha_per_s: float, omega_rad_s: float,
                 config: LinearFitConfig | None = None) -> None:
        self.alpha = float(alpha_per_s)
        self.omega = float(omega_rad_s)
        self.config = config or LinearFitConfig()
        self._forget = (None if self.config.memory_s is None else 1.0 / self.config.memory_s)
        self.reset()

    def reset(self) -> None:
        """Forget every measurement."""
        self.epoch_s = 0.0
        self.n = 0
        self.first_s = 0.0
        self.last_s = 0.0
        self._suu = self._suv = self._svv = 0.0
        self._sux = self._svx = self._suy = self._svy = 0.0
        self._sxx = self._syy = 0.0
        self._sw = 0.0
        self._c: tuple[float, float, float, float] | None = None

    # ---- accumulation -----------------------------------------------------------------

    def add(self, t_s: float, dx_m: float, dy_m: float) -> None:
        """Add pseudo-measurement (t, dx, dy): O(1). Times must not decrease."""
        if self.n == 0:
            self.epoch_s = t_s
            self.first_s = t_s
        else:
            if self._forget is not None and t_s > self.last_s:
                self._scale(exp(-(t_s - self.last_s) * self._forget))
            if t_s - self.epoch_s > self.config.reepoch_after_s:
                self.set_epoch(t_s)
        self.last_s = t_s
        tau = t_s - self.epoch_s
        e = exp(-self.alpha * tau)
        wt = self.omega * tau
        u = e * cos(wt)
        v = e * sin(wt)
        self._suu += u * u
        self._suv += u * v
        self._svv += v * v
        self._sux += u * dx_m
        self._svx += v * dx_m
        self._suy += u * dy_m
        self._svy += v * dy_m
        self._sxx += dx_m * dx_m
        self._syy += dy_m * dy_m
        self._sw += 1.0
        self.n += 1
        self._solve()

    def _scale(self, f: float) -> None:
        self._suu *= f
        self._suv *= f
        self._svv *= f
        self._sux *= f
        self._svx *= f
        self._suy *= f
        self._svy *= f
        self._sxx *= f
        self._syy *= f
        self._sw *= f

    def set_epoch(self, t0_s: float) -> None:
        """Move the epoch to t0_s, rescaling the sums exactly (see the class docstring)."""
        d = t0_s - self.epoch_s
        if d == 0.0:
            return
        f = exp(self.alpha * d)
        c = cos(self.omega * d)
        s = sin(self.omega * d)
        suu, suv, svv = self._suu, self._suv, self._svv
        f2 = f * f
        cc, ss, cs = c * c, s * s, c * s
        self._suu = f2 * (cc * suu + 2.0 * cs * suv + ss * svv)
        self._suv = f2 * (-cs * suu + (cc - ss) * suv + cs * svv)
        self._svv = f2 * (ss * suu - 2.0 * cs * suv + cc * svv)
        sux, svx, suy, svy = self._sux, self._svx, self._suy, self._svy
        self._sux = f * (c * sux + s * svx)
        self._svx = f * (-s * sux + c * svx)
        self._suy = f * (c * suy + s * svy)
        self._svy = f * (-s * suy + c * svy)
        self.epoch_s = t0_s
        self._solve()

    def _solve(self) -> None:
        suu, suv, svv = self._suu, self._suv, self._svv
        det = suu * svv - suv * suv
        if self.n < 2 or not det > 1e-12 * suu * svv:
            self._c = None
            return
        inv = 1.0 / det
        self._c = ((svv * self._sux - suv * self._svx) * inv,
                   (suu * self._svx - suv * self._sux) * inv,
                   (svv * self._suy - suv * self._svy) * inv,
                   (suu * self._svy - suv * self._suy) * inv)

    # ---- results ----------------------------------------------------------------------

    @property
    def solved(self) -> bool:
        """True when the normal equations have a unique solution (n >= 2, G regular)."""
        return self._c is not None

    @property
    def params(self) -> tuple[float, float, float, float]:
        """(c1, c2, c3, c4) m at the current epoch."""
        if self._c is None:
            raise ValueError("LinearFit has no solution yet "
                             "(fewer than 2 measurements, or singular)")
        return self._c

    def rss(self) -> float:
        """Residual sum of squares over both coordinates (m^2), weighted if memory_s is set."""
        c1, c2, c3, c4 = self.params
        r = (self._sxx - c1 * self._sux - c2 * self._svx
             + self._syy - c3 * self._suy - c4 * self._svy)
        return r if r > 0.0 else 0.0

    def residual_rms(self) -> float:
        """RMS residual per coordinate (m): sqrt(RSS / (2 n))."""
        return sqrt(self.rss() / (2.0 * self._sw)) if self._sw > 0.0 else 0.0

    def _sigma2(self, rss: float) -> float:
        cfg = self.config
        dof = 2.0 * self._sw - 4.0
        if dof < 0.0:
            dof = 0.0
        return (rss + cfg.prior_weight * cfg.prior_sigma_m ** 2) / (dof + cfg.prior_weight)

    def sigma(self) -> float:
        """Per-coordinate noise sigma (m): sqrt((RSS + w0 s0^2) / (2 n - 4 + w0))."""
        return sqrt(self._sigma2(self.rss()))

    def covariance(self, rss: float | None = None) -> np.ndarray:
        """4 x 4 covariance of (c1, c2, c3, c4): sigma^2 G^-1 in both diagonal blocks."""
        self.params  # raises when unsolved
        s2 = self._sigma2(self.rss() if rss is None else rss)
        det = self._suu * self._svv - self._suv * self._suv
        a, b, d = self._svv / det * s2, -self._suv / det * s2, self._suu / det * s2
        cov = np.zeros((4, 4))
        cov[0, 0] = cov[2, 2] = a
        cov[0, 1] = cov[1, 0] = cov[2, 3] = cov[3, 2] = b
        cov[1, 1] = cov[3, 3] = d
        return cov

    def predict(self, t_s: float) -> tuple[float, float]:
        """Deflection (dx, dy) m predicted at t_s."""
        c1, c2, c3, c4 = self.params
        tau = t_s - self.epoch_s
        e = exp(-self.alpha * tau)
        c = cos(self.omega * tau)
        s = sin(self.omega * tau)
        return e * (c1 * c + c2 * s), e * (c3 * c + c4 * s)

    def state(self, t_s: float) -> tuple[float, float, float, float]:
        """Deflection and velocity (dx, dy, vx, vy) predicted at t_s (m, m/s)."""
        c1, c2, c3, c4 = self.params
        a, w = self.alpha, self.omega
        tau = t_s - self.epoch_s
        e = exp(-a * tau)
        c = cos(w * tau)
        s = sin(w * tau)
        return (e * (c1 * c + c2 * s), e * (c3 * c + c4 * s),
                e * ((w * c2 - a * c1) * c - (w * c1 + a * c2) * s),
                e * ((w * c4 - a * c3) * c - (w * c3 + a * c4) * s))

    def amplitude(self, t_s: float) -> float:
        """sqrt(A^2 + B^2) m at t_s, A, B the semi-axes of the orbit: exp(-alpha tau) |c|."""
        c1, c2, c3, c4 = self.params
        return exp(-self.alpha * (t_s - self.epoch_s)) * sqrt(c1 * c1 + c2 * c2 + c3 * c3 + c4 * c4)

    def model(self, ball: int, rest_x_m: float, rest_y_m: float) -> MotionModel:
        """The fit as a published linear :class:`MotionModel` (epoch = the fit's epoch)."""
        rss = self.rss()
        return MotionModel(
            "linear", ball, self.epoch_s, self.alpha, self.omega, np.array(self.params),
            rest_x_m, rest_y_m, self.covariance(rss), sqrt(rss / (2.0 * self._sw)),
            self.n, self.first_s, self.last_s)


#: Outcomes of :meth:`BallFit.add`.
ACCEPTED = "accepted"
PENDING = "pending"              # accepted, but fewer than min_measurements (nothing to publish)
OUTLIER = "outlier"              # rejected by the gate
INCONSISTENT_START = "inconsistent_start"  # the first measurements disagreed: oldest dropped
STRIKE = "strike_restart"        # a run of outliers fitting a new motion: fit restarted on it


class BallFit:
    """One ball's current motion: the linear fit, the measurement gate, strike detection, start-up.

    Keeps the accepted measurements of the current motion (up to window_max) for the
    nonlinear fit and for restarts. A measurement passes the gate when
    |m - p(t)| <= max(gate_sigma sqrt(2 sigma_res^2 + sigma_pred(t)^2), gate_floor_m), p and
    sigma_res of the reference model (the published one, linear or nonlinear). A run of
    jump_run consecutive rejected measurements spanning jump_min_span_s that one fresh
    linear fit explains to start_rms_max_m is a new free motion after a strike or a
    collision: the fit restarts on it (isolated outliers never reach the sums).
    """

    def __init__(self, alpha_per_s: float, omega_rad_s: float,
                 config: LinearFitConfig | None = None) -> None:
        self.config = config or LinearFitConfig()
        self.fit = LinearFit(alpha_per_s, omega_rad_s, self.config)
        self.recent: deque[tuple[float, float, float]] = deque(maxlen=self.config.window_max)
        self._run: list[tuple[float, float, float]] = []
        self.segment = 0  # incremented at every restart

    def restart(self, seed: list[tuple[float, float, float]] | None = None,
                new_motion: bool = True) -> None:
        """Forget the current motion; start again from ``seed`` measurements (if any).

        new_motion=False for a start-up trim (same motion, fewer measurements).
        """
        self.fit.reset()
        self.recent.clear()
        self._run = []
        if new_motion:
            self.segment += 1
        for t, dx, dy in seed or ():
            self.fit.add(t, dx, dy)
            self.recent.append((t, dx, dy))

    @property
    def ready(self) -> bool:
        """True when a model may be published (min_measurements accepted and consistent)."""
        return self.fit.n >= self.config.min_measurements and self.fit.solved

    def gate_radius(self, reference: MotionModel | None, t_s: float) -> float:
        """Gate radius (m) at t_s: max(gate_sigma sqrt(2 sigma^2 + sigma_pred^2), floor).

        sigma: the reference model's residual RMS (the published model, which may be
        nonlinear: on a long 50 cm swing the linear fit's own residuals grow to
        centimetres and would open the gate), else the linear fit's sigma.
        """
        cfg = self.config
        if reference is not None:
            s2 = 2.0 * reference.residual_rms_m ** 2 + position_sigma_at(reference, t_s) ** 2
        else:
            s2 = 2.0 * self.fit.sigma() ** 2
        r = cfg.gate_sigma * sqrt(s2)
        return r if r > cfg.gate_floor_m else cfg.gate_floor_m

    def innovation(self, reference: MotionModel | None, t_s: float, dx_m: float, dy_m: float
                   ) -> float:
        """Distance (m) from the measurement to the prediction (reference model, else own fit)."""
        if reference is not None:
            px, py = deflection_at(reference, t_s)
        else:
            px, py = self.fit.predict(t_s)
        return hypot(dx_m - px, dy_m - py)

    def gate(self, reference: MotionModel | None, t_s: float, dx_m: float, dy_m: float
             ) -> tuple[float, float]:
        """(innovation, gate radius) m of a measurement, as :meth:`add` tests them."""
        return self.innovation(reference, t_s, dx_m, dy_m), self.gate_radius(reference, t_s)

    def add(self, t_s: float, dx_m: float, dy_m: float, reference: MotionModel | None = None,
            gate: tuple[float, float] | None = None) -> str:
        """Offer pseudo-measurement (t, dx, dy); returns one of the outcome strings of this module.

        ``gate``: the result of :meth:`gate` for this measurement, if already computed.
        """
        cfg = self.config
        if self.ready:
            e, radius = gate if gate is not None else self.gate(reference, t_s, dx_m, dy_m)
            if e > radius:
                return self._outlier(t_s, dx_m, dy_m)
            self._run = []
            self._accept(t_s, dx_m, dy_m)
            return ACCEPTED
        # starting up: keep only measurements within init_window_s
        if self.fit.n and t_s - self.fit.first_s > cfg.init_window_s:
            keep = [m for m in self.recent if t_s - m[0] <= cfg.init_window_s]
            self.restart(keep, new_motion=False)
        self._accept(t_s, dx_m, dy_m)
        if self.fit.n < cfg.min_measurements:
            return PENDING
        if not self.fit.solved or self.fit.residual_rms() > cfg.start_rms_max_m:
            keep = list(self.recent)[1:]
            self.restart(keep, new_motion=False)
            return INCONSISTENT_START
        return ACCEPTED

    def _accept(self, t_s: float, dx_m: float, dy_m: float) -> None:
        self.fit.add(t_s, dx_m, dy_m)
        self.recent.append((t_s, dx_m, dy_m))

    def _outlier(self, t_s: float, dx_m: float, dy_m: float) -> str:
        cfg = self.config
        self._run.append((t_s, dx_m, dy_m))
        # the newest jump_run outliers, or more of them until they span jump_min_span_s
        k = len(self._run) - cfg.jump_run
        while k > 0 and t_s - self._run[k][0] < cfg.jump_min_span_s:
            k -= 1
        if k < 0 or t_s - self._run[k][0] < cfg.jump_min_span_s:
            return OUTLIER
        run = self._run[k:]
        trial = LinearFit(self.fit.alpha, self.fit.omega, cfg)
        for m in run:
            trial.add(*m)
        if trial.solved and trial.residual_rms() <= cfg.start_rms_max_m:
            self.restart(run)
            return STRIKE
        self._run = run[1:]
        return OUTLIER
