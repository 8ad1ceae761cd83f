"""Sensorless Cartesian impedance laws as pure functions of the robot's state (no MuJoCo).

Closed loop (paper eq. 1): ``M Δẍ + D Δẋ + K Δx = −H(q) h_ext`` with ``Δx = x − x_d``.
Both laws take the model quantities a robot controller has (Jacobian ``J``, the
product ``J B⁻¹``, Coriolis + gravity ``bias``, ``J̇ q̇``) as arrays, so the same code
runs on the simulator and, later, on a real arm's model library.

Shapes: ``J``, ``JBinv``: (6, 7); ``bias``, ``q``, ``dq``, ``tau``: (7,);
Cartesian 6-vectors (``err``, ``derr``, ``acc_d``, ``dJdq``, gains): (6,) ordered
(x, y, z, rotation about x, y, z) [m, rad]. ``err`` is ``x − x_d`` with the orientation
part a world-frame rotation vector.

The laws are written here: no maintained package provides impedance control laws
over plain arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dposv as _dposv

from assemblylearn.scenario.control import ImpedanceConfig

FloatArray = NDArray[np.float64]


def damping_rule(mass: FloatArray, stiffness: FloatArray, ratio: float | FloatArray = 1.0
                 ) -> FloatArray:
    """``D = 2 ε_D √(M K)`` elementwise (diagonal matrices as 6-vectors); ε_D = 1 is critical."""
    return 2.0 * np.asarray(ratio) * np.sqrt(np.asarray(mass) * np.asarray(stiffness))


def damping_matrix(mass: FloatArray, stiffness: FloatArray, ratio: float = 1.0) -> FloatArray:
    """The damping rule for a full desired inertia M, shape (6, 6), and diagonal K, shape (6,).

    ``D = 2 ε_D M^½ (M^-½ K M^-½)^½ M^½`` damps every mode of ``M ẍ + D ẋ + K x = 0``
    with ratio ε_D (ε_D = 1: each mode critically damped). For a diagonal M it is the
    elementwise rule ``2 ε_D √(M K)``. Computed once per subtask, not per step.
    """
    m = np.asarray(mass, dtype=float)
    k = np.asarray(stiffness, dtype=float)
    if m.ndim == 1:
        return np.diag(damping_rule(m, k, ratio))
    w, v = np.linalg.eigh(0.5 * (m + m.T))
    if np.any(w <= 0):
        raise ValueError("desired inertia must be positive definite")
    m_half = (v * np.sqrt(w)) @ v.T
    m_ihalf = (v / np.sqrt(w)) @ v.T
    inner = m_ihalf @ np.diag(k) @ m_ihalf
    wi, vi = np.linalg.eigh(0.5 * (inner + inner.T))
    inner_half = (vi * np.sqrt(np.clip(wi, 0.0, None))) @ vi.T
    result: FloatArray = 2.0 * ratio * m_half @ inner_half @ m_half
    return result


def cartesian_inertia(jac: FloatArray, jac_binv: FloatArray) -> FloatArray:
    """The arm's Cartesian inertia ``Λ = (J B⁻¹ Jᵀ)⁻¹``, shape (6, 6)."""
    inv: FloatArray = np.asarray(np.linalg.inv(jac_binv @ jac.T), dtype=np.float64)
    result: FloatArray = 0.5 * (inv + inv.T)
    return result


def force_estimate(stiffness: FloatArray, err: FloatArray) -> FloatArray:
    """Sensorless external wrench estimate (paper eq. 7): ``f̂ = K (x_d − x) = −K err``."""
    return -np.asarray(stiffness) * np.asarray(err)


def gain_matrix(stiffness: FloatArray, damping: FloatArray,
                mass: FloatArray | None = None) -> FloatArray:
    """``[M⁻¹K  M⁻¹D]``, shape (6, 12): maps ``[Δx; Δẋ]`` to the feedback acceleration.

    stiffness: K, shape (6,); damping: D, shape (6, 6); mass: M, shape (6, 6).
    Without ``mass`` it is ``[K D]``, the wrench gain of ``franka_law``.
    """
    k = np.diag(np.asarray(stiffness, dtype=float))
    dmp = np.asarray(damping, dtype=float)
    if dmp.ndim == 1:
        dmp = np.diag(dmp)
    if mass is not None:
        m = np.asarray(mass, dtype=float)
        if m.ndim == 1:
            m = np.diag(m)
        k = np.linalg.solve(m, k)
        dmp = np.linalg.solve(m, dmp)
    return np.hstack([k, dmp])


