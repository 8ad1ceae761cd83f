"""The 1 kHz tick of ``FrankaBackend``, compiled: libfranka's robot state and model in, the
torque command, the log row and the reflex/stop verdict out, in one call.

libfranka's bindings hand every quantity over as a Python list (``O_T_EE`` and the
Jacobian column-major, the mass matrix column-major). The loop copies them into arrays it
allocated before the motion, and ``franka_tick`` does the rest in one compiled call (no
Python object is made; the law's few small scratch arrays live in Numba's heap): the
Jacobian and its finite-difference derivative (libfranka gives no J̇), J B⁻¹ by a 7 × 7
Cholesky solve, the TCP pose, the project's impedance law (``control.kernel``, the kernel
the simulator runs), the force reflex on f̂ = K (x_d − x), a non-finite check and the plan's
stop condition. ``numpy_tick`` is the same tick written with ``control.impedance``'s NumPy
laws: the reference the compiled tick is tested against and benchmarked beside.

Hand-written: no maintained package runs an impedance law on libfranka's model arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from assemblylearn.control.impedance import franka_law, shaped_law
from assemblylearn.control.kernel import (
    FORCE,
    NONFINITE,
    OK,
    STOP,
    cholesky_in_place,
    control_step_at,
    force_exceeds,
    stop_condition,
)
from assemblylearn.seam import rotations

FloatArray = NDArray[np.float64]
N_JOINTS = 7


@njit(cache=True, nogil=True)
def franka_tick(k: int, j: int, dt: float, shaped: bool, o_t_ee: np.ndarray,
                jac_cm: np.ndarray, mass_cm: np.ndarray, coriolis: np.ndarray, q: np.ndarray,
                dq: np.ndarray, jj: np.ndarray, jac_prev: np.ndarray, jbinv: np.ndarray,
                chol: np.ndarray, xpos: np.ndarray, xmat: np.ndarray, sp_pos: np.ndarray,
                sp_qinv: np.ndarray, sp_vel: np.ndarray, sp_acc: np.ndarray,
                gains: np.ndarray, q_post: np.ndarray, kn: float, dn: float, tau: np.ndarray,
                log_x: np.ndarray, log_tau: np.ndarray, log_q: np.ndarray, log_dq: np.ndarray,
                stiff: np.ndarray, force_limit: float, stop: np.ndarray
                ) -> int:  # pragma: no cover - compiled
    """One tick against setpoint sample ``k``, logged at row ``j``; ``dt`` the tick's
    duration [s]. Returns OK, FORCE (‖f̂_xyz‖ above ``force_limit``), NONFINITE (``tau``
    then holds the Coriolis torques alone: nothing non-finite reaches the robot) or STOP
    (``stop`` = [press_n, below_z_m, first sample], as ``SubtaskPlan.stop.as_array``).

    Shapes: o_t_ee (16,), jac_cm (42,), mass_cm (49,), coriolis, q, dq, q_post, tau (7,);
    jj (12, 7) ← [J; J̇]; jac_prev (6, 7), J of the previous tick, updated; jbinv (6, 7);
    chol (7, 7) scratch; xpos (3,), xmat (9,) row-major; setpoints and logs as
    ``control.kernel.control_step``.
    """
    for r in range(6):
        for c in range(N_JOINTS):
            v = jac_cm[c * 6 + r]
            jj[r, c] = v
            jj[6 + r, c] = (v - jac_prev[r, c]) / dt if dt > 0.0 else 0.0
            jac_prev[r, c] = v
    # B = L Lᵀ (B symmetric positive definite), then J B⁻¹ row by row: B⁻¹ Jᵀ's columns
    for r in range(N_JOINTS):
        for c in range(r + 1):
            chol[r, c] = mass_cm[c * N_JOINTS + r]
    cholesky_in_place(chol, N_JOINTS)
    for row in range(6):
        for r in range(N_JOINTS):
            s = jj[row, r]
            for m in range(r):
                s -= chol[r, m] * jbinv[row, m]
            jbinv[row, r] = s / chol[r, r]
        for r in range(N_JOINTS - 1, -1, -1):
            s = jbinv[row, r]
            for m in range(r + 1, N_JOINTS):
                s -= chol[m, r] * jbinv[row, m]
            jbinv[row, r] = s / chol[r, r]
    for r in range(3):
        xpos[r] = o_t_ee[12 + r]
        for c in range(3):
            xmat[r * 3 + c] = o_t_ee[c * 4 + r]
    control_step_at(k, j, shaped, jj, jbinv, coriolis, q, dq, xpos, xmat, sp_pos, sp_qinv,
                    sp_vel, sp_acc, gains, q_post, kn, dn, tau, log_x, q, log_tau, log_q,
                    log_dq)
    for c in range(N_JOINTS):
        if not (math.isfinite(tau[c]) and math.isfinite(dq[c])):
            for m in range(N_JOINTS):
                tau[m] = coriolis[m] if math.isfinite(coriolis[m]) else 0.0
            return NONFINITE
    if force_exceeds(k, j, stiff, sp_pos, log_x, force_limit):
        return FORCE
    if stop_condition(k, j, stiff, sp_pos, log_x, stop):
        return STOP
    return OK


def pose_of(o_t_ee: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """TCP position [m] and quaternion wxyz from libfranka's ``O_T_EE`` (column-major 4×4)."""
    m = np.asarray(o_t_ee, dtype=float).reshape(4, 4).T
    return m[:3, 3].copy(), rotations.matrix_to_quat_wxyz(m[:3, :3])


