"""PUMA-560 with a racket plate: pinocchio model, forward kinematics, Jacobian and IK."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from swingstrike.arm.puma560_config import N_JOINTS, Puma560Config
from swingstrike.arm.racket import RacketState
from swingstrike.refusal import Refusal, RefusalReason

FloatArray = NDArray[np.float64]
Frame = Literal["stand", "base"]

# Standard Denavit-Hartenberg parameters of Corke's ``p560`` (Robotics Toolbox,
# roboticstoolbox/models/DH/Puma560.py and mdl_puma560.m; kinematics from Corke &
# Armstrong-Helouvry, "A search for consensus among model parameters reported for the
# PUMA 560 robot", ICRA 1994). Link i: A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
P560_A_M: tuple[float, ...] = (0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0)
P560_D_M: tuple[float, ...] = (0.0, 0.0, 0.15005, 0.4318, 0.0, 0.0)
P560_ALPHA_RAD: tuple[float, ...] = (math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, -math.pi / 2,
                                     0.0)


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product of two 3-vectors (np.cross is ~20x slower on this size)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def angle_between(a: FloatArray, b: FloatArray) -> float:
    """Angle between two vectors (rad), atan2(|a x b|, a . b): accurate near 0 and pi."""
    c = cross3(a, b)
    return math.atan2(math.sqrt(float(c @ c)), float(a @ b))


def _unit(v: FloatArray) -> FloatArray | None:
    n = float(np.linalg.norm(v))
    if not math.isfinite(n) or n < 1e-9:
        return None
    return v / n


def _perp_basis(n: FloatArray) -> FloatArray:
    """Two unit vectors (columns of a 3x2 matrix) orthogonal to the unit vector n."""
    x, y, z = float(n[0]), float(n[1]), float(n[2])
    if abs(x) < 0.9:  # b1 = n x e_x
        b1 = np.array([0.0, z, -y])
    else:  # b1 = n x e_y
        b1 = np.array([-z, 0.0, x])
    b1 /= math.sqrt(float(b1 @ b1))
    b2 = np.array([y * b1[2] - z * b1[1], z * b1[0] - x * b1[2], x * b1[1] - y * b1[0]])
    out = np.empty((3, 2))
    out[:, 0], out[:, 1] = b1, b2
    return out


def _rz_batch(angle: FloatArray) -> FloatArray:
    """Rotations about z by each angle: array (K, 3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((angle.size, 3, 3))
    out[:, 0, 0] = c
    out[:, 0, 1] = -s
    out[:, 1, 0] = s
    out[:, 1, 1] = c
    out[:, 2, 2] = 1.0
    return out


def _rot_y(angle: float) -> FloatArray:
    """Rotation about y by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _wrap_to_limits(q: FloatArray, seed: FloatArray, lo: FloatArray,
                    hi: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Each angle q[i, j] + 2 pi k inside [lo_j, hi_j] nearest seed_j; mask of rows where
    every joint has such a value. (The value nearest the seed is in range, or one turn
    towards the range is the nearest in-range value.)"""
    two_pi = 2.0 * math.pi
    v = q + two_pi * np.round((seed[None, :] - q) / two_pi)
    v = np.where(v > hi[None, :], v - two_pi, v)
    v = np.where(v < lo[None, :], v + two_pi, v)
    ok = np.all((v >= lo[None, :]) & (v <= hi[None, :]), axis=1)
    return v, ok


@dataclass(frozen=True, eq=False)
class RacketPose:
    """Pose of the racket frame: face centre ``position_m`` (m), ``rotation`` (3x3, columns
    = racket x, y, z axes); ``normal`` = rotation[:, 2]."""

    position_m: FloatArray
    rotation: FloatArray

    @property
    def normal(self) -> FloatArray:
        """Unit plate normal (racket z axis)."""
        return self.rotation[:, 2].copy()


class IkFailureReason(Enum):
    """Why inverse kinematics found no acceptable configuration."""

    INVALID_INPUT = "invalid input"
    UNREACHABLE = "unreachable"
    JOINT_LIMIT = "joint limit"
    SINGULAR = "singular"
    NOT_CONVERGED = "not converged"


@dataclass(frozen=True)
class IkFailure:
    """No configuration: ``reason`` and a sentence saying what was wrong.

    The IK's own result, not a :class:`~swingstrike.refusal.Refusal`: it is about one racket
    pose, and its reasons are the solver's (NOT_CONVERGED is a numerical outcome, not a
    reason to give a strike). The strike refusals it becomes are chosen by the caller
    (:meth:`refusal`: the planner's "unreachable", the arm's "strike line unreachable")."""

    reason: IkFailureReason
    detail: str

    def __bool__(self) -> bool:
        return False

    def refusal(self, where: str, unreachable: RefusalReason = RefusalReason.UNREACHABLE
                ) -> Refusal:
        """The strike refusal this failure at ``where`` gives: "where: detail", an
        unreachable or unconverged pose as ``unreachable``, the rest by the same name."""
        mapping = {IkFailureReason.UNREACHABLE: unreachable,
                   IkFailureReason.JOINT_LIMIT: RefusalReason.JOINT_LIMIT,
                   IkFailureReason.SINGULAR: RefusalReason.SINGULAR,
                   IkFailureReason.INVALID_INPUT: RefusalReason.INVALID_INPUT,
                   IkFailureReason.NOT_CONVERGED: unreachable}
        return Refusal(mapping[self.reason], f"{where}: {self.detail}")


@dataclass(frozen=True, eq=False)
class IkSolution:
    """A configuration ``q`` (rad) reaching the racket target, with its residuals and the
    task Jacobian's smallest singular value ``sigma_min_m`` (singularity margin)."""

    q: FloatArray
    position_error_m: float
    normal_error_rad: float
    sigma_min_m: float


def dh_transform(theta: float, d: float, a: float, alpha: float) -> FloatArray:
    """Standard DH link transform A = Rz(theta) Tz(d) Tx(a) Rx(alpha) as a 4x4 matrix."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def dh_forward_kinematics(q: ArrayLike, tool_offset_m: float = 0.0, normal_tilt_rad: float = 0.0,
                          a_m: Sequence[float] = P560_A_M, d_m: Sequence[float] = P560_D_M,
                          alpha_rad: Sequence[float] = P560_ALPHA_RAD) -> FloatArray:
    """Plain-numpy DH chain, independent of pinocchio (the reference for tests).

    T = A_1(q_1) ... A_6(q_6) Tz(tool_offset) Ry(normal_tilt): the racket frame in the DH
    base frame.
    """
    qv = np.asarray(q, dtype=float).reshape(-1)
    t = np.eye(4)
    for j in range(len(a_m)):
        t = t @ dh_transform(float(qv[j]), d_m[j], a_m[j], alpha_rad[j])
    c, s = math.cos(normal_tilt_rad), math.sin(normal_tilt_rad)
    tool = np.array([[c, 0.0, s, 0.0], [0.0, 1.0, 0.0, 0.0], [-s, 0.0, c, tool_offset_m],
                     [0.0, 0.0, 0.0, 1.0]])
    return t @ tool


class Puma560:
    """The PUMA-560 with its racket, as a pinocchio model (world = the DH base frame).

    Joint i is a revolute joint about its local z axis, placed in joint i-1's frame by
    Tz(d_{i-1}) Tx(a_{i-1}) Rx(alpha_{i-1}) (the constant part of Corke's A_{i-1}), so the
    pinocchio joint frames coincide with Corke's DH frames 0..5 before rotation; the
    flange (frame 6) and the racket (flange + tool offset along z) are operational frames.
    """

    def __init__(self, config: Puma560Config | None = None) -> None:
        self.config = config if config is not None else Puma560Config()
        lim = self.config.limits
        self.limits = lim
        self.model = pin.Model()
        self.model.name = "puma560_racket"
        parent = 0
        placement = pin.SE3.Identity()
        for j in range(N_JOINTS):
            parent = self.model.addJoint(
                parent, pin.JointModelRZ(), placement, f"joint{j + 1}",
                np.array([1e3]), np.array([lim.dq_max_rad_s[j]]),
                np.array([lim.q_min_rad[j]]), np.array([lim.q_max_rad[j]]))
            self.model.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
            placement = pin.SE3(dh_transform(0.0, P560_D_M[j], P560_A_M[j], P560_ALPHA_RAD[j]))
        self.flange_frame_id = self.model.addFrame(
            pin.Frame("flange", parent, 0, placement, pin.FrameType.OP_FRAME))
        tool = pin.SE3(self.config.racket.tool_transform())
        self.racket_frame_id = self.model.addFrame(
            pin.Frame("racket", parent, 0, placement * tool, pin.FrameType.OP_FRAME))
        self.data = self.model.createData()
        self.base_in_stand = self.config.base.transform()
        self._r_sb = np.array(self.base_in_stand.rotation)
        self._t_sb = np.array(self.base_in_stand.translation)
        self._q_lo = lim.q_min + self.config.ik.limit_margin_rad
        self._q_hi = lim.q_max - self.config.ik.limit_margin_rad
        self._dq_max = lim.dq_max
        self._tool_rot = _rot_y(self.config.racket.normal_tilt_rad)

    # ----------------------------------------------------------------- frames
    def stand_to_base_point(self, p_stand: ArrayLike) -> FloatArray:
        """A point from the stand frame into the base frame: p_b = R^T (p_s - t)."""
        return self._r_sb.T @ (np.asarray(p_stand, dtype=float) - self._t_sb)

    def stand_to_base_vector(self, v_stand: ArrayLike) -> FloatArray:
        """A free vector from the stand frame into the base frame: v_b = R^T v_s."""
        return self._r_sb.T @ np.asarray(v_stand, dtype=float)

    def base_to_stand_point(self, p_base: ArrayLike) -> FloatArray:
        """A point from the base frame into the stand frame: p_s = R p_b + t."""
        return self._r_sb @ np.asarray(p_base, dtype=float) + self._t_sb

    def base_to_stand_vector(self, v_base: ArrayLike) -> FloatArray:
        """A free vector from the base frame into the stand frame: v_s = R v_b."""
        return self._r_sb @ np.asarray(v_base, dtype=float)

    # ----------------------------------------------------------------- forward
    def _q(self, q: ArrayLike) -> FloatArray:
        qv = np.asarray(q, dtype=float).reshape(-1)
        if qv.shape != (N_JOINTS,):
            raise ValueError(f"expected 6 joint angles, got shape {qv.shape}")
        return qv

    def fk(self, q: ArrayLike, frame: Frame = "stand") -> RacketPose:
        """Racket pose (face centre, rotation, normal) at joint angles q (rad)."""
        qv = self._q(q)
        pin.forwardKinematics(self.model, self.data, qv)
        m = pin.updateFramePlacement(self.model, self.data, self.racket_frame_id)
        p, r = np.array(m.translation), np.array(m.rotation)
        if frame == "stand":
            p, r = self._r_sb @ p + self._t_sb, self._r_sb @ r
        return RacketPose(position_m=p, rotation=r)

    def fk_flange(self, q: ArrayLike) -> RacketPose:
        """Flange (Corke's frame 6) pose in the base frame."""
        pin.forwardKinematics(self.model, self.data, self._q(q))
        m = pin.updateFramePlacement(self.model, self.data, self.flange_frame_id)
        return RacketPose(position_m=np.array(m.translation), rotation=np.array(m.rotation))

    def jacobian(self, q: ArrayLike, frame: Frame = "stand") -> FloatArray:
        """6x6 Jacobian of the racket face centre: [v; omega] = J dq, with v (m/s) the
        velocity of the face centre and omega (rad/s) the angular velocity, both expressed
        in ``frame`` (pinocchio LOCAL_WORLD_ALIGNED, rotated into the stand if asked)."""
        qv = self._q(q)
        j = np.array(pin.computeFrameJacobian(self.model, self.data, qv, self.racket_frame_id,
                                              pin.ReferenceFrame.LOCAL_WORLD_ALIGNED))
        if frame == "stand":
            j = np.vstack((self._r_sb @ j[:3], self._r_sb @ j[3:]))
        return j

    def racket_state(self, q: ArrayLike, dq: ArrayLike, frame: Frame = "stand") -> RacketState:
        """Racket pose and twist from joint angles q (rad) and rates dq (rad/s)."""
        pose = self.fk(q, frame)
        twist = self.jacobian(q, frame) @ np.asarray(dq, dtype=float).reshape(N_JOINTS)
        return RacketState(position_m=pose.position_m, rotation=pose.rotation,
                           velocity_m_s=twist[:3], angular_velocity_rad_s=twist[3:],
                           plate_half_size_m=self.config.racket.plate_half_size_m,
                           plate_half_thickness_m=self.config.racket.plate_half_thickness_m)

    def racket_velocity(self, q: ArrayLike, dq: ArrayLike,
                        frame: Frame = "stand") -> tuple[FloatArray, FloatArray]:
        """(v, omega): face-centre velocity (m/s) and angular velocity (rad/s) = J(q) dq."""
        twist = self.jacobian(q, frame) @ np.asarray(dq, dtype=float).reshape(N_JOINTS)
        return twist[:3], twist[3:]

    def manipulability(self, q: ArrayLike) -> float:
        """Yoshikawa manipulability sqrt(det(J_v J_v^T)) of the face centre (m^3/rad^3)."""
        jv = self.jacobian(q, "base")[:3]
        return float(math.sqrt(max(np.linalg.det(jv @ jv.T), 0.0)))

    def within_limits(self, q: ArrayLike, margin_rad: float = 0.0) -> bool:
        """True if every joint is inside its position limits shrunk by ``margin_rad``."""
        qv = self._q(q)
        return bool(np.all(qv >= self.limits.q_min + margin_rad)
                    and np.all(qv <= self.limits.q_max - margin_rad))

    # ----------------------------------------------------------------- inverse
    def ik(self, position_m: ArrayLike, normal: ArrayLike, q_near: ArrayLike,
           frame: Frame = "stand") -> IkSolution | IkFailure:
        """Configuration nearest ``q_near`` putting the racket face centre at ``position_m``
        with plate normal ``normal``; the rotation psi about the normal is free.

        Closed form (``puma560_ik.ik_grid``) on a grid of ``ik.roll_grid`` roll angles (plus
        a fine fan around the seed's own roll, where the solution is steep near the straight
        wrist) times 8 branches (shoulder left/right, elbow up/down, wrist flip), each joint
        wrapped to the value nearest the seed inside the limits (shrunk by
        ``limit_margin_rad``). The roll
        freedom is used to minimise the distance to ``q_near``: the best grid point of each
        branch is refined on two nested local grids of psi, and the branches are tried in
        order of distance max_j |q_j - q_near_j| / dq_max_j (the time the slowest joint
        needs at full speed) until one passes the singularity margin (task singular value
        >= ``min_sigma_m``) and the pinocchio forward-kinematics check. When the seed's
        racket is within 5 cm / 0.2 rad of the target, damped least squares from the seed
        (locally nearest) replaces that answer if it is nearer. With the plate
        normal along the flange axis (tilt 0) psi is joint 6 alone and the answer keeps
        q6 = q_near[5]. Failure says why: UNREACHABLE (no branch exists), JOINT_LIMIT
        (every branch violates a limit), SINGULAR (every branch within limits is too close
        to a singularity).
        """
        from swingstrike.arm.puma560_ik import closed_form_ik

        return closed_form_ik(self, position_m, normal, q_near, frame)

    def _pose_jacobian(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(face centre, rotation, 6x6 LOCAL_WORLD_ALIGNED Jacobian) in the base frame, from
        one pinocchio call."""
        j = pin.computeFrameJacobian(self.model, self.data, q, self.racket_frame_id,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        m = self.data.oMf[self.racket_frame_id]
        return np.array(m.translation), np.array(m.rotation), np.array(j)

    def _task_matrix(self, rot: FloatArray, jac: FloatArray) -> FloatArray:
        """5x6 strike-task Jacobian [J_v; L B^T J_omega] for racket rotation ``rot``."""
        b = _perp_basis(rot[:, 2])
        task = np.empty((5, N_JOINTS))
        task[:3] = jac[:3]
        task[3:] = self.config.ik.sigma_length_m * (b.T @ jac[3:])
        return task

    def task_jacobian(self, q: ArrayLike) -> FloatArray:
        """5x6 strike-task Jacobian [J_v; L B^T J_omega] at q (base frame; B orthogonal to the
        normal, L = ``sigma_length_m``): its null space is the free roll about the normal."""
        _, rot, jac = self._pose_jacobian(self._q(q))
        return self._task_matrix(rot, jac)

    def task_sigma_min(self, q: ArrayLike) -> float:
        """Singularity margin of the strike task (contact point + normal) at q, in m/rad.

        Task Jacobian (5x6): rows J_v (3) and L B^T J_omega (2), with B a basis orthogonal
        to the normal (rotation about the normal is free) and L = ``sigma_length_m``.
        Returns its smallest (5th) singular value; 0 at a singularity of the task.
        """
        _, rot, jac = self._pose_jacobian(self._q(q))
        return float(np.linalg.svd(self._task_matrix(rot, jac), compute_uv=False)[-1])

    def ik_dls(self, position_m: ArrayLike, normal: ArrayLike, q_seed: ArrayLike,
               frame: Frame = "stand", max_iterations: int | None = None,
               ) -> IkSolution | IkFailure:
        """Damped least squares IK from ``q_seed`` with pinocchio (local, generic).

        Iterates dq = J^T (J J^T + lambda^2 I)^-1 e on the 5-row task: e = [c* - c;
        L B^T theta u] (theta u: the rotation taking the current normal n onto n*),
        J = [J_v; L B^T J_omega] (B orthogonal to n, L = ``sigma_length_m``), clamping q to
        the limits after each step. The minimum-norm step leaves the free rotation about
        the normal where it is, so warm-started along a path the roll changes smoothly.
        Converges to the solution the seed leads to; no branch enumeration.
        """
        from swingstrike.arm.puma560_ik import dls_ik

        return dls_ik(self, position_m, normal, q_seed, frame, max_iterations)