def impedance_setup(control: ImpedanceConfig, *, stiffness: FloatArray,
                    damping: FloatArray | None, law: str, jac: FloatArray, jac_binv: FloatArray
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A subtask's impedance, set up once at its start, the same on the simulator and the
    arm: (M, D, gains). M is the arm's Cartesian inertia Λ(q₀) (``desired_inertia =
    "arm"``; where Λ is not positive definite, at a singular pose, the configured diagonal)
    or the configured diagonal; D follows the damping rule unless ``damping`` (6,) is given;
    the gains are ``gain_matrix``'s for ``law`` (``shaped``: M⁻¹K, M⁻¹D; ``franka``: K, D)."""
    mass = np.diag(control.mass())
    if control.desired_inertia == "arm":
        lam = cartesian_inertia(jac, jac_binv)
        if np.all(np.isfinite(lam)) and np.all(np.linalg.eigvalsh(lam) > 0):
            mass = lam
    damp = (damping_matrix(mass, stiffness, control.damping_ratio) if damping is None
            else np.diag(damping))
    gains = gain_matrix(stiffness, damp, mass) if law == "shaped" else gain_matrix(stiffness, damp)
    return mass, damp, gains


def shaped_law(jac: FloatArray, jac_binv: FloatArray, bias: FloatArray, djdq: FloatArray,
               err12: FloatArray, acc_d: FloatArray, gains: FloatArray,
               tau_posture: FloatArray) -> FloatArray:
    """The paper's law: inverse-dynamics impedance with desired inertia, no force measured.

    ``τ = B J^# (M⁻¹(−K Δx − D Δẋ) + ẍ_d − J̇ q̇) + C q̇ + g + N τ₀`` with the dynamically
    consistent pseudo-inverse ``J^# = B⁻¹ Jᵀ Λ``, so ``B J^# = Jᵀ Λ``, and the null-space
    projector ``N = I − Jᵀ Λ J B⁻¹``. Both Λ products share one Cholesky solve:
    ``τ = Jᵀ Λ (a − J B⁻¹ τ₀) + τ₀ + bias``.

    err12: ``[Δx; Δẋ]``, shape (12,); gains: ``gain_matrix(K, D, 1/M)``, shape (6, 12).
    Positional arguments and few array operations: this runs at 1 kHz.
    """
    v = acc_d - djdq - gains @ err12 - jac_binv @ tau_posture
    w = _spd_solve(jac_binv @ jac.T, v)
    result: FloatArray = jac.T @ w + tau_posture + bias
    return result


def franka_law(jac: FloatArray, jac_binv: FloatArray, bias: FloatArray, err12: FloatArray,
               gains: FloatArray, tau_posture: FloatArray) -> FloatArray:
    """libfranka's example law: ``τ = Jᵀ(−K Δx − D Δẋ) + C q̇ + g + N τ₀``.

    The arm keeps its own Cartesian inertia Λ(q) (no inertia shaping, no feed-forward);
    the null-space projector is the dynamically consistent one, as in ``shaped_law``.
    gains: ``gain_matrix(K, D)``, shape (6, 12).
    """
    w = _spd_solve(jac_binv @ jac.T, jac_binv @ tau_posture)
    result: FloatArray = jac.T @ (-(gains @ err12) - w) + tau_posture + bias
    return result


def _spd_solve(a: FloatArray, b: FloatArray) -> FloatArray:
    """Solve ``a x = b`` for symmetric positive definite ``a`` (LAPACK dposv, low overhead)."""
    _, x, info = _dposv(a, b)
    if info != 0:  # singular: the arm is at a kinematic singularity
        fallback: FloatArray = np.asarray(np.linalg.lstsq(a, b, rcond=None)[0], dtype=np.float64)
        return fallback
    result: FloatArray = x
    return result


