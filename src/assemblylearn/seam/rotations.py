"""Pose and rotation conventions: the one module that converts between them.

Conventions used everywhere in the package:

* Quaternions are scalar-first ``wxyz`` (MuJoCo's order), unit norm, and
  canonicalised to ``w >= 0`` where a single value is returned.
* Euler angles ``(phi, theta, psi)`` [rad] are *extrinsic* rotations about the
  fixed world axes x, then y, then z: ``R = Rz(psi) @ Ry(theta) @ Rx(phi)``
  (roll, pitch, yaw as in ROS's RPY). ``psi`` is thus the rotation about the world
  z axis, the one the assembly's wiggle and the optimization's psi act on. With the
  tool pointing down (TCP z axis = -world z), ``phi`` is near +-pi; time series of
  Euler angles are unwrapped (``numpy.unwrap``) so they stay continuous.
* A 6-vector pose is ``(x, y, z, phi, theta, psi)`` [m, rad].
* Rotation errors between two orientations are rotation vectors [rad] in the
  world frame (``rotvec_error``), never Euler differences.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def rot_x(angle_rad: float) -> FloatArray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> FloatArray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> FloatArray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_to_matrix(phi: float, theta: float, psi: float) -> FloatArray:
    """Extrinsic x-y-z Euler angles [rad] → rotation matrix, shape (3, 3)."""
    return rot_z(psi) @ rot_y(theta) @ rot_x(phi)


def matrix_to_euler(rot: FloatArray) -> FloatArray:
    """Rotation matrix(es), shape (..., 3, 3) → extrinsic x-y-z Euler angles, shape (..., 3).

    ``theta`` is in [-pi/2, pi/2]; at the singularity ``|theta| = pi/2`` phi is set to 0.
    """
    rot = np.asarray(rot, dtype=float)
    theta = -np.arcsin(np.clip(rot[..., 2, 0], -1.0, 1.0))
    phi = np.arctan2(rot[..., 2, 1], rot[..., 2, 2])
    psi = np.arctan2(rot[..., 1, 0], rot[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)


def quat_wxyz_to_matrix(quat_wxyz: FloatArray) -> FloatArray:
    """Unit quaternion(s) ``wxyz``, shape (..., 4) → rotation matrix(es), shape (..., 3, 3)."""
    q = np.asarray(quat_wxyz, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty((*q.shape[:-1], 3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat_wxyz(rot: FloatArray) -> FloatArray:
    """Rotation matrix(es), shape (..., 3, 3) → unit quaternion(s) ``wxyz`` with w >= 0."""
    m = np.asarray(rot, dtype=float)
    flat = m.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, r in enumerate(flat):
        tr = r[0, 0] + r[1, 1] + r[2, 2]
        if tr > 0:
            s = 2.0 * np.sqrt(tr + 1.0)
            q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
            q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
        elif r[1, 1] > r[2, 2]:
            s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
            q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
            q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
        qa = np.asarray(q)
        qa /= np.linalg.norm(qa)
        out[i] = qa if qa[0] >= 0 else -qa
    return out.reshape((*m.shape[:-2], 4))


def euler_to_quat_wxyz(phi: float, theta: float, psi: float) -> FloatArray:
    """Extrinsic x-y-z Euler angles [rad] → unit quaternion ``wxyz``, shape (4,)."""
    return matrix_to_quat_wxyz(euler_to_matrix(phi, theta, psi))


def quat_wxyz_to_euler(quat_wxyz: FloatArray, *, unwrap: bool = False) -> FloatArray:
    """Quaternion(s) ``wxyz``, shape (..., 4) → Euler angles, shape (..., 3).

    With ``unwrap`` (for a time series, shape (n, 4)) each angle is unwrapped along time.
    """
    eul = matrix_to_euler(quat_wxyz_to_matrix(quat_wxyz))
    if unwrap:
        eul = np.unwrap(eul, axis=0)
    return eul


def quat_multiply(a_wxyz: FloatArray, b_wxyz: FloatArray) -> FloatArray:
    """Hamilton product a ⊗ b of quaternions ``wxyz``, shapes (..., 4)."""
    a = np.asarray(a_wxyz, dtype=float)
    b = np.asarray(b_wxyz, dtype=float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conjugate(q_wxyz: FloatArray) -> FloatArray:
    q = np.array(q_wxyz, dtype=float)
    q[..., 1:] *= -1.0
    return q


def quat_from_rotvec(rotvec: FloatArray) -> FloatArray:
    """Rotation vector(s) [rad], shape (..., 3) → quaternion(s) ``wxyz``, shape (..., 4)."""
    v = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), v * k], axis=-1)


def rotvec_error(q_wxyz: FloatArray, q_ref_wxyz: FloatArray) -> FloatArray:
    """World-frame rotation vector that takes ``q_ref`` to ``q``: log(q ⊗ q_ref⁻¹), shape (..., 3).

    This is the orientation part of ``Δx = x − x_d`` in the impedance laws.
    """
    dq = quat_multiply(q_wxyz, quat_conjugate(q_ref_wxyz))
    dq = np.where(dq[..., :1] < 0, -dq, dq)
    vec = dq[..., 1:]
    s = np.linalg.norm(vec, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, dq[..., :1])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return vec * k


def pose_error(pos: FloatArray, quat: FloatArray, pos_d: FloatArray, quat_d: FloatArray
               ) -> FloatArray:
    """``Δx = x − x_d`` with a world-frame rotation vector for orientation, shape (..., 6)."""
    return np.concatenate([pos - pos_d, rotvec_error(quat, quat_d)], axis=-1)


def pose6_from_pos_quat(pos: FloatArray, quat_wxyz: FloatArray, *, unwrap: bool = True) -> FloatArray:
    """Positions, shape (n, 3) [m] and quaternions ``wxyz``, shape (n, 4) → poses, shape (n, 6).

    With ``unwrap`` the angles are unwrapped along time and each series is shifted by a
    whole turn so that its first sample lies in (−π/2, 3π/2]: a tool pointing down then
    always has φ near +π, whichever side of ±π its first sample fell on, so
    demonstrations of the same motion compare sample by sample.
    """
    eul = quat_wxyz_to_euler(np.atleast_2d(quat_wxyz), unwrap=unwrap)
    if unwrap:
        first = eul[0]
        shift = 2 * np.pi * np.floor((np.pi / 2 - first) / (2 * np.pi) + 1.0)
        shift = np.where(first + shift > 1.5 * np.pi, shift - 2 * np.pi, shift)
        eul = eul + shift
    return np.concatenate([np.atleast_2d(pos), eul], axis=-1)
