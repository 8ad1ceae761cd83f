"""What a backend is asked to run: one subtask's setpoint, gains and goal."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from assemblylearn.seam.trajectory import SetpointTrajectory

FloatArray = NDArray[np.float64]

SUBTASKS = ("approach", "insert", "push")
GOALS = ("reach", "engage", "seat")


@dataclass(frozen=True, kw_only=True)
class StopCondition:
    """End a plan early, as a success, on what the robot measures (checked every tick).

    press_n: the robot presses down with at least this force, −f̂_z = K_z (x_z − x_z^d) [N]
        (a guarded move: the part met something); inf: never.
    below_z_m: the TCP's measured height fell below this [m] (a drop: the hole took the
        shaft); −inf: never.
    after_s: not before this time into the plan [s].
    """

    press_n: float = math.inf
    below_z_m: float = -math.inf
    after_s: float = 0.0

    def __post_init__(self) -> None:
        if math.isnan(self.press_n) or self.press_n <= 0:
            raise ValueError(f"stop press_n must be > 0, got {self.press_n}")
        if math.isnan(self.below_z_m) or not (self.after_s >= 0 and math.isfinite(self.after_s)):
            raise ValueError(f"stop below_z_m must be a number and after_s >= 0, got "
                             f"{self.below_z_m}, {self.after_s}")

    def as_array(self, dt_s: float) -> NDArray[np.float64]:
        """[press_n, below_z_m, first step], the form the 1 kHz loops read."""
        return np.array([self.press_n, self.below_z_m, math.ceil(self.after_s / dt_s - 1e-9)])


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
    stop: a condition that ends the plan early as a success (``StopCondition``); the
        record's ``summary["stopped_s"]`` then says when. None: run the whole setpoint.
    """

    subtask: str
    setpoint: SetpointTrajectory
    stiffness: FloatArray
    goal: str
    damping: FloatArray | None = None
    engagement_m: float = 0.0
    law: str | None = None
    stop: StopCondition | None = None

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

    def stop_array(self) -> NDArray[np.float64]:
        """The stop condition in the form the 1 kHz loops read (``StopCondition.as_array``);
        without one, a condition that never holds."""
        if self.stop is not None:
            return self.stop.as_array(self.setpoint.dt_s)
        return np.array([math.inf, -math.inf, float(self.setpoint.n_samples)])


DOF_NAMES = ("x", "y", "z", "phi", "theta", "psi")
