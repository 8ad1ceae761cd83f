"""What the evaluation hands between its modules and keeps on disk, typed: an execution
of a skill, one subject's campaign result, a success-versus-trials curve and the
campaign's summary. Each has one JSON form (``to_json`` / ``from_json``); the field names
are the JSON keys, so a run directory written before these types existed still reads.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from assemblylearn.errors import RecordError

T = TypeVar("T")


def _build(cls: type[T], data: Any, source: str, **nested: Any) -> T:
    """``cls`` from a JSON object; unknown keys are ignored (older or newer writers),
    missing required ones are a RecordError naming ``source``."""
    if not isinstance(data, dict):
        raise RecordError(f"{source}: expected a JSON object for {cls.__name__}, got "
                          f"{type(data).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs = {k: v for k, v in data.items() if k in names}
    kwargs.update({k: v for k, v in nested.items() if k in data})
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise RecordError(f"{source}: not a {cls.__name__} ({exc})") from None


EXAMPLES_PER_FAILURE = 3


def add_failure_examples(into: dict[str, list[str]], examples: Mapping[str, Iterable[str]],
                         *, limit: int = EXAMPLES_PER_FAILURE) -> dict[str, list[str]]:
    """``into`` with ``examples`` added: per failure key (``SUBTASK: KIND``), up to ``limit``
    texts that differ in their words before the first number, the first ones kept."""
    def words(text: str) -> str:
        return re.split(r"\d", text, maxsplit=1)[0]

    for key, texts in examples.items():
        kept = into.setdefault(key, [])
        for text in texts:
            if len(kept) < limit and words(text) not in {words(k) for k in kept}:
                kept.append(text)
    return into


@dataclass(frozen=True, kw_only=True)
class Repetition:
    """One execution of a skill at its own layout; ``reason`` is "" on success, and
    ``failure`` the failure's key (``SUBTASK: KIND``, ``seam.cell.Verdict``), "" on success
    and in results older than keyed failures.

    search: for an insertion that searched by touch, what the search did (``time_s``,
    ``contact``, ``falls``, ``engaged``, and each spiral's path in ``paths_xy_m``, thinned to
    40 ms), else None.
    """

    rep: int
    success: bool
    reason: str
    layout: dict[str, float]
    search: dict[str, Any] | None = None
    failure: str = ""


@dataclass(frozen=True, kw_only=True)
class ExecutionResult:
    """A skill executed ``reps`` times (``evaluation.execute.execute_skill``).

    failure_reasons: failures counted by key (``SUBTASK: KIND``: ``insert: goal``, ``push:
        safety stop``); failure_examples: beside each key, the words of a few of them.
    """

    successes: int
    reps: int
    failure_reasons: dict[str, int]
    repetitions: list[Repetition]
    sim_time_s: float
    wall_time_s: float
    failure_examples: dict[str, list[str]] = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        return self.successes / self.reps if self.reps else 0.0

    @property
    def search_times_s(self) -> list[float]:
        """Each repetition's search time [s] (those whose insertion searched)."""
        return [float(r.search["time_s"]) for r in self.repetitions
                if r.search is not None and "time_s" in r.search]

    def to_json(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "success_rate": self.success_rate}

    @classmethod
    def from_json(cls, data: Any, *, source: str = "<execution>") -> ExecutionResult:
        reps = [_build(Repetition, r, source) for r in (data or {}).get("repetitions", [])] \
            if isinstance(data, dict) else []
        return _build(cls, data, source, repetitions=reps)


@dataclass(frozen=True, kw_only=True)
class SuccessCurve:
    """Successes out of ``reps`` of the skill held after each of ``trials`` trials."""

    optimizer: str
    trials: list[int]
    successes: list[int]
    reps: int
    trials_run: int
    subject: str = ""
    wall_time_s: float = 0.0
    # the optimization's attempts the simulator's own trouble ended (run again, never scored)
    abandoned_trials: int = 0
    # per point, the robot time the trials up to it took, with an arm's returns [min]
    # (empty where a trial's duration is not known)
    robot_minutes: list[float] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Any, *, source: str = "<curve>") -> SuccessCurve:
        return _build(cls, data, source)


@dataclass(frozen=True, kw_only=True)
class SubjectResult:
    """One subject of a campaign: its nominal (HMM) and optimized (HMM+BO) executions,
    its optimization's trials per stage, and where the time went. With a search by touch
    (``skill.search``): also the nominal skill with the search (``hmm_search_*``, the
    column HMM+search), the optimized skill searches too, and ``search_time_s`` holds each
    repetition's search time per method (``hmm_search``, ``hmm_bo``)."""

    subject: str
    reps: int
    hmm_successes: int
    hmm_bo_successes: int
    trials: int
    hmm_failure_reasons: dict[str, int] = field(default_factory=dict)
    hmm_bo_failure_reasons: dict[str, int] = field(default_factory=dict)
    stage_values: dict[str, list[float]] = field(default_factory=dict)
    stage_penalized: dict[str, list[bool]] = field(default_factory=dict)
    stage_statuses: dict[str, list[str]] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    step_wall_s: dict[str, float] = field(default_factory=dict)
    recomputed: bool = True
    curves: dict[str, SuccessCurve] = field(default_factory=dict)
    hmm_search_successes: int | None = None
    hmm_search_failure_reasons: dict[str, int] = field(default_factory=dict)
    search_time_s: dict[str, list[float]] = field(default_factory=dict)
    # per stage, optimization attempts the simulator's own trouble ended (run again, never
    # scored; absent in results older than abandoned trials)
    abandoned_trials: dict[str, int] = field(default_factory=dict)
    # per method and failure key (``METHOD/SUBTASK: KIND``), the words of a few failures
    failure_examples: dict[str, list[str]] = field(default_factory=dict)
    # per subject, the robot time its optimization took [min] (absent before it was kept)
    robot_minutes_per_subject: list[float] = field(default_factory=list)
    # per stage the stopping rule ended before its cap, why
    stage_stops: dict[str, str] = field(default_factory=dict)
    # robot time the optimization took: trials and an arm's returns to their start [s]
    # (0 in results older than it)
    robot_time_s: float = 0.0
    # what its optimization found that transfers to other subjects of the cell, per stage
    # (``optimize_skill.transferable``), and the prior it started from (``lending``)
    lends: dict[str, dict[str, float]] = field(default_factory=dict)
    prior: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Any, *, source: str = "<subject>") -> SubjectResult:
        curves = {k: SuccessCurve.from_json(v, source=source)
                  for k, v in data.get("curves", {}).items()} if isinstance(data, dict) else {}
        return _build(cls, data, source, curves=curves)


