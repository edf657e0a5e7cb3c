"""Closed-form and damped-least-squares IK of :class:`~swingstrike.arm.puma560.Puma560`.

The computations behind ``Puma560.ik`` and ``Puma560.ik_dls``, as functions of the arm:
they read its configuration, limits (rad, shrunk by the IK margin), joint speed limits
(rad/s) and racket tool rotation, and call its forward kinematics and task Jacobian. Targets
are the racket face centre (m) and plate normal, in the stand or the DH base frame.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swingstrike.arm.puma560 import (
    P560_A_M,
    P560_D_M,
    FloatArray,
    Frame,
    IkFailure,
    IkFailureReason,
    IkSolution,
    Puma560,
    _perp_basis,
    _rz_batch,
    _unit,
    _wrap_to_limits,
    angle_between,
    cross3,
)
from swingstrike.arm.puma560_config import N_JOINTS


def target_in_base(arm: Puma560, position_m: ArrayLike, normal: ArrayLike,
                   frame: Frame) -> tuple[FloatArray, FloatArray] | IkFailure:
    """The racket target (point, unit normal) in the base frame, or why it is invalid."""
    p = np.asarray(position_m, dtype=float).reshape(-1)
    n = np.asarray(normal, dtype=float).reshape(-1)
    if p.shape != (3,) or n.shape != (3,) or not (np.all(np.isfinite(p))
                                                   and np.all(np.isfinite(n))):
        return IkFailure(IkFailureReason.INVALID_INPUT,
                         "position and normal must be finite 3-vectors")
    nu = _unit(n)
    if nu is None:
        return IkFailure(IkFailureReason.INVALID_INPUT, "normal must be non-zero")
    if frame == "stand":
        return arm.stand_to_base_point(p), arm.stand_to_base_vector(nu)
    return p, nu


def ik_inputs(arm: Puma560, position_m: ArrayLike, normal: ArrayLike, q: ArrayLike, q_name: str,
              frame: Frame) -> tuple[FloatArray, FloatArray, FloatArray] | IkFailure:
    """(target point, unit normal, joint angles (rad)) in the base frame, or why they are
    invalid (the target is checked first, then the 6 angles ``q_name``)."""
    tgt = target_in_base(arm, position_m, normal, frame)
    if isinstance(tgt, IkFailure):
        return tgt
    qv = np.asarray(q, dtype=float).reshape(-1)
    if qv.shape != (N_JOINTS,) or not np.all(np.isfinite(qv)):
        return IkFailure(IkFailureReason.INVALID_INPUT, f"{q_name} must be 6 finite angles")
    return tgt[0], tgt[1], qv


def residuals(arm: Puma560, q: FloatArray, p_b: FloatArray,
              n_b: FloatArray) -> tuple[float, float]:
    """(position error (m), normal error (rad)) of the racket at q against a base-frame
    target."""
    pose = arm.fk(q, "base")
    e_p = float(np.linalg.norm(pose.position_m - p_b))
    e_n = angle_between(pose.normal, n_b)
    return e_p, e_n


def rot_with_z(n: FloatArray) -> FloatArray:
    """A rotation whose third column is the unit vector n (first two span its plane)."""
    b = _perp_basis(n)
    return np.column_stack((b[:, 0], b[:, 1], n))


def time_distance(arm: Puma560, q: FloatArray, q_seed: FloatArray) -> FloatArray:
    """Distance used to pick the nearest configuration, for rows of q: the slowest
    joint's time at full speed, max_j |q_j - seed_j| / dq_max_j (s), plus a small
    Euclidean tie-break (1e-3 s/rad) so equal-time options prefer less total motion."""
    d = np.abs(np.atleast_2d(q) - q_seed[None, :])
    return np.max(d / arm._dq_max[None, :], axis=1) + 1e-3 * np.linalg.norm(d, axis=1)


def ik_grid(arm: Puma560, p_b: FloatArray, r_n: FloatArray, psi: FloatArray,
            seed: FloatArray) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_]]:
    """Closed-form IK for every roll angle in ``psi`` and every branch, vectorised.

    The racket rotation is R_r(psi) = R_n Rz(psi) (R_n any rotation with z = n), the
    flange rotation R_6 = R_r R_tool^T and the wrist centre w = c - t R_6 e_z (c face
    centre, t tool offset; R_tool = Ry(tilt); ``r_n`` = R_n). From w: joint 1 from
    px = c1 r + s1 d3, py = s1 r - c1 d3 with r = +-sqrt(px^2 + py^2 - d3^2); joint 3
    from the law of cosines on (r, pz) = a2 (c2, s2) + L (cos(q23 + beta),
    sin(q23 + beta)), L = sqrt(a3^2 + d4^2), beta = atan2(d4, a3); joint 2 from the
    same triangle. The wrist: R_36 = R_03^T R_6 = Rz(q4) Ry(-q5) Rz(q6), so z6 in frame 3 is
    (-c4 s5, -s4 s5, c5) and the third row of R_36 is (s5 c6, -s5 s6, c5).
    Returns (q of shape (8 K, 6) in [branch, psi] order, geometrically valid mask,
    wrist-singular mask). Angles are wrapped by 2 pi k to the value nearest ``seed``
    inside the limits; the valid mask is False where no such value exists.
    """
    a2, a3 = P560_A_M[1], P560_A_M[2]
    d3, d4 = P560_D_M[2], P560_D_M[3]
    big_l = math.hypot(a3, d4)
    beta = math.atan2(d4, a3)
    k = psi.size
    cp, sp = np.cos(psi)[:, None], np.sin(psi)[:, None]
    r_r = np.empty((k, 3, 3))
    r_r[:, :, 0] = cp * r_n[:, 0] + sp * r_n[:, 1]
    r_r[:, :, 1] = cp * r_n[:, 1] - sp * r_n[:, 0]
    r_r[:, :, 2] = r_n[:, 2]
    r6 = r_r @ arm._tool_rot.T
    pw = p_b[None, :] - arm.config.racket.tool_offset_m * r6[:, :, 2]
    px, py, pz = pw[:, 0], pw[:, 1], pw[:, 2]
    rho2 = px * px + py * py - d3 * d3
    # arm branches, order [shoulder +, elbow +], [+, -], [-, +], [-, -]: arrays of 4 K
    r_abs = np.sqrt(np.maximum(rho2, 0.0))
    r = np.concatenate((r_abs, r_abs, -r_abs, -r_abs))
    px4, py4, pz4 = np.tile(px, 4), np.tile(py, 4), np.tile(pz, 4)
    rho2_4 = np.tile(rho2, 4)
    e_sign = np.repeat(np.array([1.0, -1.0, 1.0, -1.0]), k)
    q1 = np.arctan2(py4, px4) + np.arctan2(d3, r)
    cos_g = (r * r + pz4 * pz4 - a2 * a2 - big_l * big_l) / (2.0 * a2 * big_l)
    ok_arm = (rho2_4 >= 0.0) & (np.abs(cos_g) <= 1.0)
    g = e_sign * np.arccos(np.clip(cos_g, -1.0, 1.0))
    q3 = g - beta
    q2 = np.arctan2(pz4, r) - np.arctan2(big_l * np.sin(g), a2 + big_l * np.cos(g))
    # R_03 = Rz(q1) Rx(pi/2) Rz(q2 + q3) Rx(-pi/2) has the columns
    # (c1 c23, s1 c23, s23), (-s1, c1, 0), (-c1 s23, -s1 s23, c23); m = R_03^T R_6
    c1, s1 = np.cos(q1), np.sin(q1)
    c23, s23 = np.cos(q2 + q3), np.sin(q2 + q3)
    rx, ry, rz = (np.tile(r6[:, :, j], (4, 1)) for j in range(3))

    def dot(a: FloatArray, b: FloatArray, c: FloatArray, col: FloatArray) -> FloatArray:
        return a * col[:, 0] + b * col[:, 1] + c * col[:, 2]

    m00 = dot(c1 * c23, s1 * c23, s23, rx)
    m10 = dot(-s1, c1, 0.0, rx)
    ux = dot(c1 * c23, s1 * c23, s23, rz)
    uy = dot(-s1, c1, 0.0, rz)
    uz = dot(-c1 * s23, -s1 * s23, c23, rz)
    m20 = dot(-c1 * s23, -s1 * s23, c23, rx)
    m21 = dot(-c1 * s23, -s1 * s23, c23, ry)
    s5_abs = np.hypot(ux, uy)
    degenerate = s5_abs < 1e-9
    safe = np.where(degenerate, 1.0, s5_abs)
    q_all = np.empty((2, 4 * k, N_JOINTS))
    for w, w_sign in enumerate((1.0, -1.0)):
        s5 = w_sign * safe
        qw = q_all[w]
        qw[:, 0], qw[:, 1], qw[:, 2] = q1, q2, q3
        qw[:, 4] = np.arctan2(w_sign * s5_abs, uz)
        qw[:, 3] = np.where(degenerate, seed[3], np.arctan2(-uy / s5, -ux / s5))
        qw[:, 5] = np.where(degenerate, np.arctan2(m10, m00) - seed[3],
                            np.arctan2(-m21 / s5, m20 / s5))
    # branch index b = 2 * arm + wrist, psi fastest: reorder to [b, psi]
    q_flat = np.swapaxes(q_all.reshape(2, 4, k, N_JOINTS), 0, 1).reshape(8 * k, N_JOINTS)
    geo = np.repeat(ok_arm.reshape(4, 1, k), 2, axis=1).reshape(-1)
    sing = np.repeat(degenerate.reshape(4, 1, k), 2, axis=1).reshape(-1)
    wrapped, in_lim = _wrap_to_limits(q_flat, seed, arm._q_lo, arm._q_hi)
    return wrapped, geo & in_lim, sing


def reachable_any(arm: Puma560, p_b: FloatArray, r_n: FloatArray, psi: FloatArray) -> bool:
    """True if some roll angle gives a wrist centre the arm can reach at all."""
    a2 = P560_A_M[1]
    d3 = P560_D_M[2]
    big_l = math.hypot(P560_A_M[2], P560_D_M[3])
    r6 = r_n[None, :, :] @ _rz_batch(psi) @ arm._tool_rot.T
    pw = p_b[None, :] - arm.config.racket.tool_offset_m * r6[:, :, 2]
    rho2 = pw[:, 0] ** 2 + pw[:, 1] ** 2 - d3 * d3
    dist2 = np.maximum(rho2, 0.0) + pw[:, 2] ** 2
    cos_g = (dist2 - a2 * a2 - big_l * big_l) / (2.0 * a2 * big_l)
    return bool(np.any((rho2 >= 0.0) & (np.abs(cos_g) <= 1.0)))


def refine_roll(arm: Puma560, p_b: FloatArray, r_n: FloatArray, seed_c: FloatArray,
                seed: FloatArray, branch: int, psi0: float, dpsi: float,
                q0: FloatArray) -> FloatArray:
    """Refine the roll angle around ``psi0`` (+- ``dpsi``) on two nested local grids of
    ``roll_refine_points`` each, minimising ``branch``'s distance to the seed; returns
    the best configuration (``q0`` if nothing better is found)."""
    best_q, best_c = q0, float(time_distance(arm, q0, seed)[0])
    centre, half = psi0, dpsi
    n = max(5, int(arm.config.ik.roll_refine_points))
    for _ in range(2):
        psi = np.linspace(centre - half, centre + half, n)
        q, valid, _ = ik_grid(arm, p_b, r_n, psi, seed_c)
        qb = q.reshape(8, n, N_JOINTS)[branch]
        cost = np.where(valid.reshape(8, n)[branch], time_distance(arm, qb, seed), np.inf)
        k = int(np.argmin(cost))
        if cost[k] < best_c:
            best_c, best_q = float(cost[k]), qb[k].copy()
        centre, half = float(psi[k]), 2.0 * half / (n - 1)
    return best_q


def polish_near_seed(arm: Puma560, best: IkSolution, p_b: FloatArray, n_b: FloatArray,
                     seed: FloatArray) -> IkSolution:
    """When the seed's racket is already near the target, damped least squares from the
    seed gives the locally nearest solution (minimum-norm steps), which a roll grid can
    miss where the solution is steep in the roll (near the straight wrist). Keep it if
    it is nearer than the closed-form answer."""
    pose = arm.fk(seed, "base")
    if (np.linalg.norm(pose.position_m - p_b) > 0.05
            or angle_between(pose.normal, n_b) > 0.2):
        return best
    local = arm.ik_dls(p_b, n_b, seed, frame="base", max_iterations=30)
    if isinstance(local, IkFailure):
        return best
    if time_distance(arm, local.q, seed)[0] < time_distance(arm, best.q, seed)[0]:
        return local
    return best


def closed_form_ik(arm: Puma560, position_m: ArrayLike, normal: ArrayLike, q_near: ArrayLike,
                   frame: Frame = "stand") -> IkSolution | IkFailure:
    """:meth:`Puma560.ik` (see there): the roll grid over 8 branches, nearest the seed."""
    inputs = ik_inputs(arm, position_m, normal, q_near, "q_near", frame)
    if isinstance(inputs, IkFailure):
        return inputs
    p_b, n_b, seed = inputs
    seed_c = np.clip(seed, arm._q_lo, arm._q_hi)
    cfg = arm.config.ik
    r_n = rot_with_z(n_b)
    fixed_roll = arm.config.racket.normal_tilt_rad == 0.0
    n_grid = 1 if fixed_roll else max(8, int(cfg.roll_grid))
    psi = np.linspace(-math.pi, math.pi, n_grid, endpoint=False)
    if not fixed_roll:
        # the seed's own roll (its racket x axis projected on the target plate plane)
        # and a fine fan around it: near the wrist singularity the solution is steep in
        # psi and a coarse grid alone can miss the seed's basin
        x_seed = arm.fk(seed_c, "base").rotation[:, 0]
        psi_seed = math.atan2(float(x_seed @ r_n[:, 1]), float(x_seed @ r_n[:, 0]))
        fan = psi_seed + np.linspace(-0.05, 0.05, 11)
        psi = np.concatenate((psi, fan))
        n_grid = psi.size
    q, valid, _ = ik_grid(arm, p_b, r_n, psi, seed_c)
    if fixed_roll:
        # psi moves joint 6 alone: the nearest choice keeps q6 where it is
        q[:, 5] = seed_c[5]
    if not reachable_any(arm, p_b, r_n, psi):
        return IkFailure(IkFailureReason.UNREACHABLE,
                         f"racket target {np.round(p_b, 4).tolist()} (base frame) is out "
                         f"of the arm's reach with this normal")
    if not np.any(valid):
        return IkFailure(IkFailureReason.JOINT_LIMIT,
                         "every branch and roll angle violates a joint limit")
    cost8 = np.where(valid, time_distance(arm, q, seed), np.inf).reshape(8, n_grid)
    order = np.argsort(np.min(cost8, axis=1))
    best_sigma = 0.0
    for branch in order:
        kbest = int(np.argmin(cost8[branch]))
        if not math.isfinite(float(cost8[branch, kbest])):
            break
        cand = q[branch * n_grid + kbest]
        if not fixed_roll and kbest < n_grid - 11:
            # not in the seed's fan (already 0.01 rad fine): refine around the grid point
            cand = refine_roll(arm, p_b, r_n, seed_c, seed, int(branch), float(psi[kbest]),
                               2.0 * math.pi / max(8, int(cfg.roll_grid)), cand)
        sigma = arm.task_sigma_min(cand)
        best_sigma = max(best_sigma, sigma)
        if sigma < cfg.min_sigma_m:
            continue
        e_p, e_n = residuals(arm, cand, p_b, n_b)
        if e_p > cfg.position_tol_m or e_n > cfg.normal_tol_rad:
            continue
        best = IkSolution(q=cand, position_error_m=e_p, normal_error_rad=e_n,
                          sigma_min_m=sigma)
        return polish_near_seed(arm, best, p_b, n_b, seed)
    if best_sigma < cfg.min_sigma_m:
        return IkFailure(IkFailureReason.SINGULAR,
                         f"every branch within limits is near a singularity (best task "
                         f"singular value {best_sigma:.4f} m/rad < margin "
                         f"{cfg.min_sigma_m:.4f})")
    return IkFailure(IkFailureReason.NOT_CONVERGED, "closed form residual above tolerance")


def dls_ik(arm: Puma560, position_m: ArrayLike, normal: ArrayLike, q_seed: ArrayLike,
           frame: Frame = "stand", max_iterations: int | None = None,
           ) -> IkSolution | IkFailure:
    """:meth:`Puma560.ik_dls` (see there): damped least squares from ``q_seed``."""
    inputs = ik_inputs(arm, position_m, normal, q_seed, "q_seed", frame)
    if isinstance(inputs, IkFailure):
        return inputs
    p_b, n_b, q = inputs
    cfg = arm.config.ik
    q = np.clip(q, arm._q_lo, arm._q_hi)
    lam2_eye = cfg.dls_damping ** 2 * np.eye(5)
    big_l = cfg.sigma_length_m
    tol_p, tol_n = cfg.position_tol_m * 0.25, cfg.normal_tol_rad * 0.25
    e_norm = ang = math.inf
    task = np.zeros((5, N_JOINTS))
    iterations = cfg.dls_max_iterations if max_iterations is None else max_iterations
    for _ in range(iterations):
        pos, rot_m, jac = arm._pose_jacobian(q)
        n = rot_m[:, 2]
        e_p = p_b - pos
        axis = cross3(n, n_b)
        s_ang = math.sqrt(float(axis @ axis))
        ang = math.atan2(s_ang, float(n @ n_b))
        e_norm = math.sqrt(float(e_p @ e_p))
        task = arm._task_matrix(rot_m, jac)
        if e_norm < tol_p and ang < tol_n:
            break
        rot_vec = axis * (ang / s_ang) if s_ang > 1e-15 else axis
        err = np.empty(5)
        err[:3] = e_p
        err[3:] = big_l * (_perp_basis(n).T @ rot_vec)
        step = task.T @ np.linalg.solve(task @ task.T + lam2_eye, err)
        q = np.clip(q + step, arm._q_lo, arm._q_hi)
    if e_norm > cfg.position_tol_m or ang > cfg.normal_tol_rad:
        at_limit = bool(np.any(q <= arm._q_lo + 1e-9) or np.any(q >= arm._q_hi - 1e-9))
        reason = IkFailureReason.JOINT_LIMIT if at_limit else IkFailureReason.NOT_CONVERGED
        return IkFailure(reason, f"DLS stopped {e_norm * 1e3:.2f} mm / "
                                 f"{math.degrees(ang):.3f} deg from the target")
    sigma = float(np.linalg.svd(task, compute_uv=False)[-1])
    if sigma < cfg.min_sigma_m:
        return IkFailure(IkFailureReason.SINGULAR, f"task singular value {sigma:.4f} m/rad "
                                                   f"< margin {cfg.min_sigma_m:.4f}")
    return IkSolution(q=q, position_error_m=e_norm, normal_error_rad=ang, sigma_min_m=sigma)
