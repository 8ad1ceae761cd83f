"""Inverse kinematics of the TCP by damped least squares on a MuJoCo model of the arm.

Used to check that a layout is within reach and to place the arm at a pose; the
controller itself never needs IK (it is a Cartesian impedance law).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from assemblylearn.robot.panda import N_JOINTS, Q_READY_RAD
from assemblylearn.seam import rotations

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class IKResult:
    q_rad: FloatArray
    position_error_m: float
    rotation_error_rad: float
    converged: bool
    within_limits: bool


def solve_tcp_ik(model: mujoco.MjModel, pos: FloatArray, quat_wxyz: FloatArray, *,
                 q_start: FloatArray | None = None, site: str = "tcp",
                 iterations: int = 200, damping: float = 1e-3,
                 tolerance_m: float = 1e-5) -> IKResult:
    """Joint angles that put ``site`` at (pos, quat) from ``q_start`` (default: ready pose).

    Joint limits are enforced by clipping after each step, with a weak pull toward the
    ready pose in the null space so the solution stays in the arm's usual posture.
    """
    data = mujoco.MjData(model)
    q_min, q_max = np.asarray(model.jnt_range[:N_JOINTS]).T.copy()  # the arm's own (Panda, FR3)
    q = np.array(Q_READY_RAD if q_start is None else q_start, dtype=float)
    sid = model.site(site).id
    jac = np.zeros((6, model.nv))
    err = np.zeros(6)
    target_q = np.asarray(quat_wxyz, dtype=float)
    for _ in range(iterations):
        data.qpos[:N_JOINTS] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        quat = rotations.matrix_to_quat_wxyz(data.site_xmat[sid].reshape(3, 3))
        err[:3] = np.asarray(pos) - data.site_xpos[sid]
        err[3:] = -rotations.rotvec_error(quat, target_q)
        if np.linalg.norm(err[:3]) < tolerance_m and np.linalg.norm(err[3:]) < 1e-4:
            break
        mujoco.mj_jacSite(model, data, jac[:3], jac[3:], sid)
        j = jac[:, :N_JOINTS]
        jjt = j @ j.T + damping * np.eye(6)
        dq = j.T @ np.linalg.solve(jjt, err)
        null = np.eye(N_JOINTS) - np.linalg.pinv(j) @ j
        dq += null @ (0.1 * (Q_READY_RAD - q))
        q = np.clip(q + dq, q_min, q_max)
    data.qpos[:N_JOINTS] = q
    mujoco.mj_kinematics(model, data)
    quat = rotations.matrix_to_quat_wxyz(data.site_xmat[sid].reshape(3, 3))
    pe = float(np.linalg.norm(np.asarray(pos) - data.site_xpos[sid]))
    re = float(np.linalg.norm(rotations.rotvec_error(quat, target_q)))
    margin = 1e-3
    within = bool(np.all(q > q_min + margin) and np.all(q < q_max - margin))
    return IKResult(q, pe, re, pe < 1e-4 and re < 1e-3, within)
