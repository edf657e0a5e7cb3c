"""Beyond the paper: Gauss-Newton fit of the true spherical-pendulum dynamics to a ball."""

from __future__ import annotations

from dataclasses import dataclass
from math import sqrt
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from swingstrike.estimation.dynamics import PendulumParams, constants, rk4_step
from swingstrike.estimation.model import MotionModel


@dataclass(frozen=True)
class NonlinearConfig:
    """Options of the nonlinear model and its fit.

    step_s: RK4 step of the fit and of the published model's table (0.04 s: 5 um after
      12 s at 50 cm).
    window_s, max_points: the fit uses the most recent accepted measurements of the current
      motion within window_s, at most max_points.
    max_iterations, tol_m: Gauss-Newton stops when the step moves the trajectory by less
      than tol_m over the window (position step + velocity step * window length).
    one_step_m: a first step smaller than this is final without a confirming iteration:
      the problem is nearly linear in the initial state (curvature ~ 1/l), so the error
      left after a Gauss-Newton step of size e is about e^2 / l (4e-8 m at 3e-4 m). With a
      warm start the first step is typically 1e-5..1e-4 m: one iteration per measurement.
    fd_step: finite-difference perturbation of the initial state (m, m/s) for the Jacobian.
    jacobian_step_s: RK4 step of the nominal and perturbed trajectories differenced for
      the Jacobian (coarser than step_s: their integration errors cancel in the difference
      to ~1e-4 relative, which only changes the path of the iteration, by e J-error x step;
      residuals always use step_s).
    prior_sigma_m, prior_weight: residual sigma prior, as in LinearFitConfig.
    renew_m: :class:`NonlinearTrack` keeps its nominal trajectory while the Gauss-Newton
      step from it (same size as tol_m's) stays below this: the step's second-order error
      is then below renew_m^2 / l (0.5 um at 1 mm), far below the 0.3 mm noise, and the
      trajectory is re-integrated through the window only every few seconds.
    """

    step_s: float = 0.04
    window_s: float = 3.0
    max_points: int = 100
    max_iterations: int = 6
    tol_m: float = 1e-7
    one_step_m: float = 3e-4
    fd_step: float = 1e-6
    jacobian_step_s: float = 0.12
    prior_sigma_m: float = 3e-4
    prior_weight: float = 2.0
    renew_m: float = 1e-3


@dataclass(frozen=True)
class NonlinearFitResult:
    """Result of :func:`fit_nonlinear`.

    params: (dx0, dy0, vx0, vy0) at epoch_s (m, m/s); covariance 4 x 4 =
    sigma^2 (J^T J)^-1; residual_rms_m per coordinate; n measurements; iterations of
    Gauss-Newton; converged: the last step was below tol_m.
    """

    params: np.ndarray
    covariance: np.ndarray
    epoch_s: float
    residual_rms_m: float
    n: int
    iterations: int
    converged: bool


class NotPhysical(ValueError):
    """A trajectory left the pendulum's sphere (|d| >= l): the initial state is not physical."""


def _integrate(states: list[tuple[float, float, float, float]], h: float, steps: int,
               consts: tuple[float, float, float, float]) -> np.ndarray:
    """Nodes (x, y, vx, vy) of each trajectory at tau = 0, h, ..., steps h: (n_traj, steps+1, 4)."""
    l2, g, ta, beta = consts
    out = np.empty((len(states), steps + 1, 4))
    for i, (x, y, vx, vy) in enumerate(states):
        rows = [(x, y, vx, vy)]
        try:
            for _ in range(steps):
                x, y, vx, vy, _, _ = rk4_step(x, y, vx, vy, h, l2, g, ta, beta)
                if not x * x + y * y < l2:
                    raise ValueError
                rows.append((x, y, vx, vy))
        except (ValueError, ZeroDivisionError, OverflowError):   # sqrt(< 0): off the sphere
            raise NotPhysical(f"trajectory from {states[i]} left the sphere of radius "
                              f"{sqrt(l2):.3f} m") from None
        out[i] = rows
    return out


