"""Kinesthetic teaching on a real arm, as in the paper: the arm compensates its own
gravity and holds no Cartesian stiffness, a person guides it by hand, and the measured TCP
pose is recorded at the control rate into a ``Demonstration``.

The torque command is a light joint damping (``damping_nms_per_rad``, so that a released
arm comes to rest instead of drifting) plus libfranka's Coriolis vector; libfranka adds the
gravity compensation. The samples (time from libfranka's tick durations, ``O_T_EE``) are
resampled onto an exact 1 kHz grid like any imported recording.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from assemblylearn.demos.importers import resample
from assemblylearn.demos.record import Demonstration
from assemblylearn.franka.backend import FrankaBackend, RobotConnectionError, gc_paused
from assemblylearn.seam.rotations import matrix_to_quat_wxyz

RATE_HZ = 1000.0


def record_demonstration(robot: FrankaBackend, *, subject: str, subtask: str, seconds: float,
                         damping_nms_per_rad: float = 1.0,
                         progress: Callable[[float], None] | None = None) -> Demonstration:
    """``seconds`` of hand guiding on ``robot`` as a Demonstration of ``subtask``.

    progress: called with the elapsed time [s] about ten times a second.
    """
    if not (0.1 <= seconds <= 600):
        raise ValueError(f"seconds must lie in 0.1-600, got {seconds!r}")
    pf: Any = robot._pf
    n_max = int(seconds * RATE_HZ * 1.5) + 10  # ticks may arrive late: room to spare
    stamps = np.zeros(n_max)
    poses = np.zeros((n_max, 16))
    t, k = 0.0, 0
    with gc_paused():
        ctrl = robot.robot.start_torque_control()
        try:
            while True:
                state, dt = ctrl.readOnce()
                t += dt.to_sec()
                if k < n_max:
                    stamps[k] = t
                    poses[k] = state.O_T_EE
                    k += 1
                tau = (-damping_nms_per_rad * np.asarray(state.dq, dtype=float)
                       + np.asarray(robot.model.coriolis(state), dtype=float))
                cmd = pf.Torques(tau.tolist())
                done = t >= seconds
                cmd.motion_finished = done
                ctrl.writeOnce(cmd)
                if progress is not None and k % 100 == 0:
                    progress(t)
                if done:
                    break
        except pf.ControlException as exc:
            robot.recover()
            raise RobotConnectionError(f"robot at {robot.ip}: teaching stopped by a reflex: {exc}") from exc
    stamps, poses = stamps[:k], poses[:k]
    keep = np.concatenate([[True], np.diff(stamps) > 0])  # a tick libfranka repeated
    m = poses[keep].reshape(-1, 4, 4).swapaxes(-1, -2)
    tu, pu, qu = resample(stamps[keep], m[:, :3, 3], matrix_to_quat_wxyz(m[:, :3, :3]), RATE_HZ)
    return Demonstration(subject=subject, subtask=subtask, t=tu, pos=pu, quat=qu,
                         rate_hz=RATE_HZ, provenance=f"franka:{robot.ip}",
                         metadata={"source_samples": int(keep.sum()),
                                   "source_rate_hz": float(keep.sum() / max(stamps[-1], 1e-9))},
                         source=f"robot at {robot.ip}")
