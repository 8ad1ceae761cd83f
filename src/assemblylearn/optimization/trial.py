"""What one trial of an optimization returns (``TrialOutcome``) and what the store keeps of it."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.costs import CostResult
from assemblylearn.seam.record import FailureKind, TrialRecord

# "abandoned": ended by the simulator's own trouble (``FailureKind.SIMULATION``), which a
# real arm would not have had: never scored, and run again with a new draw (the loop)
STATUSES = ("success", "failed", "abandoned")
ABANDONED = "abandoned"


@dataclass(frozen=True, kw_only=True)
class TrialOutcome:
    """The result of running one set of parameters.

    value: the cost J, to maximise (finite).
    terms: named cost terms, e.g. ``e_z_m`` [m], ``L``; finite numbers, stored as given.
    status: ``success`` or ``failed``, as the backend judged the trial (for the record and
        the figures; the engines see only ``value``), or ``abandoned``: the simulator's own
        trouble ended it (the loop runs it again; never stored as a finished trial).
    reason: why it failed, "" on success.
    penalized: whether the cost counted the trial as failed (its penalty L > 0).
    record: the trial's TrialRecord, saved beside the store, or None (synthetic objectives).
    """

    value: float
    terms: Mapping[str, float] = field(default_factory=dict)
    status: str = "success"
    reason: str = ""
    penalized: bool = False
    record: TrialRecord | None = None

    def __post_init__(self) -> None:
        if isinstance(self.value, bool) or not isinstance(self.value, (int, float)) \
                or not math.isfinite(self.value):
            raise OptimizationError(f"a trial's cost must be a finite number, got {self.value!r}")
        object.__setattr__(self, "value", float(self.value))
        if self.status not in STATUSES:
            raise OptimizationError(f"a trial's status must be one of {STATUSES}, got {self.status!r}")
        bad = {k: v for k, v in self.terms.items() if not math.isfinite(float(v))}
        if bad:
            raise OptimizationError(f"cost terms must be finite, got {bad}")
        object.__setattr__(self, "terms", {str(k): float(v) for k, v in self.terms.items()})


def outcome_from_record(record: TrialRecord, cost: Callable[[TrialRecord], CostResult]) -> TrialOutcome:
    """Score a backend's record with ``cost`` (e.g. ``insertion_cost``) and keep the record.
    A record ended by the simulator's own trouble is ``abandoned`` (its cost is kept for
    the journal; the loop does not score it)."""
    res = cost(record)
    status = ABANDONED if record.failure_kind is FailureKind.SIMULATION else record.status
    return TrialOutcome(value=res.value, terms=res.terms, status=status, reason=record.reason,
                        penalized=res.penalized, record=record)


@dataclass(frozen=True, kw_only=True)
class TrialEntry:
    """A finished trial as the store keeps it.

    index: 0-based trial number in its optimization.
    params: the absolute parameter values it ran with [the space's units].
    record_file: name of its TrialRecord file beside the journal, or None.
    attempts: how many times it was started (> 1 after an interrupted run was resumed, or
        after attempts that were abandoned).
    wall_time_s: wall-clock time of the finished attempt [s].
    robot_time_s: how long the robot ran the finished attempt, its record's duration [s]
        (0 without a record, and in journals written before it was kept).
    """

    index: int
    params: dict[str, float]
    value: float
    terms: dict[str, float]
    status: str
    reason: str
    penalized: bool
    record_file: str | None
    attempts: int = 1
    wall_time_s: float = 0.0
    robot_time_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "params": dict(self.params), "value": self.value,
                "terms": dict(self.terms), "status": self.status, "reason": self.reason,
                "penalized": self.penalized, "record": self.record_file, "attempts": self.attempts,
                "wall_time_s": self.wall_time_s, "robot_time_s": self.robot_time_s}


def best_entry(entries: list[TrialEntry]) -> TrialEntry | None:
    """The entry with the highest value; the earliest one on a tie."""
    best: TrialEntry | None = None
    for e in entries:
        if best is None or e.value > best.value:
            best = e
    return best