@dataclass(frozen=True, kw_only=True)
class CurveSummary:
    """All subjects' curves of one optimizer: successes after each number of trials."""

    trials: list[int]
    successes: list[int]
    repetitions: int
    success_rate: list[float]
    ci: list[list[float]]
    abandoned_trials: int = 0  # over all subjects' optimizations with this optimizer
    # per point, the subjects' mean robot minutes spent by then (empty: not known for all)
    robot_minutes: list[float] = field(default_factory=list)


@dataclass(frozen=True, kw_only=True)
class SubjectLine:
    """A subject's line in the summary."""

    subject: str
    hmm_successes: int
    hmm_bo_successes: int
    trials: int
    skipped: dict[str, str]
    hmm_search_successes: int | None = None

    @property
    def before_optimization(self) -> int:
        """Successes of the skill the optimization started from: the better of HMM and
        HMM+search (a method that makes either worse is a bug)."""
        return max(self.hmm_successes, self.hmm_search_successes or 0)


@dataclass(frozen=True, kw_only=True)
class CampaignSummary:
    """The campaign's result (``report/summary.json``)."""

    scenario: str
    subjects: int
    reps: int
    repetitions: int
    seed: int
    optimizer: str
    budgets: list[int]
    uncertainty: str
    hmm_success_rate: float
    hmm_success_ci: list[float]
    hmm_bo_success_rate: float
    hmm_bo_success_ci: list[float]
    paper_hmm_success_rate: float
    paper_hmm_bo_success_rate: float
    paper_uncertainty: str
    trials_per_subject: list[int]
    hmm_failure_reasons: dict[str, int]
    hmm_bo_failure_reasons: dict[str, int]
    per_subject: list[SubjectLine]
    sim_time_s: float
    wall_time_s: float
    step_wall_s: dict[str, float]
    recomputed_subjects: list[str]
    success_vs_trials: dict[str, CurveSummary]
    cost_audit: dict[str, dict[str, int]]
    report: str = ""
    hmm_search_success_rate: float | None = None
    hmm_search_success_ci: list[float] | None = None
    hmm_search_failure_reasons: dict[str, int] = field(default_factory=dict)
    # per method with a search (hmm_search, hmm_bo): median and 90th percentile [s], and
    # how many repetitions searched
    search_time_s: dict[str, dict[str, float]] = field(default_factory=dict)
    # what made it (``assemblylearn.provenance``: commit, versions, command, the resolved
    # scenario and its digest; ``mixed``: other code or versions that made part of the run);
    # None in summaries older than provenance
    provenance: dict[str, Any] | None = None
    # the report's videos of the worst subject, one per method (``evaluation.videos``)
    videos: list[dict[str, Any]] = field(default_factory=list)
    # optimization attempts the simulator's own trouble ended, over all subjects (each run
    # again with a new draw, never scored)
    abandoned_trials: int = 0
    # per method and failure key (``METHOD/SUBTASK: KIND``), the words of a few failures
    failure_examples: dict[str, list[str]] = field(default_factory=dict)
    # per subject, the robot time its optimization took [min] (absent before it was kept)
    robot_minutes_per_subject: list[float] = field(default_factory=list)
    # subjects lent what transfers in waves of this many (0: none; absent before lending)
    lend_wave: int = 0

    @property
    def worst_subject(self) -> SubjectLine:
        """The subject whose optimized skill succeeded least often (the first on a tie)."""
        return min(self.per_subject, key=lambda p: (p.hmm_bo_successes, p.subject))

    @property
    def worse_than_nominal(self) -> list[str]:
        """Subjects whose optimized skill succeeded less often than their nominal one (with
        a search: than the better of HMM and HMM+search)."""
        return [p.subject for p in self.per_subject
                if p.hmm_bo_successes < p.before_optimization]

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Any, *, source: str = "<summary>") -> CampaignSummary:
        if not isinstance(data, dict):
            raise RecordError(f"{source}: expected a JSON object for CampaignSummary")
        lines = [_build(SubjectLine, p, source) for p in data.get("per_subject", [])]
        curves = {k: _build(CurveSummary, v, source)
                  for k, v in data.get("success_vs_trials", {}).items()}
        return _build(cls, data, source, per_subject=lines, success_vs_trials=curves)


# the paper's figures (a real Panda), shown beside every rate
PAPER_ROBOT_MINUTES = 30  # "approximately half an hour" for its 140 iterations (§VI)
PAPER_HMM_SUCCESS = 0.19
PAPER_HMM_BO_SUCCESS = 0.93
PAPER_UNCERTAINTY = ("gearbox displaced up to ±3 cm / ±3° after teaching (§V-D), a real Panda, "
                     "15 subjects × 10 repetitions")
