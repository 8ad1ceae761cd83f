"""What a backend is asked to run: one subtask's setpoint, gains and goal."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from assemblylearn.skill.trajectory import SetpointTrajectory

FloatArray = NDArray[np.float64]

SUBTASKS = ("approach", "insert", "push")
GOALS = ("reach", "engage", "seat")


@dataclass(frozen=True, kw_only=True)
class SubtaskPlan:
    """One subtask for a backend to execute from the robot's current state.

    subtask: ``approach``, ``insert`` or ``push``.
    setpoint: x_d(t) at the control rate; its duration is the subtask time T.
    stiffness: K, shape (6,) [N/m ×3, N·m/rad ×3].
    damping: D, shape (6,), or None for the damping rule D = 2 ε_D √(M K).
    goal: what the state monitors check at the end: ``reach`` (no failure),
        ``engage`` (gear on the shaft by ``engagement_m``), ``seat`` (seated and meshed).
    engagement_m: the engagement an ``engage`` goal needs [m].
    law: ``shaped`` or ``franka``, or None for the backend's configured law.
    """

    subtask: str
    setpoint: SetpointTrajectory
    stiffness: FloatArray
    goal: str
    damping: FloatArray | None = None
    engagement_m: float = 0.0
    law: str | None = None

    def __post_init__(self) -> None:
        if self.subtask not in SUBTASKS:
            raise ValueError(f"subtask must be one of {SUBTASKS}, got {self.subtask!r}")
        if self.goal not in GOALS:
            raise ValueError(f"goal must be one of {GOALS}, got {self.goal!r}")
        k = np.asarray(self.stiffness, dtype=float)
        if k.shape != (6,) or not np.all(np.isfinite(k)) or np.any(k <= 0):
            raise ValueError(f"stiffness must be 6 positive finite values, got {self.stiffness!r}")
        object.__setattr__(self, "stiffness", k)
        if self.damping is not None:
            dmp = np.asarray(self.damping, dtype=float)
            if dmp.shape != (6,) or not np.all(np.isfinite(dmp)) or np.any(dmp < 0):
                raise ValueError(f"damping must be 6 non-negative values, got {self.damping!r}")
            object.__setattr__(self, "damping", dmp)
        if self.law not in (None, "shaped", "franka"):
            raise ValueError(f"law must be 'shaped' or 'franka', got {self.law!r}")

    @property
    def duration_s(self) -> float:
        return self.setpoint.duration_s
