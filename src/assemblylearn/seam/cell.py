"""The cell: what an execution needs from the world besides a robot.

A backend runs subtasks (``run_subtask(plan) -> TrialRecord``); a ``Cell`` does the rest of an
experiment: it places the parts for each repetition and brings the robot to where the skill
starts, and it judges whether the assembly succeeded. A ``TrialCell`` is what an optimization
needs: one backend whose subtask trials each start where the subtask starts.

The implementations are peers: ``sim.cells`` (the simulated cell, judged by the simulator's
monitors) and ``franka.cells`` (a real arm and its operator, judged by the robot's own check
and the operator's answer).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from assemblylearn.seam.backend import Backend
from assemblylearn.seam.record import FailureKind, TrialRecord
from assemblylearn.seam.trajectory import move_duration_s

FloatArray = NDArray[np.float64]

# how an arm returns to a trial's start: the held part lifted straight off (above a 30 mm
# shaft with margin, at up to 50 mm/s, at least 1 s), then a joint move back
RETURN_LIFT_M = 0.045
RETURN_LIFT_SPEED_M_S = 0.05
RETURN_MOVE_S = 4.0


def return_time_s(move_s: float = RETURN_MOVE_S) -> float:
    """How long an arm takes back to a trial's start between trials [s]: the lift and a
    joint move of ``move_s``."""
    return move_duration_s(RETURN_LIFT_M, RETURN_LIFT_SPEED_M_S, at_least_s=1.0) + move_s


@dataclass(frozen=True, kw_only=True)
class Verdict:
    """A repetition judged: assembled, or which subtask failed, how (``kind``) and why in
    words. Failures are counted by ``key`` (``insert: goal``, ``push: safety stop``), the
    words kept beside as ``text``."""

    success: bool
    subtask: str = ""
    kind: FailureKind | None = None
    reason: str = ""

    @classmethod
    def failed(cls, record: TrialRecord, *, kind: FailureKind | None = None,
               reason: str = "") -> Verdict:
        """The repetition failed in ``record``'s subtask: by the record's own failure, or by
        ``kind`` and ``reason`` where the record ran to its end (a verdict on the true
        state, e.g. the operator's)."""
        return cls(success=False, subtask=record.subtask,
                   kind=kind or record.failure_kind or FailureKind.GOAL,
                   reason=reason or record.reason or "not assembled")

    @property
    def key(self) -> str:
        """``SUBTASK: KIND`` of a failure, "" on success."""
        return "" if self.success else f"{self.subtask}: {(self.kind or FailureKind.GOAL).value}"

    @property
    def text(self) -> str:
        """``SUBTASK: REASON`` of a failure, "" on success."""
        return "" if self.success else f"{self.subtask}: {self.reason}"


class Cell(Protocol):
    """Places the parts, brings the robot to the start, judges the result."""

    name: str

    def start_repetition(self, rep: int, start_pos: FloatArray, start_quat: FloatArray
                         ) -> tuple[Backend, dict[str, float]]:
        """The parts placed for repetition ``rep`` and the robot near the skill's start pose;
        the backend to run on, and what is known of the layout (empty on a real cell)."""
        ...

    def judge(self, records: list[TrialRecord], n_subtasks: int) -> Verdict:
        """Whether the repetition assembled the parts, and if not, where, how and why."""
        ...


class TrialCell(Protocol):
    """What an optimization needs from the world: one backend whose subtask trials each
    start where the subtask starts.

    prepare: bring the robot near the skill's start pose before the first subtask
        (simulator: it starts there; robot: a slow move).
    checkpoint / restore: remember the state a subtask starts from, and bring the cell back
        to it (simulator: its state; robot: a joint motion back, the gear held).
    before_push: set up the installed gear for a pushing trial with ``params``.
    redraw: a new draw (the ``draw``-th, ≥ 1) of what the cell leaves to chance in a trial
        with ``params``, for a trial run again after the simulator's own trouble ended it
        (simulator: the installed gear's tooth phase; robot: nothing, it has no such trouble).
    layout: what is known of where the parts are (empty on a real cell).
    return_time_s: how long a real arm takes back to a trial's start [s] (``return_time_s``):
        with each trial's own duration, what the optimization costs in robot time (a
        simulator restores its state at once, but counts what an arm would spend).
    """

    backend: Backend
    layout: dict[str, float]
    return_time_s: float

    def prepare(self, start_pos: FloatArray, start_quat: FloatArray) -> None: ...

    def checkpoint(self) -> object: ...

    def restore(self, token: object) -> None: ...

    def before_push(self, params: dict[str, float]) -> None: ...

    def redraw(self, params: dict[str, float], draw: int) -> None: ...
