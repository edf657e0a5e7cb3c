"""Test helper: high-accuracy spherical-pendulum truth (3D, solve_ivp) and a pinhole camera."""

from __future__ import annotations

from dataclasses import dataclass
from math import cos, sin, sqrt

import numpy as np
from scipy.integrate import solve_ivp

from swingstrike.camera_model import CameraGeometry
from swingstrike.estimation.pseudo import BallCalibration

L = 2.20
ALPHA = 0.005
G = 9.81
OMEGA = sqrt(G / L - ALPHA ** 2)
SP = 0.017
FOCAL_MM = 11.2
CAM_H = 2.40
REST_Z = 0.20
DEPTH = CAM_H - REST_Z
K = DEPTH * 1000.0 / FOCAL_MM / 1000.0   # m per image mm (0.1964)


def truth(t: np.ndarray, state0: tuple[float, float, float, float], *, l: float = L,
          alpha: float = ALPHA, g: float = G, beta: float = 0.0, t0: float = 0.0
          ) -> tuple[np.ndarray, np.ndarray]:
    """Deflection (n, 2) and velocity (n, 2) at times t of the pendulum started at t0.

    Integrates r'' = -g e_z - 2 alpha v - beta |v| v + lambda r in 3D for r = ball - pivot,
    lambda = -(|v|^2 + r.(-g e_z)) / |r|^2 (the tension keeping |r| = l), with DOP853 at
    rtol 1e-11. A formulation independent of the estimator's deflection-coordinate one.
    """
    x0, y0, vx0, vy0 = state0
    z0 = -sqrt(l * l - x0 * x0 - y0 * y0)
    vz0 = -(x0 * vx0 + y0 * vy0) / z0
    y_init = np.array([x0, y0, z0, vx0, vy0, vz0])

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        r = s[:3]
        v = s[3:]
        speed = np.linalg.norm(v)
        a_ext = np.array([0.0, 0.0, -g]) - (2.0 * alpha + beta * speed) * v
        lam = -(v @ v + r @ a_ext) / (r @ r)
        return np.concatenate([v, a_ext + lam * r])

    t = np.asarray(t, dtype=float)
    out_pos = np.empty((t.size, 2))
    out_vel = np.empty((t.size, 2))
    fwd = t >= t0
    for mask, sign in ((fwd, 1.0), (~fwd, -1.0)):
        if not mask.any():
            continue
        tt = t[mask]
        uniq, inverse = np.unique(sign * tt, return_inverse=True)   # increasing in sign*t
        te = sign * uniq
        end = te[-1] if te[-1] != t0 else t0 + sign * 1e-9
        sol = solve_ivp(rhs, (t0, end), y_init, method="DOP853", t_eval=te,
                        rtol=1e-11, atol=1e-13)
        assert sol.success, sol.message
        res = sol.y.T[inverse.reshape(-1)]
        out_pos[mask] = res[:, :2]
        out_vel[mask] = res[:, 3:5]
    return out_pos, out_vel


def ellipse_state(a_m: float, b_m: float, phase: float = 0.0, tilt: float = 0.0,
                  omega: float = OMEGA) -> tuple[float, float, float, float]:
    """Initial state on an orbit of semi-axes a (along the tilt direction) and b, at a phase."""
    x = a_m * cos(phase)
    y = b_m * sin(phase)
    vx = -a_m * omega * sin(phase)
    vy = b_m * omega * cos(phase)
    c, s = cos(tilt), sin(tilt)
    return c * x - s * y, s * x + c * y, c * vx - s * vy, s * vx + c * vy


@dataclass(frozen=True)
class Pinhole:
    """Camera looking straight down from (cx, cy, CAM_H), image axes rotated by phi about z."""

    phi: float = 0.02
    cx: float = 0.0
    cy: float = 0.0
    focal_mm: float = FOCAL_MM
    height_m: float = CAM_H

    def image_mm(self, p_xyz: np.ndarray) -> np.ndarray:
        """Image-plane mm (x', y') of stand points (n, 3): x' = f R(phi) (p_xy - c) / (H - z)."""
        p = np.atleast_2d(p_xyz)
        depth = self.height_m - p[:, 2]
        rx = p[:, 0] - self.cx
        ry = p[:, 1] - self.cy
        c, s = cos(self.phi), sin(self.phi)
        return np.stack([self.focal_mm * (c * rx - s * ry) / depth,
                         self.focal_mm * (s * rx + c * ry) / depth], axis=1)

    def pixels(self, p_xyz: np.ndarray, cam: CameraGeometry | None = None) -> np.ndarray:
        """Pixel centres (col, row) of stand points (n, 3)."""
        mm = self.image_mm(p_xyz)
        cam = cam or CameraGeometry.packaged()
        return np.stack([mm[:, 0] / cam.pixel_pitch_mm + cam.width_px / 2,
                         -mm[:, 1] / cam.pixel_pitch_mm + cam.height_px / 2], axis=1)

    def calibration(self, rest_x: float, rest_y: float, *, l: float = L,
                    alpha: float = ALPHA, omega: float = OMEGA) -> BallCalibration:
        """The exact BallCalibration of a ball resting at (rest_x, rest_y, REST_Z)."""
        a, b = self.image_mm(np.array([[rest_x, rest_y, REST_Z]]))[0]
        return BallCalibration(a_mm=float(a), b_mm=float(b),
                               k_m_per_mm=(self.height_m - REST_Z) / self.focal_mm,
                               phi_rad=self.phi, string_length_m=l, rest_x_m=rest_x,
                               rest_y_m=rest_y, alpha_per_s=alpha, omega_rad_s=omega,
                               depth_m=self.height_m - REST_Z)


def ball_xyz(rest_x: float, rest_y: float, defl: np.ndarray, l: float = L) -> np.ndarray:
    """Stand points (n, 3) of a ball with deflections (n, 2) on its sphere."""
    rho2 = np.sum(defl ** 2, axis=1)
    z = REST_Z + l - np.sqrt(l * l - rho2)
    return np.stack([rest_x + defl[:, 0], rest_y + defl[:, 1], z], axis=1)
