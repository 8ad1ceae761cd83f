"""The one seam between the method and a robot: the ``Backend`` protocol.

Its lifecycle follows a hardware interface's (ros2_control's: configure/activate, read,
write, error recovery, cleanup): ``connect`` (idempotent; constructors may already have
connected), ``read_state``, ``run_subtask`` (write a whole plan under impedance control and
read back its record), ``move_to_pose`` / ``move_to_joints`` (the slow moves between
trials), ``recover`` (clear a reflex) and ``close``. The simulator implements it as fully
as the arm does; everything above the seam uses only this.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.record import TrialRecord

FloatArray = NDArray[np.float64]

# the joint-space moves between trials (``Backend.move_to_joints``): a minimum-jerk joint
# path under joint impedance, K_q [N·m/rad] per joint, D_q = 2 ζ_q √K_q, then this long to
# settle [s]. Stiff on the big joints, soft on the wrist (its 12 N·m saturate early).
JOINT_MOVE_STIFFNESS_NM_PER_RAD = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
JOINT_MOVE_DAMPING_RATIO = (1.0, 1.0, 1.0, 1.0, 0.6, 0.5, 0.3)
JOINT_MOVE_SETTLE_S = 0.5


def joint_move_gains() -> tuple[FloatArray, FloatArray]:
    """(K_q, D_q) of the joint moves between trials."""
    kq = np.asarray(JOINT_MOVE_STIFFNESS_NM_PER_RAD)
    return kq, 2.0 * np.sqrt(kq) * np.asarray(JOINT_MOVE_DAMPING_RATIO)


@dataclass(frozen=True, kw_only=True)
class RobotState:
    """What a robot measures of itself at one instant.

    q, dq: joint positions and speeds, shape (7,) [rad, rad/s].
    tcp_pos, tcp_quat: the TCP from the robot's own kinematics at ``q``, shape (3,) [m]
        and (4,) ``wxyz``.
    """

    q: FloatArray
    dq: FloatArray
    tcp_pos: FloatArray
    tcp_quat: FloatArray


class Backend(Protocol):
    """A robot (simulated or real) that executes subtask plans under impedance control.

    ``run_subtask`` starts from the robot's current state and returns the record; it never
    raises for a failed trial (safety stop, instability, timeout): those are records with
    ``status == "failed"``, a reason and a kind. The moves raise (the backend's own error)
    when a reflex stops them: a cell cannot go on from an unknown place.
    """

    def connect(self) -> None:
        """Be ready to move (idempotent)."""
        ...

    def read_state(self) -> RobotState: ...

    def tcp_pose(self) -> tuple[FloatArray, FloatArray]:
        """Measured TCP (position [m], quaternion wxyz): ``read_state``'s."""
        ...

    def joint_positions(self) -> FloatArray: ...

    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord: ...

    def move_to_pose(self, pos: FloatArray, quat: FloatArray, *,
                     duration_s: float = 5.0) -> None: ...

    def move_to_joints(self, q_goal: FloatArray, duration_s: float = 4.0) -> None: ...

    def recover(self) -> None:
        """Clear a reflex so that the next motion can start."""
        ...

    def close(self) -> None:
        """Release the robot (idempotent)."""
        ...
