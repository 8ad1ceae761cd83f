"""Forward kinematics from the DH table alone, independent of MuJoCo (a reference)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from assemblylearn.robot.panda import DH_MODIFIED, FLANGE_D_M, N_JOINTS


def _mdh(a: float, d: float, alpha: float, theta: float) -> NDArray[np.float64]:
    """Modified DH transform RotX(alpha) TransX(a) RotZ(theta) TransZ(d), shape (4, 4)."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    ct, st = np.cos(theta), np.sin(theta)
    return np.array([
        [ct, -st, 0.0, a],
        [st * ca, ct * ca, -sa, -d * sa],
        [st * sa, ct * sa, ca, d * ca],
        [0.0, 0.0, 0.0, 1.0],
    ])


def flange_transform(q_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    """Base → flange homogeneous transform for joint angles ``q_rad``, shape (7,) → (4, 4)."""
    q = np.asarray(q_rad, dtype=float)
    if q.shape != (N_JOINTS,):
        raise ValueError(f"q_rad must have shape (7,), got {q.shape}")
    t = np.eye(4)
    for (a, d, alpha), qi in zip(DH_MODIFIED, q, strict=False):
        t = t @ _mdh(a, d, alpha, qi)
    return t @ _mdh(0.0, FLANGE_D_M, 0.0, 0.0)
