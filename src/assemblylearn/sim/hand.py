"""A simulated human hand guiding the arm (kinesthetic teaching), as the simulator runs it.

The hand is an impedance (a person's arm: stiffness and damping, a few hundred N/m)
pulling the TCP toward the person's intended pose, plus physiological tremor, plus the
search a person makes by feel when the part is blocked. What it intends, and how each
subject differs, is decided by ``assemblylearn.sim.teacher``; this module only holds
the numbers the 1 kHz loop needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from assemblylearn.config import require
from assemblylearn.seam.trajectory import SetpointTrajectory

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class HandPlan:
    """One guided demonstration for ``Simulator.run_guided``.

    setpoint: the hand's intended pose over the recording time (the record's x_d).
    stiffness_n_per_m, damping_ns_per_m: the hand's translational impedance.
    stiffness_nm_per_rad, damping_nms_per_rad: its rotational impedance.
    blocked_m: the hand pushes this far past the part before it feels it blocked.
    search_rate_m_s, search_max_m, search_omega_rad_s: the circling search when blocked
        (0 max: turn only). search_psi_rad: the turn about z that goes with it.
    search_decay_s: how fast the search fades once the part moves again.
    goal_z_m: below this height the hand no longer searches [m].
    tremor: shape (3, 3): per axis x, y, z the tremor force amplitude [N], frequency [Hz]
        and phase [rad].
    joint_damping_nms: the guidance mode's joint damping [N·m·s/rad].
    goal, engagement_m: what the state monitors check at the end (as ``SubtaskPlan``).
    """

    subtask: str
    setpoint: SetpointTrajectory
    goal: str
    stiffness_n_per_m: float = 450.0
    damping_ns_per_m: float = 60.0
    stiffness_nm_per_rad: float = 10.0
    damping_nms_per_rad: float = 0.6
    blocked_m: float = 0.003
    search_rate_m_s: float = 0.002
    search_max_m: float = 0.004
    search_omega_rad_s: float = 9.0
    search_psi_rad: float = 0.05
    search_decay_s: float = 0.3
    goal_z_m: float = -1.0
    tremor: FloatArray | None = None
    joint_damping_nms: float = 0.3
    engagement_m: float = 0.0

    def __post_init__(self) -> None:
        require(self.stiffness_n_per_m > 0, "hand stiffness must be > 0")
        require(self.search_decay_s > 0, "search_decay_s must be > 0")
        if self.tremor is not None:
            tr = np.asarray(self.tremor, dtype=float)
            require(tr.shape == (3, 3), f"tremor must have shape (3, 3), got {tr.shape}")
            object.__setattr__(self, "tremor", tr)

    def hand_parameters(self) -> FloatArray:
        """The ``hp`` vector of ``fastloop.hand_wrench``."""
        return np.array([self.stiffness_n_per_m, self.damping_ns_per_m,
                         self.stiffness_nm_per_rad, self.damping_nms_per_rad, self.blocked_m,
                         self.search_rate_m_s, self.search_max_m, self.search_omega_rad_s,
                         self.search_psi_rad, self.goal_z_m, self.search_decay_s])

    def tremor_array(self) -> FloatArray:
        return np.zeros((3, 3)) if self.tremor is None else np.asarray(self.tremor)
