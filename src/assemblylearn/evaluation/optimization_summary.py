"""What one subject's chained optimization returns (``optimize_skill.optimize_subject``):
per stage its trials and the trial it returns, the optimized parameters, what was skipped,
kept or moved, and the robot time it took."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from assemblylearn.optimization.loop import OptimizationResult
from assemblylearn.optimization.store import TrialStore
from assemblylearn.optimization.trial import TrialEntry
from assemblylearn.skill.skill import SubtaskParameters


@dataclass(frozen=True, kw_only=True)
class StageSummary:
    """One stage's trials and the trial it returns (None: the confirmation returns none)."""

    values: list[float]
    penalized: list[bool]
    statuses: list[str]
    best_value: float | None
    best_params: dict[str, float] | None
    best_index: int | None
    n_resumed: int
    n_rerun: int
    # attempts the simulator's own trouble ended, run again with a new draw (never scored)
    abandoned: int = 0
    # why the stopping rule ended the stage before its cap ("": it ran to the cap)
    stopped: str = ""
    # robot time its trials took: their durations and an arm's returns to their start [s]
    robot_time_s: float = 0.0


@dataclass(frozen=True, kw_only=True)
class OptimizationSummary:
    """What ``optimize_subject`` returns.

    parameters: the optimized parameters per subtask (``insert``, ``push``).
    skipped: per skipped stage, why (the push when the best insertion failed).
    superseded: per stage started again on resume, where its earlier store was kept.
    nominal_moved_into_box: per stage, the nominal parameters that lay outside its ranges.
    nominal_kept: per subtask whose optimization returns the nominal parameters from outside
        its ranges (the push: none of its trials succeeded, or the nominal push did better
        in the confirmation than every candidate), why.
    lends: what transfers to the cell's other subjects (``transferable``).
    stages: per stage (``stage1``, ``stage2``, ``push``, ``confirm``) its trials.
    trials: all trials of the subject's optimization.
    robot_time_s: the robot time they took (``StageSummary.robot_time_s``) [s].
    layout: the layout it ran at.
    """

    parameters: dict[str, SubtaskParameters]
    skipped: dict[str, str]
    superseded: dict[str, str]
    nominal_moved_into_box: dict[str, list[str]]
    stages: dict[str, StageSummary]
    trials: int
    layout: dict[str, float]
    nominal_kept: dict[str, str] = dataclasses.field(default_factory=dict)
    lends: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)

    @property
    def robot_time_s(self) -> float:
        """0 (unknown) if a stage's trials were journaled without their durations."""
        times = [s.robot_time_s for s in self.stages.values()]
        return 0.0 if any(t <= 0 for t in times) else sum(times)


def summarize(results: dict[str, OptimizationResult], parameters: dict[str, SubtaskParameters],
              *, skipped: dict[str, str], moved: dict[str, list[str]],
              superseded: dict[str, str], directory: Path, keep_records: str,
              return_s: float, layout: Mapping[str, float], kept: dict[str, str] | None = None,
              lends: dict[str, dict[str, float]] | None = None) -> OptimizationSummary:
    """The summary of a subject's stages (``results``), with the records thinned as
    ``keep_records`` says; ``return_s``: the cell's return between trials [s]."""
    if keep_records == "returned":
        # the full records of the trials each stage returns stay (the confirmation returns
        # one only where the nominal push did better than every candidate)
        for stage, r in results.items():
            TrialStore.thin(directory / stage, keep=set() if r.best is None else {r.best.index})
    return OptimizationSummary(
        parameters=parameters, skipped=skipped, superseded=superseded,
        nominal_moved_into_box={s: m for s, m in moved.items() if m},
        nominal_kept=dict(kept or {}), lends=dict(lends or {}),
        stages={s: StageSummary(values=r.values, penalized=[t.penalized for t in r.trials],
                                statuses=[t.status for t in r.trials],
                                best_value=r.best.value if r.best else None,
                                best_params=dict(r.best.params) if r.best else None,
                                best_index=r.best.index if r.best else None,
                                n_resumed=r.n_resumed, n_rerun=r.n_rerun,
                                abandoned=r.n_abandoned, stopped=r.stopped,
                                robot_time_s=_robot_time_s(r.trials, return_s))
                for s, r in results.items()},
        trials=sum(len(r.trials) for r in results.values()),
        layout=dict(layout))


def _robot_time_s(trials: list[TrialEntry], return_s: float) -> float:
    """The robot time ``trials`` took with an arm's return after each [s]; 0 (unknown) if
    any was journaled without its duration (before durations were kept)."""
    if any(t.robot_time_s <= 0 for t in trials):
        return 0.0
    return sum(t.robot_time_s for t in trials) + len(trials) * return_s