def jacobian_of(jac_cm: ArrayLike) -> FloatArray:
    """libfranka's zero Jacobian (column-major) as shape (6, 7)."""
    return np.asarray(jac_cm, dtype=float).reshape(N_JOINTS, 6).T


def jbinv_of(mass_cm: ArrayLike, jac: FloatArray) -> FloatArray:
    """J B⁻¹, shape (6, 7), from libfranka's mass matrix B: B is symmetric, so (B⁻¹ Jᵀ)ᵀ."""
    b = np.asarray(mass_cm, dtype=float).reshape(N_JOINTS, N_JOINTS)
    result: FloatArray = np.linalg.solve(b, jac.T).T
    return result


def warm_tick() -> None:
    """Run ``franka_tick`` once on dummy arrays of the loop's types, both laws, so that
    compiling it (or loading it from Numba's cache, ~0.2 s) never falls into a motion."""
    f7, z = np.zeros(7), np.zeros
    eye = np.eye(7).T.ravel().copy()
    tee = np.eye(4).T.ravel().copy()
    for shaped in (True, False):
        franka_tick(0, 0, 0.001, shaped, tee, z(42), eye, f7.copy(), f7.copy(), f7.copy(),
                    z((12, 7)), z((6, 7)), z((6, 7)), z((7, 7)), z(3), z(9), z((2, 3)),
                    np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)), z((2, 6)), z((2, 6)), z((6, 12)),
                    f7.copy(), 0.0, 0.0, f7.copy(), z((2, 7)), z((2, 7)), z((2, 7)), z((2, 7)),
                    z(6), 40.0, np.array([math.inf, -math.inf, 2.0]))


def numpy_tick(k: int, dt: float, shaped: bool, o_t_ee: ArrayLike, jac_cm: ArrayLike,
               mass_cm: ArrayLike, coriolis: ArrayLike, q: FloatArray, dq: FloatArray,
               jac_prev: FloatArray, sp_pos: FloatArray, sp_quat: FloatArray,
               sp_vel: FloatArray, sp_acc: FloatArray, gains: FloatArray, q_post: FloatArray,
               kn: float, dn: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The law's part of the tick with ``control.impedance``'s NumPy laws (allocating,
    ~10× slower; no reflex or stop checks): (τ, TCP position, TCP quaternion wxyz, J) for
    the next tick's ``jac_prev``."""
    jac = jacobian_of(jac_cm)
    jbinv = jbinv_of(mass_cm, jac)
    pos, quat = pose_of(o_t_ee)
    djdq = ((jac - jac_prev) / dt) @ dq if dt > 0 else np.zeros(6)
    err12 = np.concatenate([rotations.pose_error(pos, quat, sp_pos[k], sp_quat[k]),
                            jac @ dq - sp_vel[k]])
    tau_post = kn * (q_post - q) - dn * dq
    bias = np.asarray(coriolis, dtype=float)
    if shaped:
        tau = shaped_law(jac, jbinv, bias, djdq, err12, sp_acc[k], gains, tau_post)
    else:
        tau = franka_law(jac, jbinv, bias, err12, gains, tau_post)
    return np.asarray(tau, dtype=float), pos, quat, jac

