"""The simulated controller's servo step in compiled code (numba).

The readable version is ``ArmController._servo_step_reference`` (numpy on 6-vectors). This
kernel does the same arithmetic, joint by joint, in the same order: on a 6-vector each numpy
call costs a few microseconds whatever its size, and the reference makes about forty of
them per 1 ms servo step, so a moving arm cost the simulated world ~0.3-0.7 ms of every
millisecond it simulated. tests/arm/test_controller.py checks that both give the same
joint states to the bit over whole strikes, braking at the limits included.

Compiled with ``cache=True``: setup-env.sh fills the cache after installing and
:func:`warm_up` loads it at the start of a process.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _brake_bound(room: float, v: float, h: float, a_max: float) -> float:
    """Largest a whose step of h and braking at a_max stay within ``room`` (see
    ``ArmController._brake_bound``, of which this is the scalar form)."""
    qa = h * h / (2.0 * a_max)
    qb = 0.5 * h * h + v * h / a_max
    qc = v * h + v * v / (2.0 * a_max) - room
    disc = qb * qb - 4.0 * qa * qc
    a_quad = (-qb + math.sqrt(max(disc, 0.0))) / (2.0 * qa)
    a_lin = 2.0 * (room - v * h) / (h * h)
    if disc >= 0.0 and v + a_quad * h > 0.0:
        return a_quad
    return a_lin


@njit(cache=True, nogil=True)
def servo_step_kernel(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, ref: np.ndarray,
                      tracking: bool, omega_rad_s: float, h: float, q_min: np.ndarray,
                      q_max: np.ndarray, v_max: np.ndarray, a_max: np.ndarray) -> bool:
    """One servo step of ``h`` s on q (rad), dq (rad/s), ddq (rad/s^2), in place.

    ``tracking``: follow ``ref`` with the critically damped servo, else brake to a stop.
    True when tracking and the joints have settled on the reference (the caller then sets
    q = ref and zeroes dq and ddq, as the reference does); for braking, True when every
    |dq| < 1e-12 (the caller zeroes dq).
    """
    n = q.shape[0]
    settled = True
    for j in range(n):
        qj = q[j]
        vj = dq[j]
        if tracking:
            a_des = omega_rad_s * omega_rad_s * (ref[j] - qj) - 2.0 * omega_rad_s * vj
        else:
            a_des = -vj / h
        lo = max(-a_max[j], (-v_max[j] - vj) / h)
        hi = min(a_max[j], (v_max[j] - vj) / h)
        hi = min(hi, _brake_bound(q_max[j] - qj, vj, h, a_max[j]))
        lo = max(lo, -_brake_bound(qj - q_min[j], -vj, h, a_max[j]))
        a = min(max(a_des, lo), hi)
        if lo > hi:
            a = min(max(-vj / h, -a_max[j]), a_max[j])
        q_new = qj + vj * h + 0.5 * a * h * h
        dq_new = vj + a * h
        q[j] = min(max(q_new, q_min[j]), q_max[j])
        dq[j] = min(max(dq_new, -v_max[j]), v_max[j])
        ddq[j] = a
    for j in range(n):
        if tracking:
            if not (abs(ref[j] - q[j]) < 1e-10 and abs(dq[j]) < 1e-9):
                settled = False
        elif not abs(dq[j]) < 1e-12:
            settled = False
    return settled


def warm_up() -> None:
    """Compile (or load from the cache) the kernel before the first servo step needs it."""
    z = np.zeros(6)
    one = np.ones(6)
    servo_step_kernel(z.copy(), z.copy(), z.copy(), z.copy(), True, 50.0, 1e-3, -one, one,
                      one, one)
