"""Accuracy and cost bench of the motion estimator against a high-accuracy pendulum truth."""

from __future__ import annotations

import time
from math import cos, pi, sin, sqrt
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from swingstrike.estimation.calibrate import CalibrationConfig, calibrate_stand
from swingstrike.estimation.estimator import Estimator, EstimatorConfig
from swingstrike.estimation.linear import LinearFit
from swingstrike.estimation.model import MotionModel, evaluate, position_at
from swingstrike.estimation.pseudo import BallCalibration
from swingstrike.stand import packaged_stand

# The pendulum and the camera of the packaged stand, a calibration with no error.
_STAND = packaged_stand()
L_M = _STAND.string_length_m
ALPHA = 0.005
G = 9.81
OMEGA = sqrt(G / L_M - ALPHA ** 2)
RATE_HZ = 25.0
NOISE_M = 3e-4
K_M_PER_MM = _STAND.rest_depth_m / _STAND.camera.focal_length_mm   # D0 / f, 0.196
SP_MM = _STAND.camera.pixel_pitch_mm
PX_M = K_M_PER_MM * SP_MM      # stand metres per pixel at the rest plane (3.34 mm)
AMPLITUDES_M = (0.05, 0.10, 0.20, 0.30, 0.50)
SNAPSHOTS = (3, 5, 8, 10, 12, 15, 20, 25, 30, 40, 50, 63, 75)


def truth_positions(t_s: np.ndarray, state0: tuple[float, float, float, float],
                    l_m: float = L_M, alpha: float = ALPHA, g: float = G,
                    beta: float = 0.0) -> np.ndarray:
    """Deflections (n, 2) at t_s >= 0 of the pendulum started at t = 0 in state (x, y, vx, vy).

    The 3D constrained equation r'' = -g e_z - (2 alpha + beta |v|) v + lambda r, lambda
    keeping |r| = l, integrated by DOP853 at rtol 1e-11: a formulation independent of the
    estimator's own.
    """
    x0, y0, vx0, vy0 = state0
    z0 = -sqrt(l_m * l_m - x0 * x0 - y0 * y0)
    s0 = np.array([x0, y0, z0, vx0, vy0, -(x0 * vx0 + y0 * vy0) / z0])

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        r, v = s[:3], s[3:]
        a = np.array([0.0, 0.0, -g]) - (2.0 * alpha + beta * np.linalg.norm(v)) * v
        lam = -(v @ v + r @ a) / (r @ r)
        return np.concatenate([v, a + lam * r])

    uniq, inv = np.unique(np.asarray(t_s, dtype=float), return_inverse=True)
    sol = solve_ivp(rhs, (0.0, float(uniq[-1])), s0, method="DOP853", t_eval=uniq,
                    rtol=1e-11, atol=1e-13)
    return sol.y[:2].T[inv.reshape(-1)]


def _orbit(a_m: float, b_m: float, rng: np.random.Generator) -> tuple[float, float, float, float]:
    """A random state on an orbit of semi-axes a, b: random phase, orientation and sense."""
    ph = rng.uniform(0.0, 2.0 * pi)
    tilt = rng.uniform(0.0, pi)
    b = b_m if rng.uniform() < 0.5 else -b_m
    x, y = a_m * cos(ph), b * sin(ph)
    vx, vy = -a_m * OMEGA * sin(ph), b * OMEGA * cos(ph)
    c, s = cos(tilt), sin(tilt)
    return c * x - s * y, s * x + c * y, c * vx - s * vy, s * vx + c * vy


def _calibration() -> BallCalibration:
    return BallCalibration(a_mm=0.0, b_mm=0.0, k_m_per_mm=K_M_PER_MM, phi_rad=0.0,
                           string_length_m=L_M, rest_x_m=0.0, rest_y_m=0.0,
                           alpha_per_s=ALPHA, omega_rad_s=OMEGA, depth_m=_STAND.rest_depth_m)


