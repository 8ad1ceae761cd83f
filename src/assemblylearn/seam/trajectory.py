"""Setpoint trajectories x_d(t) sampled at the control rate, with their derivatives."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from assemblylearn.seam import rotations

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class SetpointTrajectory:
    """A Cartesian setpoint sampled every ``dt_s``.

    pos: shape (n, 3) [m]; quat: shape (n, 4) ``wxyz``; vel: shape (n, 6) linear [m/s]
    and angular (world frame) [rad/s]; acc: shape (n, 6) [m/s², rad/s²].
    """

    dt_s: float
    pos: FloatArray
    quat: FloatArray
    vel: FloatArray
    acc: FloatArray

    def __post_init__(self) -> None:
        n = self.pos.shape[0]
        if n < 2:
            raise ValueError(f"a setpoint trajectory needs >= 2 samples, got {n}")
        for name, arr, width in (("pos", self.pos, 3), ("quat", self.quat, 4),
                                 ("vel", self.vel, 6), ("acc", self.acc, 6)):
            if arr.shape != (n, width):
                raise ValueError(f"setpoint {name} must have shape ({n}, {width}), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"setpoint {name} contains NaN or inf")
        if not self.dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {self.dt_s}")

    @property
    def n_samples(self) -> int:
        return int(self.pos.shape[0])

    @property
    def duration_s(self) -> float:
        return (self.n_samples - 1) * self.dt_s

    @classmethod
    def from_samples(cls, pos: FloatArray, quat: FloatArray, dt_s: float) -> SetpointTrajectory:
        """Derivatives by central differences (the samples must be smooth, e.g. splines)."""
        pos = np.asarray(pos, dtype=float)
        quat = np.asarray(quat, dtype=float)
        quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        # keep the quaternion sign continuous so differences are small
        flips = np.cumprod(np.where(np.sum(quat[1:] * quat[:-1], axis=1) < 0, -1.0, 1.0))
        quat[1:] *= flips[:, None]
        lin_v = np.gradient(pos, dt_s, axis=0)
        dtheta = rotations.rotvec_error(quat[1:], quat[:-1])  # world-frame increments
        omega_mid = dtheta / dt_s
        omega = np.empty((pos.shape[0], 3))
        omega[0] = omega_mid[0]
        omega[-1] = omega_mid[-1]
        omega[1:-1] = 0.5 * (omega_mid[1:] + omega_mid[:-1])
        vel = np.concatenate([lin_v, omega], axis=1)
        acc = np.gradient(vel, dt_s, axis=0)
        # the first and last samples of a trajectory at rest stay at rest
        return cls(dt_s=dt_s, pos=pos, quat=quat, vel=vel, acc=acc)

    def then(self, other: SetpointTrajectory) -> SetpointTrajectory:
        """This trajectory followed by ``other`` (the shared boundary sample kept once)."""
        if abs(other.dt_s - self.dt_s) > 1e-12:
            raise ValueError("cannot join trajectories of different dt_s")
        return SetpointTrajectory(
            dt_s=self.dt_s,
            pos=np.concatenate([self.pos, other.pos[1:]]),
            quat=np.concatenate([self.quat, other.quat[1:]]),
            vel=np.concatenate([self.vel, other.vel[1:]]),
            acc=np.concatenate([self.acc, other.acc[1:]]),
        )


def min_jerk_profile(n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Minimum-jerk time scaling s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on n samples: (s, ds/dτ, d²s/dτ²)."""
    tau = np.linspace(0.0, 1.0, n)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = 30 * tau**2 - 60 * tau**3 + 30 * tau**4
    dds = 60 * tau - 180 * tau**2 + 120 * tau**3
    return s, ds, dds


def slerp(q0: FloatArray, q1: FloatArray, s: FloatArray) -> FloatArray:
    """Spherical interpolation of quaternions ``wxyz`` at fractions s, shape (n,) → (n, 4)."""
    q0 = np.asarray(q0, dtype=float) / np.linalg.norm(q0)
    q1 = np.asarray(q1, dtype=float) / np.linalg.norm(q1)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    rv = rotations.rotvec_error(q1, q0)  # world-frame rotation from q0 to q1
    return rotations.quat_multiply(rotations.quat_from_rotvec(np.outer(s, rv)), q0)


