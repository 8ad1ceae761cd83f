"""The 1 kHz control step, compiled: the same laws as ``impedance.py`` in one call.

A per-step Python implementation of the laws costs ~25 µs in NumPy call overhead on
6 × 7 arrays, more than a MuJoCo physics step. This kernel does the whole
model-to-torque step (pose error, [ẋ; J̇q̇], posture torque, the law with its 6 × 6
Cholesky solve, logging) in one Numba-compiled call. It is a twin of the reference
functions in ``impedance.py``; tests hold the two to 1e-10 agreement.

Arguments (shapes): i: the step index; jj: [J; J̇], (12, 7); jbinv: J B⁻¹, (6, 7);
bias: C q̇ + g, (7,); q, dq: (7,); xpos: TCP position, (3,); xmat: TCP rotation,
row-major (9,); sp_pos (n, 3), sp_qinv (n, 4: conjugate setpoint quaternions, wxyz),
sp_vel (n, 6), sp_acc (n, 6): the setpoint; gains: (6, 12); q_post: (7,);
tau: (7,) output, the commanded torques (may be d.ctrl itself); log_x: (n, 7)
measured TCP position and quaternion; qpos_all: the full physics qpos; log_tau,
log_qpos, log_dq: (n, ·) logs written at row i.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# what a 1 kHz loop reports after a step: nothing, a reflex (the estimated force, a saturated
# joint torque, a joint too fast, a non-finite state, a physics jump) or the plan's stop
OK, FORCE, SATURATION, SPEED, NONFINITE, JUMP, STOP = 0, 1, 2, 3, 4, 5, 6


@njit(cache=True, fastmath=False, nogil=True)
def _mat2quat(m: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    tr = m[0] + m[4] + m[8]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        out[0] = 0.25 * s
        out[1] = (m[7] - m[5]) / s
        out[2] = (m[2] - m[6]) / s
        out[3] = (m[3] - m[1]) / s
    elif m[0] > m[4] and m[0] > m[8]:
        s = 2.0 * math.sqrt(1.0 + m[0] - m[4] - m[8])
        out[0] = (m[7] - m[5]) / s
        out[1] = 0.25 * s
        out[2] = (m[1] + m[3]) / s
        out[3] = (m[2] + m[6]) / s
    elif m[4] > m[8]:
        s = 2.0 * math.sqrt(1.0 + m[4] - m[0] - m[8])
        out[0] = (m[2] - m[6]) / s
        out[1] = (m[1] + m[3]) / s
        out[2] = 0.25 * s
        out[3] = (m[5] + m[7]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[8] - m[0] - m[4])
        out[0] = (m[3] - m[1]) / s
        out[1] = (m[2] + m[6]) / s
        out[2] = (m[5] + m[7]) / s
        out[3] = 0.25 * s
    if out[0] < 0.0:
        for k in range(4):
            out[k] = -out[k]


@njit(cache=True, nogil=True)
def rotvec_of_product(a: np.ndarray, b: np.ndarray, out: np.ndarray
                      ) -> None:  # pragma: no cover - compiled
    """``out`` = rotation vector of a ⊗ b (quaternions ``wxyz``; with b = q_d⁻¹ this is
    the world-frame orientation error of a against q_d), shape (3,)."""
    w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    sn = math.sqrt(x * x + y * y + z * z)
    k = 2.0 * math.atan2(sn, w) / sn if sn > 1e-12 else 2.0
    out[0] = k * x
    out[1] = k * y
    out[2] = k * z


@njit(cache=True, nogil=True)
def force_exceeds(k: int, j: int, stiff: np.ndarray, sp_pos: np.ndarray, log_x: np.ndarray,
                  limit: float) -> bool:  # pragma: no cover - compiled
    """The force reflex: ‖K (x_d − x)‖ over the translations above ``limit``, with x_d
    setpoint sample ``k`` and x log row ``j``."""
    f2 = 0.0
    for r in range(3):
        f = stiff[r] * (sp_pos[k, r] - log_x[j, r])
        f2 += f * f
    return f2 > limit * limit


@njit(cache=True, nogil=True)
def stop_condition(k: int, j: int, stiff: np.ndarray, sp_pos: np.ndarray, log_x: np.ndarray,
                   stop: np.ndarray) -> bool:  # pragma: no cover - compiled
    """The plan's stop condition (``SubtaskPlan.stop``, as an array [press_n, below_z_m,
    from_sample]) at setpoint sample ``k``, log row ``j``: from sample ``from_sample`` on,
    the robot presses down with at least ``press_n`` (−f̂_z = K_z (x_z − x_z^d)), or its TCP
    is below ``below_z_m``."""
    if k < stop[2]:
        return False
    if stiff[2] * (log_x[j, 2] - sp_pos[k, 2]) >= stop[0]:
        return True
    return log_x[j, 2] < stop[1]


@njit(cache=True, nogil=True)
def cholesky_in_place(a: np.ndarray, n: int) -> None:  # pragma: no cover - compiled
    """The lower Cholesky factor L of the symmetric positive definite ``a[:n, :n]`` (its
    lower triangle read), written over that lower triangle (a non-positive pivot is
    clamped to 1e-300 rather than failing inside a 1 kHz loop)."""
    for r in range(n):
        for c in range(r + 1):
            s = a[r, c]
            for j in range(c):
                s -= a[r, j] * a[c, j]
            if r == c:
                a[r, r] = math.sqrt(s if s > 1e-300 else 1e-300)
            else:
                a[r, c] = s / a[c, c]


@njit(cache=True, nogil=True)
def control_step(i: int, shaped: bool, jj: np.ndarray, jbinv: np.ndarray, bias: np.ndarray,
                 q: np.ndarray, dq: np.ndarray, xpos: np.ndarray, xmat: np.ndarray,
                 sp_pos: np.ndarray, sp_qinv: np.ndarray, sp_vel: np.ndarray,
                 sp_acc: np.ndarray, gains: np.ndarray, q_post: np.ndarray, kn: float,
                 dn: float, tau: np.ndarray, log_x: np.ndarray, qpos_all: np.ndarray,
                 log_tau: np.ndarray, log_qpos: np.ndarray, log_dq: np.ndarray
                 ) -> None:  # pragma: no cover - compiled
    control_step_at(i, i, shaped, jj, jbinv, bias, q, dq, xpos, xmat, sp_pos, sp_qinv,
                    sp_vel, sp_acc, gains, q_post, kn, dn, tau, log_x, qpos_all, log_tau,
                    log_qpos, log_dq)


@njit(cache=True, nogil=True)
def control_step_at(i: int, j_log: int, shaped: bool, jj: np.ndarray, jbinv: np.ndarray,
                    bias: np.ndarray, q: np.ndarray, dq: np.ndarray, xpos: np.ndarray,
                    xmat: np.ndarray, sp_pos: np.ndarray, sp_qinv: np.ndarray,
                    sp_vel: np.ndarray, sp_acc: np.ndarray, gains: np.ndarray,
                    q_post: np.ndarray, kn: float, dn: float, tau: np.ndarray,
                    log_x: np.ndarray, qpos_all: np.ndarray, log_tau: np.ndarray,
                    log_qpos: np.ndarray, log_dq: np.ndarray
                    ) -> None:  # pragma: no cover - compiled
    """``control_step`` against setpoint sample ``i``, logged at row ``j_log`` (a real
    arm's ticks can arrive late, so its log row and its setpoint sample part ways)."""
    quat = np.empty(4)
    _mat2quat(xmat, quat)
    e = np.empty(12)
    e[0] = xpos[0] - sp_pos[i, 0]
    e[1] = xpos[1] - sp_pos[i, 1]
    e[2] = xpos[2] - sp_pos[i, 2]
    rotvec_of_product(quat, sp_qinv[i], e[3:6])  # orientation error, world frame
    xd = np.zeros(12)  # [ẋ; J̇q̇]
    for r in range(12):
        acc = 0.0
        for c in range(7):
            acc += jj[r, c] * dq[c]
        xd[r] = acc
    for r in range(6):
        e[6 + r] = xd[r] - sp_vel[i, r]
    tp = np.empty(7)
    for c in range(7):
        tp[c] = kn * (q_post[c] - q[c]) - dn * dq[c]
    # right-hand side: shaped: a − J B⁻¹ τ₀ with a = ẍ_d − J̇q̇ − G e; franka: J B⁻¹ τ₀
    v = np.empty(6)
    fb = np.empty(6)
    for r in range(6):
        g = 0.0
        for c in range(12):
            g += gains[r, c] * e[c]
        fb[r] = g
        xt = 0.0
        for c in range(7):
            xt += jbinv[r, c] * tp[c]
        if shaped:
            v[r] = sp_acc[i, r] - xd[6 + r] - g - xt
        else:
            v[r] = xt
    # Λ⁻¹ = J B⁻¹ Jᵀ and its Cholesky factor, in place
    a = np.empty((6, 6))
    for r in range(6):
        for c in range(r + 1):
            s = 0.0
            for j in range(7):
                s += jbinv[r, j] * jj[c, j]
            a[r, c] = s
    cholesky_in_place(a, 6)
    sol = np.empty(6)
    for r in range(6):
        s = v[r]
        for j in range(r):
            s -= a[r, j] * sol[j]
        sol[r] = s / a[r, r]
    for r in range(5, -1, -1):
        s = sol[r]
        for j in range(r + 1, 6):
            s -= a[j, r] * sol[j]
        sol[r] = s / a[r, r]
    if not shaped:  # τ = Jᵀ(−G e − Λ J B⁻¹ τ₀) + ...
        for r in range(6):
            sol[r] = -fb[r] - sol[r]
    for c in range(7):
        s = 0.0
        for r in range(6):
            s += jj[r, c] * sol[r]
        tau[c] = s + tp[c] + bias[c]
    j = j_log
    for c in range(7):
        log_tau[j, c] = tau[c]
        log_dq[j, c] = dq[c]
    for c in range(qpos_all.shape[0]):
        log_qpos[j, c] = qpos_all[c]
    log_x[j, 0] = xpos[0]
    log_x[j, 1] = xpos[1]
    log_x[j, 2] = xpos[2]
    log_x[j, 3] = quat[0]
    log_x[j, 4] = quat[1]
    log_x[j, 5] = quat[2]
    log_x[j, 6] = quat[3]