class _Sampler:
    """Cubic Hermite sampling of RK4 node trajectories at the measurement times.

    Nodes at tau = -K_b h .. K_f h around the epoch; for a measurement at tau,
    j = floor(tau / h), u = tau / h - j, and
    x(tau) = h00 x_j + h10 h v_j + h01 x_{j+1} + h11 h v_{j+1}.
    """

    def __init__(self, tau: np.ndarray, h: float) -> None:
        self.h = h
        s = tau / h
        j = np.floor(s).astype(np.int64)
        self.kb = max(0, int(-j.min()))          # backward nodes needed
        self.kf = max(1, int(j.max()) + 1)        # forward nodes needed
        u = s - j
        um = 1.0 - u
        self.w = np.stack([(1.0 + 2.0 * u) * um * um, u * um * um * h,
                           u * u * (3.0 - 2.0 * u), -u * u * um * h])
        self.j = j + self.kb                      # index into the combined node array

    def nodes(self, states: list[tuple[float, float, float, float]],
              consts: tuple[float, float, float, float]) -> np.ndarray:
        fwd = _integrate(states, self.h, self.kf, consts)
        if self.kb == 0:
            return fwd
        bwd = _integrate(states, -self.h, self.kb, consts)
        return np.concatenate([bwd[:, :0:-1], fwd], axis=1)

    def positions(self, nodes: np.ndarray) -> np.ndarray:
        """(n_traj, 2, n_meas) positions at the measurement times."""
        a = nodes[:, self.j]
        b = nodes[:, self.j + 1]
        w0, w1, w2, w3 = self.w
        x = w0 * a[..., 0] + w1 * a[..., 2] + w2 * b[..., 0] + w3 * b[..., 2]
        y = w0 * a[..., 1] + w1 * a[..., 3] + w2 * b[..., 1] + w3 * b[..., 3]
        return np.stack([x, y], axis=1)


def fit_nonlinear(t_s: np.ndarray, dx_m: np.ndarray, dy_m: np.ndarray, epoch_s: float,
                  initial: tuple[float, float, float, float], pendulum: PendulumParams,
                  config: NonlinearConfig | None = None) -> NonlinearFitResult:
    """Least-squares initial state (dx0, dy0, vx0, vy0) at epoch_s of the spherical pendulum.

    Minimises sum_i |d(t_i; p) - m_i|^2 over both coordinates, d(t; p) the RK4 solution
    of :func:`swingstrike.estimation.dynamics.acceleration` from state p at epoch_s.
    Gauss-Newton: the Jacobian by forward differences of 4 perturbed trajectories and
    the nominal one on a coarse grid (jacobian_step_s); later iterations reuse it (chord
    method: the problem is nearly linear in p, so one Jacobian is enough and each further
    iteration costs one trajectory); a small first step is final (one_step_m).
    ``initial`` is typically the linear fit's state at the epoch.
    Raises :class:`NotPhysical` if a trajectory leaves the sphere.
    """
    return _gauss_newton(t_s, dx_m, dy_m, epoch_s, initial, pendulum,
                         config or NonlinearConfig())[0]


class _Linearisation(NamedTuple):
    """Where a Gauss-Newton fit stopped: the last base state, its residuals and the Jacobian.

    base: the state at the epoch the last residuals were computed from (m, m/s);
    residuals: (n, 2) d(t_i; base) - m_i; jacobian: (n, 2, 4) d d(t_i) / d p.
    """

    base: tuple[float, float, float, float]
    residuals: np.ndarray
    jacobian: np.ndarray


def _gauss_newton(t_s: np.ndarray, dx_m: np.ndarray, dy_m: np.ndarray, epoch_s: float,
                  initial: tuple[float, float, float, float], pendulum: PendulumParams,
                  cfg: NonlinearConfig) -> tuple[NonlinearFitResult, _Linearisation]:
    """:func:`fit_nonlinear`, also returning its last linearisation (for :class:`NonlinearTrack`)."""
    t = np.asarray(t_s, dtype=float)
    meas = np.stack([np.asarray(dx_m, dtype=float), np.asarray(dy_m, dtype=float)])
    n = t.size
    if n < 2:
        raise ValueError("fit_nonlinear needs at least 2 measurements (4 params)")
    sampler = _Sampler(t - epoch_s, cfg.step_s)
    coarse = _Sampler(t - epoch_s, max(cfg.jacobian_step_s, cfg.step_s))
    consts = constants(pendulum)
    span = float(t.max() - t.min()) or cfg.step_s
    p = np.array(initial, dtype=float)
    d = cfg.fd_step
    J: np.ndarray | None = None
    converged = False
    it = 0
    step = np.zeros(4)
    r = np.zeros(2 * n)
    base = (float(p[0]), float(p[1]), float(p[2]), float(p[3]))
    for it in range(1, cfg.max_iterations + 1):
        base = (float(p[0]), float(p[1]), float(p[2]), float(p[3]))
        if J is None:
            states = [base] + [tuple(base[k] + (d if k == i else 0.0) for k in range(4))
                               for i in range(4)]
            pj = coarse.positions(coarse.nodes(states, consts))  # type: ignore[arg-type]
            J = ((pj[1:] - pj[0]) / d).reshape(4, -1).T       # (2n, 4)
            JtJ = J.T @ J
        pos = sampler.positions(sampler.nodes([base], consts))
        r = (pos[0] - meas).reshape(-1)
        step = np.linalg.solve(JtJ, -(J.T @ r))
        p = p + step
        size = abs(step[0]) + abs(step[1]) + (abs(step[2]) + abs(step[3])) * span
        if size < cfg.tol_m or (it == 1 and size < cfg.one_step_m):
            converged = True
            break
    assert J is not None
    r_final = r + J @ step   # residual at the final p, to first order
    rss = float(r_final @ r_final)
    dof = max(2 * n - 4, 0)
    s2 = (rss + cfg.prior_weight * cfg.prior_sigma_m ** 2) / (dof + cfg.prior_weight)
    cov = s2 * np.linalg.inv(JtJ)
    result = NonlinearFitResult(params=p, covariance=cov, epoch_s=epoch_s,
                                residual_rms_m=sqrt(rss / (2 * n)), n=n, iterations=it,
                                converged=converged)
    # rows [x_1..x_n, y_1..y_n] -> per measurement (n, 2) and (n, 2, 4)
    lin = _Linearisation(base, r.reshape(2, n).T.copy(),
                         J.reshape(2, n, 4).transpose(1, 0, 2).copy())
    return result, lin