def move_duration_s(distance_m: float, speed_m_s: float, *, at_least_s: float = 0.2) -> float:
    """How long a minimum-jerk move over ``distance_m`` takes whose peak speed is
    ``speed_m_s`` (a minimum-jerk move peaks at 1.875 times its mean speed), and at least
    ``at_least_s`` [s]: the one move-time rule of every guarded or slow move."""
    return max(at_least_s, 1.875 * float(distance_m) / float(speed_m_s))


def min_jerk(*, pos0: FloatArray, quat0: FloatArray, pos1: FloatArray, quat1: FloatArray,
             duration_s: float, dt_s: float, hold_s: float = 0.0) -> SetpointTrajectory:
    """A minimum-jerk move from (pos0, quat0) to (pos1, quat1), then a hold, analytically
    differentiated (orientation: slerp along the world-frame rotation vector)."""
    if duration_s <= 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    n = round(duration_s / dt_s) + 1
    s, ds, dds = min_jerk_profile(n)
    p0, p1 = np.asarray(pos0, dtype=float), np.asarray(pos1, dtype=float)
    q0 = np.asarray(quat0, dtype=float)
    q1 = np.asarray(quat1, dtype=float)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    rv = rotations.rotvec_error(q1 / np.linalg.norm(q1), q0 / np.linalg.norm(q0))
    pos = p0 + np.outer(s, p1 - p0)
    quat = slerp(q0, q1, s)
    delta = np.concatenate([p1 - p0, rv])
    vel = np.outer(ds / duration_s, delta)
    acc = np.outer(dds / duration_s**2, delta)
    traj = SetpointTrajectory(dt_s=dt_s, pos=pos, quat=quat, vel=vel, acc=acc)
    if hold_s > 0:
        traj = traj.then(hold(pos=p1, quat=quat[-1], duration_s=hold_s, dt_s=dt_s))
    return traj


def hold(*, pos: FloatArray, quat: FloatArray, duration_s: float, dt_s: float
         ) -> SetpointTrajectory:
    """A constant setpoint for ``duration_s``."""
    n = max(2, round(duration_s / dt_s) + 1)
    return SetpointTrajectory(dt_s=dt_s, pos=np.tile(pos, (n, 1)), quat=np.tile(quat, (n, 1)),
                              vel=np.zeros((n, 6)), acc=np.zeros((n, 6)))


def with_psi_wiggle(traj: SetpointTrajectory, *, amplitude_rad: float, omega_rad_s: float
                    ) -> SetpointTrajectory:
    """Superimpose ψ(t) = ψ(t) + α sin(ω t) (a turn about the world z axis) on ``traj``."""
    t = np.arange(traj.n_samples) * traj.dt_s
    ang = amplitude_rad * np.sin(omega_rad_s * t)
    dang = amplitude_rad * omega_rad_s * np.cos(omega_rad_s * t)
    ddang = -amplitude_rad * omega_rad_s**2 * np.sin(omega_rad_s * t)
    rz = np.zeros((t.size, 3))
    rz[:, 2] = ang
    quat = rotations.quat_multiply(rotations.quat_from_rotvec(rz), traj.quat)
    vel = traj.vel.copy()
    acc = traj.acc.copy()
    # rotating the whole setpoint about world z also turns its angular velocity
    c, s = np.cos(ang), np.sin(ang)
    wx, wy = traj.vel[:, 3].copy(), traj.vel[:, 4].copy()
    vel[:, 3] = c * wx - s * wy
    vel[:, 4] = s * wx + c * wy
    vel[:, 5] += dang
    acc[:, 5] += ddang
    return SetpointTrajectory(dt_s=traj.dt_s, pos=traj.pos.copy(), quat=quat, vel=vel, acc=acc)
