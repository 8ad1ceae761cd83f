"""The one seam between the method and a robot: ``run_subtask(plan) -> TrialRecord``."""

from __future__ import annotations

from typing import Protocol

from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.record import TrialRecord


class Backend(Protocol):
    """A robot (simulated or real) that executes subtask plans under impedance control.

    ``run_subtask`` starts from the robot's current state and returns the record;
    it never raises for a failed trial (safety stop, instability, timeout): those are
    records with ``status == "failed"`` and a reason.
    """

    def run_subtask(self, plan: SubtaskPlan) -> TrialRecord: ...

    def tcp_pose(self) -> tuple[object, object]:
        """Measured TCP (position [m], quaternion wxyz)."""
        ...