_STATE_ROWS = np.array([[[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]])   # d position / d state


class NonlinearTrack:
    """The nonlinear fit refined incrementally: O(1) trajectory work per new measurement.

    :func:`fit_nonlinear` re-integrates the whole window (5 trajectories, ~200 RK4 steps)
    for every measurement. The track keeps what that fit ends with instead: the nominal
    trajectory (its last Gauss-Newton base), each window measurement's nominal residual
    r_i = d_nom(t_i) - m_i and its sensitivity J_i = d d(t_i) / d s(t_h) to the state s
    at the head time t_h (the newest measurement, the published model's epoch). A new
    measurement m at t:

    1. the nominal and 4 perturbed trajectories (state + fd_step along each axis) advance
       from t_h to t in RK4 steps of at most step_s: the nominal state at t and, by
       forward differences, the transition matrix Phi = d s(t) / d s(t_h);
    2. the old sensitivities become J_i Phi^-1 (to the state at t); the new measurement's
       is [I 0] (its position is part of the state), its residual d_nom(t) - m;
    3. measurements older than window_s, or beyond max_points, leave the window;
    4. the Gauss-Newton step from the nominal, delta = -(J^T J)^-1 J^T r: the estimate is
       s_nom(t) + delta, its covariance sigma^2 (J^T J)^-1, as fit_nonlinear's.

    This is the Gauss-Newton step of fit_nonlinear on the same window and base. When the
    step's size (fit_nonlinear's test) reaches renew_m the linearisation is renewed:
    the nominal becomes the estimate and is re-integrated back through the window (one
    trajectory), J is kept (chord method: J only changes the path of the iteration, not
    its fixed point), and the step is taken again, up to max_iterations times.
    A smaller step leaves an error of about delta^2 / l (0.5 um at 1 mm).
    Raises :class:`NotPhysical` if a trajectory leaves the sphere (then start again).
    """

    def __init__(self, t_s: np.ndarray, dx_m: np.ndarray, dy_m: np.ndarray,
                 initial: tuple[float, float, float, float], pendulum: PendulumParams,
                 config: NonlinearConfig | None = None) -> None:
        """Start from a full fit of the window (t_s increasing), epoch at its newest time."""
        self.config = cfg = config or NonlinearConfig()
        self.pendulum = pendulum
        self._consts = constants(pendulum)
        t = np.asarray(t_s, dtype=float)
        head = float(t[-1])
        res, lin = _gauss_newton(t, dx_m, dy_m, head, initial, pendulum, cfg)
        self.head_s = head
        self._t: list[float] = t.tolist()                          # window times (s)
        self._m: list[tuple[float, float]] = list(zip(np.asarray(dx_m, dtype=float).tolist(),
                                                      np.asarray(dy_m, dtype=float).tolist()))
        self._nominal = lin.base                   # nominal state at head_s
        self._r = lin.residuals                    # (n, 2) nominal - measured (m)
        self._J = lin.jacobian                     # (n, 2, 4) d position / d state at head_s
        self._result = res

    @property
    def result(self) -> NonlinearFitResult:
        """The current fit, epoch at the newest measurement."""
        return self._result

    @property
    def first_time_s(self) -> float:
        """Time of the oldest measurement in the window."""
        return self._t[0]

    def _advance(self, states: list[tuple[float, float, float, float]], duration_s: float
                 ) -> list[tuple[float, float, float, float]]:
        """Each state after ``duration_s`` (either sign), in equal RK4 steps <= step_s."""
        n = max(1, int(abs(duration_s) / self.config.step_s + 0.999999))
        h = duration_s / n
        l2, g, ta, beta = self._consts
        out = []
        for x, y, vx, vy in states:
            try:
                for _ in range(n):
                    x, y, vx, vy, _, _ = rk4_step(x, y, vx, vy, h, l2, g, ta, beta)
                    if not x * x + y * y < l2:
                        raise ValueError
            except (ValueError, ZeroDivisionError, OverflowError):
                raise NotPhysical(f"trajectory left the sphere of radius {sqrt(l2):.3f} m"
                                  ) from None
            out.append((x, y, vx, vy))
        return out

    def add(self, t_s: float, dx_m: float, dy_m: float) -> NonlinearFitResult:
        """Add the measurement (t_s > head_s) and return the refined fit at epoch t_s."""
        return self.add_many([(t_s, dx_m, dy_m)])

    def add_many(self, measurements: Sequence[tuple[float, float, float]]
                 ) -> NonlinearFitResult:
        """Add measurements (t_s, dx_m, dy_m), times increasing and after head_s, and return
        the refined fit at the newest one's epoch.

        The nominal trajectory advances through each new time in turn: each new measurement
        gets its residual. Its sensitivity to the state at the old head (the first two rows
        of Phi_i = d s(t_i) / d s(old head)) comes from the perturbed trajectories:

        - one measurement, or a batch longer than step_s: they advance through each time
          too (exactly :meth:`add`'s linearisation, measurement by measurement);
        - a shorter batch (a high field rate: 10 measurements in 20 ms at 500 fields/s):
          the nominal and perturbed trajectories advance once, to the batch's end, giving
          Phi_T, and Phi_i = I + (t_i - t_h) / (T - t_h) (Phi_T - I) between (Phi = e^(A t)
          is linear in t to (omega t)^2 / 8: 2e-4 over 20 ms). The sensitivities only
          weight the measurements in the Gauss-Newton step, the residuals are exact: the
          estimate moves by a fraction of a micrometre, for one RK4 step per measurement
          instead of five.

        The window is then carried to the new head with one Phi^-1 and solved once, where
        k calls of :meth:`add` would solve k times (and may renew the nominal in between):
        what a high field rate needs (EstimatorConfig's nonlinear_min_interval_s).
        """
        cfg = self.config
        if not measurements:
            return self._result
        d = cfg.fd_step
        s0 = self._nominal
        states = [s0] + [tuple(s0[k] + (d if k == i else 0.0) for k in range(4))
                         for i in range(4)]
        head0 = head = self.head_s
        times = [head0] + [m[0] for m in measurements]
        for before, t_s in zip(times, times[1:]):
            if not t_s > before:
                raise ValueError(f"NonlinearTrack.add: t_s {t_s} is not after {before}")
        rows: list[np.ndarray] = []
        resid: list[tuple[float, float]] = []
        span = measurements[-1][0] - head0
        if len(measurements) > 1 and span <= cfg.step_s:
            ends = self._advance(states, span)               # type: ignore[arg-type]
            phi = (np.array(ends[1:]) - ends[0]).T * (1.0 / d)
            nom = s0
            for t_s, dx_m, dy_m in measurements:
                nom = self._advance([nom], t_s - head)[0]
                resid.append((nom[0] - dx_m, nom[1] - dy_m))
                head = t_s
            states = [nom]
            w = (np.array(times[1:]) - head0) * (1.0 / span)
            top = _STATE_ROWS[0]
            rows = list(top + w[:, None, None] * (phi[:2] - top))   # Phi_i's first two rows
        else:
            phi = np.eye(4)
            for t_s, dx_m, dy_m in measurements:
                states = self._advance(states, t_s - head)   # type: ignore[arg-type]
                nom = states[0]
                phi = (np.array(states[1:]) - nom).T * (1.0 / d)  # d s(t_i) / d s(old head)
                rows.append(phi[:2])
                resid.append((nom[0] - dx_m, nom[1] - dy_m))
                head = t_s
        inv_phi = np.linalg.inv(phi)
        # the newest position is part of the state: its row is exactly [I 0]
        parts = [self._J @ inv_phi]
        if len(rows) > 1:
            parts.append(np.array(rows[:-1]) @ inv_phi)
        J = np.concatenate(parts + [_STATE_ROWS])
        r = np.concatenate([self._r, resid])
        # the window: within window_s of the newest time, at most max_points
        t = self._t
        t.extend(times[1:])
        self._m.extend((m[1], m[2]) for m in measurements)
        keep = max(0, len(t) - cfg.max_points)
        while keep < len(t) - 1 and head - t[keep] > cfg.window_s:
            keep += 1
        del t[:keep], self._m[:keep]
        self._J = J[keep:]
        self._r = r[keep:]
        self.head_s = head
        self._nominal = states[0]
        self._solve()
        return self._result

    def _renominalise(self, state: tuple[float, float, float, float]) -> None:
        """Make the trajectory through ``state`` at head_s the nominal: residuals along it.

        One trajectory, integrated back through the window's measurement times (RK4 steps
        <= step_s between consecutive ones).
        """
        times = self._t
        step_s = self.config.step_s
        l2, g, ta, beta = self._consts
        x, y, vx, vy = state
        pos = [(x, y)]
        try:
            for k in range(len(times) - 2, -1, -1):
                gap = times[k] - times[k + 1]                 # < 0: backwards
                n = max(1, int(-gap / step_s + 0.999999))
                h = gap / n
                for _ in range(n):
                    x, y, vx, vy, _, _ = rk4_step(x, y, vx, vy, h, l2, g, ta, beta)
                if not x * x + y * y < l2:
                    raise ValueError
                pos.append((x, y))
        except (ValueError, ZeroDivisionError, OverflowError):
            raise NotPhysical(f"trajectory left the sphere of radius {sqrt(l2):.3f} m") from None
        pos.reverse()
        self._r = np.array(pos) - np.array(self._m)
        self._nominal = state

    def _solve(self) -> None:
        cfg = self.config
        n = len(self._t)
        span = (self._t[-1] - self._t[0]) or cfg.step_s
        Jf = self._J.reshape(-1, 4)
        cov_unit = np.linalg.inv(Jf.T @ Jf)              # (J^T J)^-1
        Jt = Jf.T
        converged = False
        it = 0
        for it in range(1, cfg.max_iterations + 1):
            rf = self._r.reshape(-1)
            g = Jt @ rf
            step = (cov_unit @ -g).tolist()
            size = abs(step[0]) + abs(step[1]) + (abs(step[2]) + abs(step[3])) * span
            if size < cfg.renew_m:
                converged = True
                break
            if it < cfg.max_iterations:   # step too large for the linearisation: renew it
                s = self._nominal
                self._renominalise((s[0] + step[0], s[1] + step[1],
                                    s[2] + step[2], s[3] + step[3]))
        # RSS at nominal + step, to first order: |r + J step|^2 = r.r + step.g (J^T J step = -g)
        rss = max(float(rf @ rf) + float(g @ step), 0.0)
        dof = max(2 * n - 4, 0)
        s2 = (rss + cfg.prior_weight * cfg.prior_sigma_m ** 2) / (dof + cfg.prior_weight)
        s = self._nominal
        self._result = NonlinearFitResult(
            params=np.array((s[0] + step[0], s[1] + step[1], s[2] + step[2], s[3] + step[3])),
            covariance=s2 * cov_unit, epoch_s=self.head_s, residual_rms_m=sqrt(rss / (2 * n)),
            n=n, iterations=it, converged=converged)


def nonlinear_model(fit: NonlinearFitResult, ball: int, rest_x_m: float, rest_y_m: float,
                    pendulum: PendulumParams, config: NonlinearConfig,
                    first_time_s: float, last_time_s: float, n_measurements: int | None = None
                    ) -> MotionModel:
    """The fit as a published nonlinear :class:`MotionModel`."""
    return MotionModel(
        kind="nonlinear", ball=ball, epoch_s=fit.epoch_s, alpha_per_s=pendulum.alpha_per_s,
        omega_rad_s=pendulum.omega_rad_s, params=fit.params, rest_x_m=rest_x_m,
        rest_y_m=rest_y_m, covariance=fit.covariance, residual_rms_m=fit.residual_rms_m,
        n_measurements=fit.n if n_measurements is None else n_measurements,
        first_time_s=first_time_s, last_time_s=last_time_s,
        string_length_m=pendulum.string_length_m, quad_drag_per_m=pendulum.quad_drag_per_m,
        step_s=config.step_s)
