"""Stand calibration (section 7): rest images, alpha, omega from free swings; k, phi from a tape."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from math import cos, floor, log10, sin, sqrt
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from swingstrike.camera_model import CameraGeometry
from swingstrike.estimation.pseudo import BallCalibration, k_phi_from_rest_images
from swingstrike.stand import StandDescription, packaged_stand


@dataclass(frozen=True)
class CalibrationConfig:
    """Inputs of the stand calibration that are measured, not fitted.

    tape_distance_m: distance between the two rest positions, measured with a tape
      (the stand x axis runs along it, from ball 1 to ball 2).
    string_length_m, depth_m: l of each ball (pivot to ball centre) and the vertical
      distance from the camera's optical centre to the rest positions, D0.
    These four (and ``camera``) are the stand description's: :meth:`of_stand` takes them from
    one, and the defaults are the packaged stand's.
    principal_x_mm, principal_y_mm: image of the optical axis (image centre: 0, 0).
    perspective: correct the fitted rest images for the ball's mean rise on its sphere
      during the calibration swing (see :func:`calibrate_stand`).
    quad_drag_per_m: each ball's known quadratic drag beta (rho Cd A / 2m, 1/m; 0 as in the
      paper). The fitted alpha then includes beta's equivalent linear damping at the
      calibration amplitude, which is subtracted (see :func:`calibrate_stand`).
    mean_alpha: give both balls the mean alpha, as the paper did (its alphas agreed only in
      the first digit); False (default) keeps each ball's own, which this fit resolves to
      ~2e-5 1/s.
    alpha_guess_per_s: initial alpha; omega_min, omega_max: search range of the initial
      frequency scan (rad/s).
    """

    tape_distance_m: float = field(default_factory=lambda: packaged_stand().tape_distance_m)
    string_length_m: tuple[float, ...] = field(
        default_factory=lambda: (packaged_stand().string_length_m,) * 2)
    depth_m: float = field(default_factory=lambda: packaged_stand().rest_depth_m)
    principal_x_mm: float = 0.0
    principal_y_mm: float = 0.0
    perspective: bool = True
    quad_drag_per_m: tuple[float, ...] = (0.0, 0.0)
    mean_alpha: bool = False
    alpha_guess_per_s: float = 0.005
    omega_min: float = 1.0
    omega_max: float = 4.0
    camera: CameraGeometry = field(default_factory=CameraGeometry.packaged)

    @classmethod
    def of_stand(cls, stand: StandDescription, **settings: Any) -> CalibrationConfig:
        """The measured inputs of a stand description; ``settings`` set any field (a tape
        distance measured today, the fit's own settings)."""
        return replace(cls(tape_distance_m=stand.tape_distance_m,
                           string_length_m=(stand.string_length_m,) * 2,
                           depth_m=stand.rest_depth_m, camera=CameraGeometry.of(stand.camera)),
                       **settings)


@dataclass(frozen=True)
class BallOscillationFit:
    """Fit of section 7 to one ball's image track (image-plane mm, times s).

        x'(t) = a + exp(-alpha tau) (d1 cos omega tau + d2 sin omega tau)
        y'(t) = b + exp(-alpha tau) (d3 cos omega tau + d4 sin omega tau),   tau = t - t_ref

    a_mm, b_mm: fitted centre of the oscillation (before any perspective correction).
    d_mm: (d1, d2, d3, d4) at t_ref_s (the middle of the record). sigma_*: 1-sigma
    standard errors from sigma^2 (J^T J)^-1. mode_amp2_mm2: the mean over the record of
    |P|^2 and |N|^2, the powers of the two circular modes of the orbit
    x' + i y' - (a + i b) = exp(-alpha tau) (P e^{i omega tau} + N e^{-i omega tau}),
    P = (d1 + d4 + i (d3 - d2)) / 2, N = (d1 - d4 + i (d3 + d2)) / 2 (image mm^2; the
    orbit's semi-axes are |P| + |N| and ||P| - |N||). residual_rms_mm per coordinate;
    n samples; duration_s of the record.
    """

    a_mm: float
    b_mm: float
    alpha_per_s: float
    omega_rad_s: float
    d_mm: tuple[float, float, float, float]
    t_ref_s: float
    sigma_a_mm: float
    sigma_b_mm: float
    sigma_alpha_per_s: float
    sigma_omega_rad_s: float
    mode_amp2_mm2: tuple[float, float]
    residual_rms_mm: float
    n: int
    duration_s: float


def _initial_omega(t: np.ndarray, x: np.ndarray, y: np.ndarray, lo: float, hi: float) -> float:
    """Peak of the periodogram |sum (x - mean) e^{-i w t}|^2 + (same for y) on [lo, hi].

    Works for unevenly sampled records. Grid step pi / (4 T); the peak is refined by
    a parabola through the three best grid points (error well below the fit's basin).
    """
    span = float(t[-1] - t[0])
    step = np.pi / (4.0 * span)
    w = np.arange(lo, hi, step)
    xc = x - x.mean()
    yc = y - y.mean()
    tt = t - t[0]
    ph = np.exp(-1j * np.outer(w, tt))
    p = np.abs(ph @ xc) ** 2 + np.abs(ph @ yc) ** 2
    i = int(np.argmax(p))
    if 0 < i < w.size - 1:
        y0, y1, y2 = np.log(p[i - 1:i + 2])
        den = y0 - 2.0 * y1 + y2
        if den < 0.0:
            return float(w[i] + 0.5 * step * (y0 - y2) / den)
    return float(w[i])


def fit_ball_oscillation(t_s: np.ndarray, x_mm: np.ndarray, y_mm: np.ndarray,
                         config: CalibrationConfig | None = None) -> BallOscillationFit:
    """Least squares of section 7 on both image coordinates jointly (scipy least_squares).

    Initial guess: omega from the periodogram (:func:`_initial_omega`), alpha from
    config, then a, b, d1..d4 by linear least squares at those; then Levenberg-Marquardt
    on all 8 parameters with the analytic Jacobian.
    """
    cfg = config or CalibrationConfig()
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(x_mm, dtype=float)
    y = np.asarray(y_mm, dtype=float)
    ok = np.isfinite(t) & np.isfinite(x) & np.isfinite(y)
    t, x, y = t[ok], x[ok], y[ok]
    order = np.argsort(t)
    t, x, y = t[order], x[order], y[order]
    n = t.size
    if n < 20:
        raise ValueError(f"calibration needs a record of free oscillation, got {n} samples")
    t_ref = 0.5 * (t[0] + t[-1])
    tau = t - t_ref
    w0 = _initial_omega(t, x, y, cfg.omega_min, cfg.omega_max)
    a0 = cfg.alpha_guess_per_s
    e = np.exp(-a0 * tau)
    basis = np.stack([np.ones(n), e * np.cos(w0 * tau), e * np.sin(w0 * tau)], axis=1)
    cx = np.linalg.lstsq(basis, x, rcond=None)[0]
    cy = np.linalg.lstsq(basis, y, rcond=None)[0]
    p0 = np.array([cx[0], cy[0], a0, w0, cx[1], cx[2], cy[1], cy[2]])

    def resid(p: np.ndarray) -> np.ndarray:
        a, b, al, w, d1, d2, d3, d4 = p
        ee = np.exp(-al * tau)
        c = np.cos(w * tau)
        s = np.sin(w * tau)
        return np.concatenate([a + ee * (d1 * c + d2 * s) - x, b + ee * (d3 * c + d4 * s) - y])

    def jac(p: np.ndarray) -> np.ndarray:
        _, _, al, w, d1, d2, d3, d4 = p
        ee = np.exp(-al * tau)
        c = np.cos(w * tau)
        s = np.sin(w * tau)
        J = np.zeros((2 * n, 8))
        fx = ee * (d1 * c + d2 * s)
        fy = ee * (d3 * c + d4 * s)
        J[:n, 0] = 1.0
        J[n:, 1] = 1.0
        J[:n, 2] = -tau * fx
        J[n:, 2] = -tau * fy
        J[:n, 3] = tau * ee * (-d1 * s + d2 * c)
        J[n:, 3] = tau * ee * (-d3 * s + d4 * c)
        J[:n, 4] = ee * c
        J[:n, 5] = ee * s
        J[n:, 6] = ee * c
        J[n:, 7] = ee * s
        return J

    sol = least_squares(resid, p0, jac=jac, method="lm", x_scale="jac", xtol=1e-12, ftol=1e-12)
    p = sol.x
    r = sol.fun
    dof = max(2 * n - 8, 1)
    s2 = float(r @ r) / dof
    J = sol.jac
    cov = s2 * np.linalg.inv(J.T @ J)
    sd = np.sqrt(np.diag(cov))
    a, b, al, w, d1, d2, d3, d4 = (float(v) for v in p)
    decay = float(np.mean(np.exp(-2.0 * al * tau)))
    pos2 = 0.25 * ((d1 + d4) ** 2 + (d3 - d2) ** 2) * decay
    neg2 = 0.25 * ((d1 - d4) ** 2 + (d3 + d2) ** 2) * decay
    return BallOscillationFit(
        a_mm=a, b_mm=b, alpha_per_s=al, omega_rad_s=w, d_mm=(d1, d2, d3, d4),
        t_ref_s=float(t_ref), sigma_a_mm=float(sd[0]), sigma_b_mm=float(sd[1]),
        sigma_alpha_per_s=float(sd[2]), sigma_omega_rad_s=float(sd[3]),
        mode_amp2_mm2=(pos2, neg2),
        residual_rms_mm=float(sqrt(float(r @ r) / (2 * n))), n=n,
        duration_s=float(t[-1] - t[0]))


def _amplitude_factor(p2_m2: float, n2_m2: float, l_m: float) -> float:
    """omega_fit / omega0 for circular-mode powers |P|^2, |N|^2 (m^2); see calibrate_stand."""
    tot = p2_m2 + n2_m2
    if tot <= 0.0:
        return 1.0
    return 1.0 + ((p2_m2 * p2_m2 + n2_m2 * n2_m2) / 4.0 - p2_m2 * n2_m2) / (tot * l_m * l_m)


def _quad_drag_alpha(p2_m2: float, n2_m2: float, omega: float, beta: float) -> float:
    """Linear damping equivalent to a quadratic drag beta on an orbit of mode powers (m^2).

    alpha_eq = beta <|v|^3> / (2 <|v|^2>) over the phase, |v| = omega sqrt(A^2 sin^2 + B^2 cos^2),
    A = |P| + |N|, B = ||P| - |N||; see step 5 of :func:`calibrate_stand`.
    """
    if beta == 0.0:
        return 0.0
    p, n = sqrt(max(p2_m2, 0.0)), sqrt(max(n2_m2, 0.0))
    a, b = p + n, abs(p - n)
    th = np.linspace(0.0, 2.0 * np.pi, 256, endpoint=False)
    v = omega * np.sqrt((a * np.sin(th)) ** 2 + (b * np.cos(th)) ** 2)
    v2 = float(np.mean(v ** 2))
    return beta * float(np.mean(v ** 3)) / (2.0 * v2) if v2 > 0.0 else 0.0


@dataclass(frozen=True)
class CalibrationResult:
    """The stand calibration: per-ball fits, k, phi, the derived constants and agreement figures.

    rest_image_mm: rest images (a, b) after the perspective correction (if configured).
    omega0_rad_s: each ball's small-amplitude omega (see :func:`calibrate_stand`).
    alpha_per_s: each ball's linear damping: the fitted alpha less the equivalent damping of
    the known quadratic drag (equal to the fit when beta = 0).
    rest_xy_m: rest positions in the stand frame derived from the image,
    R(-phi) k (a - pc, b - pc) + the optical axis position.
    omega_rel_diff: |omega0_1 - omega0_2| / mean; omega_agree_digits: the number of
    significant digits in which they agree (the paper tuned strings to 4).
    alpha_mean_per_s: the mean of alpha_per_s (used for both balls if config.mean_alpha).
    residual_rms_px: per ball, per coordinate.
    """

    balls: tuple[BallOscillationFit, ...]
    rest_image_mm: tuple[tuple[float, float], ...]
    k_m_per_mm: float
    phi_rad: float
    sigma_k_m_per_mm: float
    sigma_phi_rad: float
    omega0_rad_s: tuple[float, ...]
    alpha_per_s: tuple[float, ...]
    rest_xy_m: tuple[tuple[float, float], ...]
    alpha_mean_per_s: float
    omega_rel_diff: float
    omega_agree_digits: int
    residual_rms_px: tuple[float, ...]
    config: CalibrationConfig

    def ball_calibrations(self) -> tuple[BallCalibration, ...]:
        """A BallCalibration per ball: its rest image, omega0, alpha (or the mean), rest."""
        out = []
        for i, (ab, w0, rest) in enumerate(zip(self.rest_image_mm, self.omega0_rad_s,
                                               self.rest_xy_m)):
            alpha = self.alpha_mean_per_s if self.config.mean_alpha else self.alpha_per_s[i]
            out.append(BallCalibration(
                a_mm=ab[0], b_mm=ab[1], k_m_per_mm=self.k_m_per_mm, phi_rad=self.phi_rad,
                string_length_m=self.config.string_length_m[i], rest_x_m=rest[0],
                rest_y_m=rest[1], alpha_per_s=alpha, omega_rad_s=w0,
                depth_m=self.config.depth_m, quad_drag_per_m=self.config.quad_drag_per_m[i]))
        return tuple(out)

    def to_toml_dict(self) -> dict[str, Any]:
        """Plain nested dict (floats, ints, lists of tables) for the stand file's [calibration]."""
        balls = []
        for i, f in enumerate(self.balls):
            balls.append({
                "a_mm": self.rest_image_mm[i][0], "b_mm": self.rest_image_mm[i][1],
                "a_fit_mm": f.a_mm, "b_fit_mm": f.b_mm,
                "alpha_fit_per_s": f.alpha_per_s, "alpha_per_s": self.alpha_per_s[i],
                "quad_drag_per_m": self.config.quad_drag_per_m[i],
                "omega_fit_rad_s": f.omega_rad_s,
                "omega_rad_s": self.omega0_rad_s[i],
                "rest_x_m": self.rest_xy_m[i][0], "rest_y_m": self.rest_xy_m[i][1],
                "string_length_m": self.config.string_length_m[i],
                "sigma_a_mm": f.sigma_a_mm, "sigma_b_mm": f.sigma_b_mm,
                "sigma_alpha_per_s": f.sigma_alpha_per_s, "sigma_omega_rad_s": f.sigma_omega_rad_s,
                "residual_rms_mm": f.residual_rms_mm, "residual_rms_px": self.residual_rms_px[i],
                "n_samples": f.n, "duration_s": f.duration_s,
            })
        return {
            "k_m_per_mm": self.k_m_per_mm, "phi_rad": self.phi_rad,
            "sigma_k_m_per_mm": self.sigma_k_m_per_mm, "sigma_phi_rad": self.sigma_phi_rad,
            "alpha_mean_per_s": self.alpha_mean_per_s, "mean_alpha": self.config.mean_alpha,
            "depth_m": self.config.depth_m,
            "tape_distance_m": self.config.tape_distance_m,
            "omega_rel_diff": self.omega_rel_diff, "omega_agree_digits": self.omega_agree_digits,
            "perspective_corrected": self.config.perspective,
            "ball": balls,
        }


def calibrate_stand(records: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
                    config: CalibrationConfig | None = None) -> CalibrationResult:
    """Calibrate the stand from each ball's free-oscillation record (t_s, x'_mm, y'_mm).

    Procedure:
    1. Per ball, :func:`fit_ball_oscillation` (a, b, alpha, omega, d1..d4).
    2. Perspective (optional): while swinging, the ball rises on average by
       mean(dz) = mean(rho^2) / (2 l) = (|P|^2 + |N|^2) / (2 l) (semi-axes A, B:
       (A^2 + B^2) / (4 l)), so the image of the oscillation centre sits
       (1 + mean(dz) / D0) times further from the principal point than the rest image:
       divide it out (k from a first pass converts image mm to m).
    3. k = D / |s|, phi = atan2(s_y, s_x), s = (a2 - a1, b2 - b1) the image separation of the
       rest images and D the tape distance (:func:`k_phi_from_rest_images`).
    4. Amplitude correction of omega. To third order the spherical pendulum's two
       circular modes turn at omega_P = omega0 (1 + (|P|^2 / 4 - |N|^2 / 2) / l^2) and
       omega_N = omega0 (1 + (|N|^2 / 4 - |P|^2 / 2) / l^2) (their mean is the familiar
       omega0 (1 - (A^2 + B^2) / (16 l^2)), half their difference the apsidal precession
       (3/8) omega0 A B / l^2). A single-frequency fit over a record too short to
       separate them returns their power-weighted mean
       omega_fit = omega0 (1 + ((|P|^4 + |N|^4) / 4 - |P|^2 |N|^2) / ((|P|^2 + |N|^2) l^2)),
       which is divided out to give the small-amplitude omega0 the models use
       (planar swing: omega0 (1 - A^2 / (16 l^2))).
    5. alpha. With a known quadratic drag beta, the power balance
       dE/dt = -2 alpha <v^2> - beta <|v|^3> makes the fitted (exponential) decay rate
       alpha_fit = alpha + beta <|v|^3> / (2 <v^2>), averaged over the orbit of semi-axes
       A = |P| + |N|, B = ||P| - |N|| with |v| = omega sqrt(A^2 sin^2 + B^2 cos^2) (planar
       swing: (4 / 3 pi) beta A omega; 0.0018 1/s at 10 cm for a tennis ball):
       subtract it. Each ball keeps its own alpha unless config.mean_alpha; the mean and
       the omega agreement in significant digits are reported.
    """
    cfg = config or CalibrationConfig()
    if len(records) != 2:
        raise ValueError(f"calibrate_stand needs records of exactly 2 balls, got {len(records)}")
    if len(cfg.string_length_m) < 2 or len(cfg.quad_drag_per_m) < 2:
        raise ValueError("CalibrationConfig.string_length_m and quad_drag_per_m need one "
                         "value per ball")
    fits = tuple(fit_ball_oscillation(t, x, y, cfg) for t, x, y in records)
    pcx, pcy = cfg.principal_x_mm, cfg.principal_y_mm
    rest = [(f.a_mm, f.b_mm) for f in fits]
    k, phi = k_phi_from_rest_images(*rest[0], *rest[1], cfg.tape_distance_m)
    if cfg.perspective:
        corrected = []
        for i, f in enumerate(fits):
            mean_dz = k * k * sum(f.mode_amp2_mm2) / (2.0 * cfg.string_length_m[i])
            s = 1.0 / (1.0 + mean_dz / cfg.depth_m)
            corrected.append((pcx + (f.a_mm - pcx) * s, pcy + (f.b_mm - pcy) * s))
        rest = corrected
        k, phi = k_phi_from_rest_images(*rest[0], *rest[1], cfg.tape_distance_m)
    sx = rest[1][0] - rest[0][0]
    sy = rest[1][1] - rest[0][1]
    sep2 = sx * sx + sy * sy
    var_s = sum(f.sigma_a_mm ** 2 + f.sigma_b_mm ** 2 for f in fits) / 2.0  # per component
    sigma_k = k * sqrt(var_s / sep2)
    sigma_phi = sqrt(var_s / sep2)
    omega0 = tuple(f.omega_rad_s / _amplitude_factor(k * k * f.mode_amp2_mm2[0],
                                                     k * k * f.mode_amp2_mm2[1],
                                                     cfg.string_length_m[i])
                   for i, f in enumerate(fits))
    alphas = tuple(f.alpha_per_s - _quad_drag_alpha(k * k * f.mode_amp2_mm2[0],
                                                    k * k * f.mode_amp2_mm2[1],
                                                    f.omega_rad_s, cfg.quad_drag_per_m[i])
                   for i, f in enumerate(fits))
    c, s_ = cos(phi), sin(phi)
    rest_xy = tuple((cfg.camera.axis_x_m + k * (c * (a - pcx) + s_ * (b - pcy)),
                     cfg.camera.axis_y_m + k * (-s_ * (a - pcx) + c * (b - pcy)))
                    for a, b in rest)
    rel = abs(omega0[0] - omega0[1]) / (0.5 * (omega0[0] + omega0[1]))
    digits = 16 if rel == 0.0 else max(0, int(floor(-log10(rel))))
    px_mm = cfg.camera.pixel_pitch_mm
    return CalibrationResult(
        balls=fits, rest_image_mm=tuple(rest), k_m_per_mm=k, phi_rad=phi,
        sigma_k_m_per_mm=sigma_k, sigma_phi_rad=sigma_phi, omega0_rad_s=omega0,
        alpha_per_s=alphas, rest_xy_m=rest_xy, alpha_mean_per_s=float(np.mean(alphas)),
        omega_rel_diff=rel, omega_agree_digits=digits,
        residual_rms_px=tuple(f.residual_rms_mm / px_mm for f in fits), config=cfg)