def _rms(v: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(v)))) if v else float("nan")


def _accuracy(trials: int, seed: int) -> dict[str, Any]:
    """Prediction errors of the linear and nonlinear estimators, same data, per orbit."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / RATE_HZ
    n_max = max(SNAPSHOTS)
    t_meas = dt * np.arange(n_max)
    kinds = ("linear", "nonlinear")
    cal = _calibration()
    short: dict[str, list[float]] = {k: [] for k in kinds}        # 0.05 s from 3, px
    one_s: dict[str, list[float]] = {k: [] for k in kinds}        # 1 s from 12, px
    five: dict[str, dict[str, dict[int, list[float]]]] = {}
    for a in AMPLITUDES_M:
        for shape, b in (("planar", 0.0), ("elliptical", a / 2)):
            name = f"{a * 100:.0f}x{b * 100:.0f}cm"
            five[name] = {k: {n: [] for n in SNAPSHOTS} for k in kinds}
            for _ in range(trials):
                s0 = _orbit(a, b, rng)
                t_pred = np.concatenate([t_meas[np.array(SNAPSHOTS) - 1] + h
                                         for h in (0.05, 1.0, 5.0)])
                pos = truth_positions(np.concatenate([t_meas, t_pred]), s0)
                meas = pos[:n_max] + rng.normal(0.0, NOISE_M, (n_max, 2))
                future = pos[n_max:].reshape(3, len(SNAPSHOTS), 2)
                for kind in kinds:
                    est = Estimator(EstimatorConfig(model_kind=kind), [cal])
                    snap: dict[int, MotionModel] = {}
                    for i in range(n_max):
                        est.add_pseudo_measurement(0, float(t_meas[i]), *map(float, meas[i]))
                        if i + 1 in SNAPSHOTS:
                            m = est.model(0)
                            assert m is not None
                            snap[i + 1] = m
                    for j, n in enumerate(SNAPSHOTS):
                        tn = float(t_meas[n - 1])
                        for h_i, h in enumerate((0.05, 1.0, 5.0)):
                            err = float(np.hypot(*(np.array(position_at(snap[n], tn + h))
                                                   - future[h_i, j])))
                            if h_i == 0 and n == 3:
                                short[kind].append(err / PX_M)
                            elif h_i == 1 and n == 12:
                                one_s[kind].append(err / PX_M)
                            elif h_i == 2:
                                five[name][kind][n].append(err)
    out: dict[str, Any] = {
        "ahead_0.05s_from_3_px": {k: {"rms": _rms(v), "max": float(np.max(v))}
                                  for k, v in short.items()},
        "ahead_1s_from_12_px": {k: {"rms": _rms(v), "max": float(np.max(v))}
                                for k, v in one_s.items()},
    }
    five_out: dict[str, Any] = {}
    to_3mm: dict[str, Any] = {}
    for name, per_kind in five.items():
        five_out[name] = {k: {f"N={n}": _rms(per_kind[k][n]) * 1e3 for n in (25, 50)}
                          for k in kinds}
        to_3mm[name] = {}
        for k in kinds:
            ok = [n for n in SNAPSHOTS if _rms(per_kind[k][n]) < 3e-3]
            # smallest N from which the 5 s error stays under 3 mm
            n_ok = next((n for n in SNAPSHOTS if all(m in ok for m in SNAPSHOTS if m >= n)), None)
            to_3mm[name][k] = None if n_ok is None else round((n_ok - 1) * dt, 3)
    out["ahead_5s_rms_mm"] = five_out
    out["observation_s_until_5s_error_under_3mm"] = to_3mm
    return out


BETA_SIM = 0.0204      # the sim stand's quadratic drag c_quad / m (1/m)


def _drag(trials: int, seed: int) -> dict[str, Any]:
    """5 s errors (mm RMS, N = 50) when the truth has quadratic drag (the sim stand).

    Models: the paper's linear one (alpha); the nonlinear one told beta; the nonlinear
    one not told beta, with the alpha a 10 cm calibration swing would then report
    (alpha + (4 / 3 pi) beta A omega = alpha + 0.0018).
    """
    rng = np.random.default_rng(seed + 1)
    t = np.arange(50) / RATE_HZ
    alpha_cal = ALPHA + 4.0 / (3.0 * pi) * BETA_SIM * 0.10 * OMEGA
    variants = {
        "linear": (EstimatorConfig(model_kind="linear"), ALPHA, 0.0),
        "nonlinear_beta_known": (EstimatorConfig(model_kind="nonlinear"), ALPHA, BETA_SIM),
        "nonlinear_beta_unknown": (EstimatorConfig(model_kind="nonlinear"), alpha_cal, 0.0),
    }
    out: dict[str, Any] = {}
    for a, b in ((0.20, 0.10), (0.50, 0.25)):
        errs: dict[str, list[float]] = {k: [] for k in variants}
        for _ in range(trials):
            pos = truth_positions(np.append(t, t[-1] + 5.0), _orbit(a, b, rng), beta=BETA_SIM)
            meas = pos[:-1] + rng.normal(0.0, NOISE_M, (t.size, 2))
            for name, (cfg, alpha, beta) in variants.items():
                cal = BallCalibration(0.0, 0.0, K_M_PER_MM, 0.0, L_M, 0.0, 0.0, alpha,
                                      sqrt(G / L_M - alpha ** 2), quad_drag_per_m=beta)
                est = Estimator(cfg, [cal])
                for ti, (x, y) in zip(t.tolist(), meas.tolist()):
                    est.add_pseudo_measurement(0, ti, x, y)
                m = est.model(0)
                assert m is not None
                errs[name].append(float(np.hypot(*(np.array(position_at(m, t[-1] + 5.0))
                                                   - pos[-1]))))
        out[f"{a * 100:.0f}x{b * 100:.0f}cm"] = {k: _rms(v) * 1e3 for k, v in errs.items()}
    return out


def _median_us(fn: Any, args_list: list[tuple[Any, ...]]) -> float:
    ts = []
    for args in args_list:
        t0 = time.perf_counter()
        fn(*args)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts) * 1e6)


def _percentiles_us(samples_ns: list[int]) -> tuple[float, float]:
    """(p50, p99) in us of per-call times in ns."""
    us = np.asarray(samples_ns, dtype=np.float64) * 1e-3
    return float(np.percentile(us, 50)), float(np.percentile(us, 99))


def _per_field(seed: int, fields: int = 500) -> dict[str, float]:
    """Cost per field (us, p50 and p99) of the estimator on two balls swinging 30 x 15 cm.

    Each field gives both balls' centres (pixels of the pendulum truth plus 0.3 mm noise,
    25 fields/s); a field's cost is both add_observation calls, nonlinear refinement and
    publication included (model_kind "auto": nonlinear from the second field on). Also the
    O(1) linear update alone (LinearFit.add) and a whole linear observation, p50/p99.
    """
    rng = np.random.default_rng(seed + 2)
    cal = _calibration()
    t = 500.0 + np.arange(fields) / RATE_HZ
    est = Estimator(EstimatorConfig(model_kind="auto"), [cal, cal])
    pixels = []
    deflections: list[list[float]] = []
    for ball in range(2):
        pos = truth_positions(t - t[0], _orbit(0.30, 0.15, rng))
        pos += rng.normal(0.0, NOISE_M, pos.shape)
        pm = est.pseudo_map(ball)
        deflections = pos.tolist() if ball == 0 else deflections
        pixels.append([pm.pixel(x, y) for x, y in pos.tolist()])
    tl = t.tolist()
    clock = time.perf_counter_ns
    per_field: list[int] = []
    for i in range(fields):
        t0 = clock()
        est.add_observation(0, tl[i], *pixels[0][i])
        est.add_observation(1, tl[i], *pixels[1][i])
        per_field.append(clock() - t0)
    m = est.model(0)
    assert m is not None and m.kind == "nonlinear"
    out: dict[str, float] = {}
    out["estimator_per_field_2_balls_p50_us"], out["estimator_per_field_2_balls_p99_us"] = \
        _percentiles_us(per_field[10:])
    fit = LinearFit(ALPHA, OMEGA)
    lin_ns: list[int] = []
    for ti, (x, y) in zip(tl, deflections):
        t0 = clock()
        fit.add(ti, x, y)
        lin_ns.append(clock() - t0)
    out["linear_update_p50_us"], out["linear_update_p99_us"] = _percentiles_us(lin_ns)
    lin = Estimator(EstimatorConfig(model_kind="linear"), [cal])
    obs_ns: list[int] = []
    for i in range(fields):
        t0 = clock()
        lin.add_observation(0, tl[i], *pixels[0][i])
        obs_ns.append(clock() - t0)
    out["linear_observation_p50_us"], out["linear_observation_p99_us"] = \
        _percentiles_us(obs_ns[10:])
    return out


def _costs(seed: int) -> dict[str, float]:
    """Median per-call costs (us) of the hot paths, and the calibration fit time (ms)."""
    rng = np.random.default_rng(seed)
    cal = _calibration()
    n = 3000
    dt = 1.0 / RATE_HZ
    t = 1.0e4 + dt * np.arange(n)
    tau = t - t[0]
    d = np.stack([0.3 * np.exp(-ALPHA * tau) * np.cos(OMEGA * tau),
                  0.15 * np.exp(-ALPHA * tau) * np.sin(OMEGA * tau)], axis=1)
    d += rng.normal(0.0, NOISE_M, d.shape)
    # Python floats, as a process gets them from a message (numpy scalars are 2x slower)
    tl: list[float] = t.tolist()
    dl: list[list[float]] = d.tolist()
    out: dict[str, float] = {}
    fit = LinearFit(ALPHA, OMEGA)
    out["linear_fit_update_us"] = _median_us(fit.add, [(tl[i], *dl[i]) for i in range(n)])
    for kind, count in (("linear", n), ("nonlinear", 150)):
        est = Estimator(EstimatorConfig(model_kind=kind), [cal, cal])
        pm = est.pseudo_map(0)
        px = [pm.pixel(*dl[i]) for i in range(count)]
        out[f"estimator_{kind}_observation_us"] = _median_us(
            est.add_observation, [(0, tl[i], *px[i]) for i in range(count)])
        m = est.model(0)
        assert m is not None
        tq = [(m, tl[count - 1] + 0.04 + 0.001 * i) for i in range(2000)]
        out[f"position_at_{kind}_us"] = _median_us(position_at, tq)
        # a model just received (fresh object: the nonlinear kind builds its table lazily)
        fields = m.to_fields()
        fresh = [(MotionModel.from_fields(fields), tl[count - 1] + 0.04) for _ in range(300)]
        out[f"position_at_{kind}_first_call_us"] = _median_us(position_at, fresh)
        grid = np.linspace(t[count - 1], t[count - 1] + 5.0, 126)
        out[f"evaluate_{kind}_126_times_us"] = _median_us(evaluate, [(m, grid)] * 200)
    # calibration: 30 s per ball at 25 Hz, image mm
    tc = dt * np.arange(750)
    recs = []
    for i, (a, b) in enumerate(((0.10, 0.01), (0.08, 0.02))):
        pos = truth_positions(tc, _orbit(a, b, rng))
        rest_mm = [(-1.0) ** (i + 1) * 1.27, 0.0]
        mm = (pos + rng.normal(0.0, NOISE_M, pos.shape)) / K_M_PER_MM + rest_mm
        recs.append((tc, mm[:, 0], mm[:, 1]))
    cfg = CalibrationConfig()
    ts = []
    for _ in range(5):
        t0 = time.perf_counter()
        calibrate_stand(recs, cfg)
        ts.append(time.perf_counter() - t0)
    out["calibration_fit_30s_two_balls_ms"] = float(np.median(ts) * 1e3)
    out.update(_per_field(seed))
    return out


def bench_estimator(trials: int = 20, seed: int = 0) -> dict[str, Any]:
    """All bench figures: accuracy of both model kinds on the same data, and costs.

    Truth: :func:`truth_positions` (l = 2.20 m, alpha = 0.005 1/s); pseudo-measurements
    at 25 Hz with 0.3 mm Gaussian noise per coordinate; the estimators know alpha and
    omega exactly. Pixel errors use 1 px = 0.017 mm * k = 3.34 mm at the rest plane.
    A second set (:func:`_drag`) adds the sim stand's quadratic drag to the truth.
    """
    t0 = time.perf_counter()
    out: dict[str, Any] = {
        "setup": {"string_length_m": L_M, "alpha_per_s": ALPHA, "omega_rad_s": OMEGA,
                  "rate_hz": RATE_HZ, "noise_m": NOISE_M, "px_m": PX_M, "trials": trials,
                  "seed": seed},
    }
    out.update(_accuracy(trials, seed))
    out["quadratic_drag_5s_rms_mm"] = _drag(max(4, trials // 2), seed)
    out["cost"] = _costs(seed)
    out["bench_wall_s"] = round(time.perf_counter() - t0, 1)
    return out


def _print(res: dict[str, Any]) -> None:
    s = res["setup"]
    print(f"estimator bench: l={s['string_length_m']} m alpha={s['alpha_per_s']} "
          f"omega={s['omega_rad_s']:.5f} rad/s, {s['rate_hz']:.0f} Hz, noise "
          f"{s['noise_m'] * 1e3:.1f} mm, 1 px = {s['px_m'] * 1e3:.2f} mm, "
          f"{s['trials']} trials per orbit, seed {s['seed']}")
    for key, label in (("ahead_0.05s_from_3_px", "0.05 s ahead from 3 measurements (px)"),
                       ("ahead_1s_from_12_px", "1 s ahead from 12 measurements (px)")):
        r = res[key]
        print(f"{label}: linear rms {r['linear']['rms']:.3f} max {r['linear']['max']:.3f}; "
              f"nonlinear rms {r['nonlinear']['rms']:.3f} max {r['nonlinear']['max']:.3f}")
    print("5 s ahead, RMS (mm)       linear N=25  N=50   nonlinear N=25  N=50   "
          "obs. until < 3 mm (s): linear  nonlinear")
    for name, r in res["ahead_5s_rms_mm"].items():
        t3 = res["observation_s_until_5s_error_under_3mm"][name]
        fmt = lambda v: "  never" if v is None else f"{v:7.2f}"  # noqa: E731
        print(f"  {name:10s}            {r['linear']['N=25']:8.2f} {r['linear']['N=50']:6.2f}"
              f"        {r['nonlinear']['N=25']:8.2f} {r['nonlinear']['N=50']:6.2f}"
              f"                  {fmt(t3['linear'])}  {fmt(t3['nonlinear'])}")
    print(f"truth with quadratic drag beta = {BETA_SIM} 1/m (sim stand), 5 s ahead from N=50, "
          "RMS (mm):")
    for name, r in res["quadratic_drag_5s_rms_mm"].items():
        print(f"  {name:10s} " + "  ".join(f"{k} {v:.2f}" for k, v in r.items()))
    print("cost (median unless p50/p99 in the name):")
    for k, v in res["cost"].items():
        print(f"  {k:40s} {v:10.1f}")
    print(f"bench wall time {res['bench_wall_s']} s")


if __name__ == "__main__":
    _print(bench_estimator())
