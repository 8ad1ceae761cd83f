"""The optimization loop: ask, journal, run, journal, tell, over a trial store.

``run_optimization`` knows nothing about what a trial is: ``objective(params)`` may run a
simulated subtask, drive a real robot, or evaluate a test function, and returns a
``TrialOutcome``. For each trial the loop

1. asks the engine for parameters,
2. journals them in the store (status "running"; durable before the trial starts),
3. calls the objective,
4. journals the outcome (J, terms, status, reason, record file),
5. tells the engine.

It starts from whatever the store holds: the engine is rebuilt from the finished trials
(``Engine.replay``), so its next suggestion is the one the interrupted run would have
made next, and a trial that was started but not finished is run again with its journaled
parameters. So a run killed at any moment and resumed loses no trial, repeats none, and
with the same seed reaches the same result as one that was never interrupted.

An exception from the objective (or KeyboardInterrupt) propagates: the trial stays
journaled as started and is run again on resume.

A trial whose outcome is ``abandoned`` (the simulator's own trouble ended it, which a real
arm would not have had) is journaled as such, never scored nor told to the engine, and run
again with the same parameters after ``redraw(k)`` gave the cell its k-th new draw (the
draw depends only on how often the trial was abandoned, so a resumed run makes the same
ones). After ``MAX_DRAWS`` abandoned attempts the next outcome is scored as it is: the
optimizer then moves away from parameters that break the simulation every time.

The budget is a cap: ``stop(trials)`` (``optimization.stopping``) may end the optimization
before it, after any finished trial; the store journals why, and the result says so.

``propose(trials)`` may name the next trial instead of the engine, from what the finished
trials measured (stage 1's re-centring on where a search found the hole:
``optimization.recentre``); the engine is then told it as a trial of its own. It reads the
stored trials only, so a resumed run proposes what the uninterrupted one did. Only an
engine whose state is its history (``Engine.history_determines_state``) can be told points
it did not suggest, and the given points run first.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization.engine import Engine
from assemblylearn.optimization.space import SearchSpace
from assemblylearn.optimization.stopping import StopCheck
from assemblylearn.optimization.store import TrialStore
from assemblylearn.optimization.trial import ABANDONED, TrialEntry, TrialOutcome, best_entry

Objective = Callable[[dict[str, float]], TrialOutcome]
Redraw = Callable[[int], None]
# the finished trials -> the next trial's parameters, or None (the engine's suggestion)
Propose = Callable[[list[TrialEntry]], dict[str, float] | None]
MAX_DRAWS = 3


@dataclass(frozen=True, kw_only=True)
class LoopProgress:
    """Reported after every finished trial: the trial, the best so far, how far along."""

    entry: TrialEntry
    best: TrialEntry
    n_done: int
    budget: int
    resumed: bool


ProgressCallback = Callable[[LoopProgress], None]


@dataclass(frozen=True, kw_only=True)
class OptimizationResult:
    """The store's first ``budget`` finished trials (in order) and the best of them.

    n_resumed: trials that were already finished in the store when the loop started.
    n_rerun: interrupted trials run again (0 or 1).
    abandoned: per trial index, the reasons of its abandoned attempts (all in the store).
    stopped: why the stopping rule ended it before its budget ("": it ran to the budget).
    """

    trials: list[TrialEntry]
    best: TrialEntry | None
    n_resumed: int
    n_rerun: int
    abandoned: dict[int, list[str]] = field(default_factory=dict)
    stopped: str = ""

    @property
    def n_abandoned(self) -> int:
        return sum(len(v) for v in self.abandoned.values())

    @property
    def values(self) -> list[float]:
        return [t.value for t in self.trials]


def _check_run(space: SearchSpace, engine: Engine, store: TrialStore, budget: int) -> None:
    if isinstance(budget, bool) or not isinstance(budget, int) or budget <= 0:
        raise OptimizationError(f"budget must be a positive number of trials, got {budget!r}")
    if engine.space.to_json() != space.to_json():
        raise OptimizationError("the engine was made for another search space than the one given")
    h = store.header
    problems = []
    if h.optimizer != engine.name:
        problems.append(f"optimizer {h.optimizer!r} ≠ engine {engine.name!r}")
    if h.seed != engine.seed:
        problems.append(f"seed {h.seed} ≠ engine seed {engine.seed}")
    if h.space.to_json() != space.to_json():
        problems.append("its search space differs from the one given")
    if problems:
        raise OptimizationError(f"{store.directory}: the trial store belongs to another run: "
                                + "; ".join(problems))
    if store.closed:
        raise OptimizationError(f"{store.directory}: the trial store is closed")


def run_optimization(space: SearchSpace, objective: Objective, engine: Engine, store: TrialStore,
                     budget: int, progress: ProgressCallback | None = None,
                     redraw: Redraw | None = None, stop: StopCheck | None = None,
                     propose: Propose | None = None) -> OptimizationResult:
    """Run (or resume) an optimization of ``objective`` over ``space`` until ``budget`` trials.

    space: the search space; the objective gets absolute values in its units.
    objective: ``params -> TrialOutcome``; called once per trial, sequentially.
    engine: a fresh engine for ``space`` (its name and seed must match the store's header).
    store: an open ``TrialStore``; it may already hold trials of the same run.
    budget: total number of trials of the optimization, including those already stored;
        a store holding more finished trials runs none, and the result holds its first
        ``budget`` (what an optimization with that budget would have run).
    progress: called with a ``LoopProgress`` after every trial this call finishes.
    redraw: ``redraw(k)`` before each attempt of a trial, k its abandoned attempts so far
        (0 normally); without it an abandoned outcome is scored as it is (nothing would
        differ in a new attempt).
    stop: asked with the finished trials before each new one; a reason ends the run there
        (journaled once), "" lets it go on to the budget.
    propose: asked with the finished trials once the engine's given points have run; the
        parameters it returns are the next trial (the engine's otherwise).
    """
    _check_run(space, engine, store, budget)
    if propose is not None and not engine.history_determines_state:
        raise OptimizationError(f"{engine.name}: this engine must be told the suggestions it "
                                "made, in order, so no trial can be proposed to it")
    finished = store.trials
    n_resumed = len(finished)
    engine.replay([(t.params, t.value) for t in finished])
    pending = store.pending
    n_rerun = 0
    stopped = ""
    for index in range(len(finished), budget):
        interrupted = pending is not None and pending.index == index
        # an interrupted trial is finished first: it was started, and the store holds it
        if stop is not None and not interrupted and (stopped := stop(store.trials)):
            store.stop(stopped)
            break
        proposed = None if propose is None or index < engine.n_given else propose(store.trials)
        if proposed is not None and not space.contains(proposed):
            raise OptimizationError(f"trial {index}: the proposed point {proposed} lies outside "
                                    f"the search space {space.to_json()}")
        suggested = engine.ask() if proposed is None else dict(proposed)
        params = suggested
        if interrupted:
            assert pending is not None
            if not engine.same_params(suggested, pending.params):
                raise OptimizationError(
                    f"{store.directory}: trial {index} was interrupted with {pending.params}, but the "
                    f"engine rebuilt from the store suggests {suggested}: the store was written by "
                    "another engine version; it is left as it is")
            params = dict(pending.params)
            n_rerun += 1
        while True:
            draws = store.abandoned_of(index)
            if redraw is not None:
                redraw(draws)
            store.begin(index, params, proposed=proposed is not None)
            t0 = time.perf_counter()
            outcome = objective(dict(params))
            wall = time.perf_counter() - t0
            if not isinstance(outcome, TrialOutcome):
                raise OptimizationError(f"the objective must return a TrialOutcome, got "
                                        f"{type(outcome).__name__} for trial {index}")
            if outcome.status != ABANDONED:
                break
            if redraw is None or draws >= MAX_DRAWS:
                outcome = dataclasses.replace(outcome, status="failed")
                break
            store.abandon(index, outcome, wall_time_s=wall)
        entry = store.finish(index, outcome, wall_time_s=wall)
        engine.tell(params, outcome.value)
        best = store.best
        if progress is not None and best is not None:
            progress(LoopProgress(entry=entry, best=best, n_done=index + 1, budget=budget,
                                  resumed=n_resumed > 0))
    trials = store.trials[:budget]
    return OptimizationResult(trials=trials, best=best_entry(trials), n_resumed=min(n_resumed, budget),
                              n_rerun=n_rerun, abandoned=store.abandoned, stopped=stopped)
