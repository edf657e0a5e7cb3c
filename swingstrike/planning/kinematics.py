"""Thin adapter over the arm model: the configurations at P0, impact and P1 on one IK branch."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from swingstrike.arm.puma560 import IkFailure, IkFailureReason, IkSolution, Puma560

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True, eq=False)
class StrokeConfigurations:
    """Joint angles (rad) at P0, the impact and P1, and the smallest task singular value
    (m/rad) of the three (the arm's singularity measure)."""

    q_p0: np.ndarray
    q_impact: np.ndarray
    q_p1: np.ndarray
    sigma_min_m: float


class StrokeKinematics:
    """The stroke's joint configurations with the arm package's pinocchio model and IK.

    The impact configuration comes from the arm's closed-form IK (``Puma560.ik``: the
    branch and roll nearest the current configuration, joint limits with the arm's margin,
    its singularity margin) or, when re-planning the same root, from damped least squares
    warm-started at the previous solution. The other configurations are then reached by
    walking the strike line in ``steps`` equal steps per half (0.1 m each by default) of
    damped least squares (the same 5-row
    task as ``Puma560.ik_dls``: contact point and normal, roll about the normal free),
    which keeps the branch and changes the roll minimally, as the arm's ``follow_line``
    will when the committed plan's line is walked from P0 (``StrikePlanner.commit``; that
    dense walk is the path the sequencer follows). ``ik_dls``'s single long
    jump of 0.2 m is unreliable (it can stall against a joint limit); short steps converge
    in 2-3 iterations each.
    """

    def __init__(self, arm: Puma560, steps: int = 2, max_iterations: int = 12) -> None:
        self.arm = arm
        self.steps = max(1, int(steps))
        self.max_iterations = max(2, int(max_iterations))
        self._model = arm.model
        self._data = arm.model.createData()
        self._fid = arm.racket_frame_id
        cfg = arm.config.ik
        self._lo = arm.limits.q_min + cfg.limit_margin_rad
        self._hi = arm.limits.q_max - cfg.limit_margin_rad
        self._tol_p = cfg.position_tol_m
        self._tol_n = cfg.normal_tol_rad
        self._big_l = cfg.sigma_length_m
        self._lam2 = cfg.dls_damping ** 2
        self._min_sigma = cfg.min_sigma_m

    def _solve_step(self, q: np.ndarray, p_b: np.ndarray, n_b: np.ndarray
                    ) -> tuple[np.ndarray, float, float]:
        """DLS iterations from q to the base-frame target (p_b, n_b): (q, |e_p|, angle).

        Task (5 x 6): [J_v; L B^T J_w] with B = the racket's own x, y axes (orthogonal to its
        normal n), error [c* - c; L B^T (n x n*) angle / |n x n*|];
        dq = T^T (T T^T + lambda^2 I)^-1 e."""
        m, d, fid = self._model, self._data, self._fid
        big_l = self._big_l
        nbx, nby, nbz = float(n_b[0]), float(n_b[1]), float(n_b[2])
        e_pn, ang = math.inf, math.inf
        task = np.empty((5, 6))
        err = np.empty(5)
        damp = self._lam2 * np.eye(5)
        for _ in range(self.max_iterations):
            j = pin.computeFrameJacobian(m, d, q, fid, _LWA)
            pose = d.oMf[fid]
            r = pose.rotation
            e_p = p_b - pose.translation
            nx, ny, nz = float(r[0, 2]), float(r[1, 2]), float(r[2, 2])
            cx, cy, cz = ny * nbz - nz * nby, nz * nbx - nx * nbz, nx * nby - ny * nbx
            s = math.sqrt(cx * cx + cy * cy + cz * cz)
            ang = math.atan2(s, nx * nbx + ny * nby + nz * nbz)
            e_pn = math.sqrt(float(e_p @ e_p))
            if e_pn < 0.5 * self._tol_p and ang < 0.5 * self._tol_n:
                break
            k = ang / s if s > 1e-12 else 1.0
            b = r[:, :2]
            task[:3] = j[:3]
            task[3:] = big_l * (b.T @ j[3:])
            err[:3] = e_p
            err[3] = big_l * k * (b[0, 0] * cx + b[1, 0] * cy + b[2, 0] * cz)
            err[4] = big_l * k * (b[0, 1] * cx + b[1, 1] * cy + b[2, 1] * cz)
            q = q + task.T @ np.linalg.solve(task @ task.T + damp, err)
        return q, e_pn, ang

    def _walk(self, q: np.ndarray, start: np.ndarray, end: np.ndarray, n_b: np.ndarray
              ) -> np.ndarray | IkFailure:
        """Follow the base-frame segment start -> end with the normal fixed, from q at start."""
        for k in range(1, self.steps + 1):
            target = start + (end - start) * (k / self.steps)
            q, e_p, ang = self._solve_step(q, target, n_b)
            if np.any(q < self._lo) or np.any(q > self._hi):
                return IkFailure(IkFailureReason.JOINT_LIMIT,
                                 f"the strike line leaves the joint limits ({k}/{self.steps} "
                                 f"of the way)")
        if e_p > self._tol_p or ang > self._tol_n:
            return IkFailure(IkFailureReason.NOT_CONVERGED,
                             f"line following stopped {e_p * 1e3:.2f} mm / "
                             f"{math.degrees(ang):.3f} deg from the target")
        return q

    def solve(self, contact_m: np.ndarray, p0_m: np.ndarray, p1_m: np.ndarray,
              normal: np.ndarray, q_near: np.ndarray,
              warm: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
              ) -> StrokeConfigurations | IkFailure:
        """Configurations for a stroke given in the stand frame (contact point, P0, P1,
        unit normal). ``q_near``: the current configuration (the closed-form IK picks the
        solution nearest it); ``warm``: the previous plan's (q_p0, q_impact, q_p1) of the
        same root, to re-solve by damped least squares from."""
        arm = self.arm
        n_b = arm.stand_to_base_vector(normal)
        c_b = arm.stand_to_base_point(contact_m)
        p0_b = arm.stand_to_base_point(p0_m)
        p1_b = arm.stand_to_base_point(p1_m)
        if warm is not None:
            qs = []
            for q_prev, target in zip(warm, (p0_b, c_b, p1_b)):
                q, e_p, ang = self._solve_step(np.asarray(q_prev, dtype=float), target, n_b)
                if (e_p > self._tol_p or ang > self._tol_n or np.any(q < self._lo)
                        or np.any(q > self._hi)):
                    break
                qs.append(q)
            if len(qs) == 3:
                out = self._checked(qs[0], qs[1], qs[2])
                if not isinstance(out, IkFailure):
                    return out
        # 1. as the sequencer does: P0 nearest q_near (where the arm goes first), then the
        #    line walked through the impact to P1; 2. the impact nearest q_near, walked both
        #    ways; 3. P1 nearest q_near, walked back: other rolls about the normal.
        first: IkFailure | None = None
        for start_m in (p0_m, contact_m, p1_m):
            sol = arm.ik(start_m, normal, q_near)
            if isinstance(sol, IkFailure):
                first = first or sol
                if sol.reason in (IkFailureReason.UNREACHABLE, IkFailureReason.INVALID_INPUT):
                    continue
                continue
            assert isinstance(sol, IkSolution)
            if start_m is contact_m:
                out = self._from_impact(sol.q, c_b, p0_b, p1_b, n_b)
            else:
                a_b, b_b = (p0_b, p1_b) if start_m is p0_m else (p1_b, p0_b)
                out = self._through(sol.q, a_b, c_b, b_b, n_b, start_m is p0_m)
            if not isinstance(out, IkFailure):
                return out
            first = first or out
        assert first is not None
        return first

    def _through(self, q_start: np.ndarray, a_b: np.ndarray, c_b: np.ndarray, b_b: np.ndarray,
                 n_b: np.ndarray, forward: bool) -> StrokeConfigurations | IkFailure:
        """Walk a -> impact -> b from q_start at a (forward: a = P0)."""
        mid = self._walk(q_start, a_b, c_b, n_b)
        if isinstance(mid, IkFailure):
            return IkFailure(mid.reason, f"{'P0' if forward else 'P1'} to impact: {mid.detail}")
        end = self._walk(mid, c_b, b_b, n_b)
        if isinstance(end, IkFailure):
            return IkFailure(end.reason, f"impact to {'P1' if forward else 'P0'}: {end.detail}")
        return self._checked(q_start, mid, end) if forward else self._checked(end, mid, q_start)

    def _from_impact(self, q_imp: np.ndarray, c_b: np.ndarray, p0_b: np.ndarray,
                     p1_b: np.ndarray, n_b: np.ndarray) -> StrokeConfigurations | IkFailure:
        q0 = self._walk(q_imp, c_b, p0_b, n_b)
        if isinstance(q0, IkFailure):
            return IkFailure(q0.reason, f"P0: {q0.detail}")
        q1 = self._walk(q_imp, c_b, p1_b, n_b)
        if isinstance(q1, IkFailure):
            return IkFailure(q1.reason, f"P1: {q1.detail}")
        return self._checked(q0, q_imp, q1)

    def _checked(self, q0: np.ndarray, q_imp: np.ndarray,
                 q1: np.ndarray) -> StrokeConfigurations | IkFailure:
        arm = self.arm
        sigma = min(arm.task_sigma_min(q) for q in (q0, q_imp, q1))
        if sigma < self._min_sigma:
            return IkFailure(IkFailureReason.SINGULAR,
                             f"the stroke passes near a singularity (task singular value "
                             f"{sigma:.4f} m/rad < margin {self._min_sigma:.4f})")
        return StrokeConfigurations(q_p0=q0, q_impact=q_imp, q_p1=q1, sigma_min_m=sigma)
