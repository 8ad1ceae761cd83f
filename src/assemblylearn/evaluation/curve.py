"""Success versus trials spent: what the robot would execute if it stopped optimizing
after k trials.

The three optimizations run one after the other (stage 1, stage 2, pushing), so the skill
"after k trials" is the one the robot holds at that point of the chain: within stage 1 the
insertion at the trial stage 1 would return from its first k trials (nominal push); within
stage 2, stage 1's result refined by stage 2's first trials; within the push, the whole
insertion and the push from its first trials; within a confirmation (an insertion stage's
or the push's), the candidate that succeeded most often over the re-runs so far (or the
nominal push, where it ran there and did better). Each point re-uses the trials already run
(the stores of the optimization) and executes that skill for the campaign's repetitions at
the same execution layouts as the HMM and HMM+BO columns, so k = 0 is the nominal skill
and the last point the optimized one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from assemblylearn.errors import OptimizationError
from assemblylearn.evaluation.confirmation import (
    CHAIN,
    CONFIRM,
    INSERT_STAGES,
    REPEAT,
    confirm_store,
    insertion_candidates,
    push_candidates,
    returned_push,
)
from assemblylearn.evaluation.execute import execute_skill, search_config
from assemblylearn.evaluation.optimize_skill import SubjectOptimization
from assemblylearn.evaluation.priors import push_reference
from assemblylearn.evaluation.results import SuccessCurve
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.optimization.recommend import confirmed, recommend
from assemblylearn.optimization.space import search_values
from assemblylearn.optimization.store import HEADER_FILE, StoreSnapshot, TrialStore
from assemblylearn.optimization.trial import TrialEntry
from assemblylearn.scenario.loader import Scenario
from assemblylearn.seam.cell import Cell, TrialCell, return_time_s
from assemblylearn.skill.nominal import NominalSkill
from assemblylearn.skill.skill import Skill, SubtaskParameters


def checkpoints(budgets: tuple[int, int, int], per_stage: int = 3) -> list[int]:
    """Trial counts to evaluate: 0, then ``per_stage`` evenly spaced points in every stage
    (its end included), e.g. (60, 50, 30) → 0, 20, 40, 60, 77, 93, 110, 120, 130, 140."""
    if per_stage < 1:
        raise ValueError(f"per_stage must be >= 1, got {per_stage}")
    points, start = [0], 0
    for b in budgets:
        points += [start + round(b * j / per_stage) for j in range(1, per_stage + 1)]
        start += b
    return sorted(set(points))


@dataclass
class Rankings:
    """What ``anytime_parameters`` ranked already, for the next checkpoint of the same
    stores: each stage prefix's pick (a GP fit under the ``model`` rule) and the
    confirmation's candidates are computed once per curve, not once per checkpoint."""

    picks: dict[tuple[str, int], TrialEntry | None] = field(default_factory=dict)
    candidates: list[TrialEntry] | None = None
    # an insertion stage's confirmed points, by stage
    insert_candidates: dict[str, list[TrialEntry]] = field(default_factory=dict)


def anytime_parameters(opt: SubjectOptimization, stores: dict[str, StoreSnapshot], k: int,
                       rule: str, rankings: Rankings | None = None
                       ) -> dict[str, SubtaskParameters]:
    """The optimized parameters after the chain's first ``k`` trials (``{}``: nominal).

    rankings: what earlier calls on the same stores and rule ranked (``success_curve``).
    """
    if k <= 0:
        return {}
    rankings = rankings if rankings is not None else Rankings()
    spent = 0
    picked: dict[str, TrialEntry] = {}
    pick: TrialEntry | None = None  # the confirmation's, once it has run
    confirms = {confirm_store(s): s for s in INSERT_STAGES}
    for stage in CHAIN:
        snap = stores.get(stage)
        if snap is None:
            if stage in confirms:  # the stage confirmed nothing
                continue
            break
        n = min(len(snap.trials), k - spent)
        if n <= 0:
            break
        if stage in confirms:
            base = confirms[stage]
            if base not in rankings.insert_candidates:
                rankings.insert_candidates[base] = _insert_candidates(opt, stores[base], snap,
                                                                      rule)
            entry = confirmed(rankings.insert_candidates[base], snap.trials[:n], label=REPEAT)
            if entry is not None:
                picked[base] = entry
        elif stage == CONFIRM:
            reference = push_reference(opt.push_nominal(), stores["push"].header.space)
            if rankings.candidates is None:
                rankings.candidates = _candidates(opt, stores["push"], snap, rule, reference)
            pick = confirmed(rankings.candidates, snap.trials[:n], label=REPEAT,
                             reference=reference)
        else:
            if (stage, n) not in rankings.picks:
                rankings.picks[stage, n] = recommend(
                    snap.trials[:n], snap.header.space, rule, seed=snap.header.seed,
                    nominal=snap.header.nominal_trial)
            entry = rankings.picks[stage, n]
            if entry is None:  # pragma: no cover - n >= 1 finished trials
                raise OptimizationError(f"{snap.directory}: no finished trial")
            picked[stage] = entry
        spent += len(snap.trials)
        if n < len(snap.trials):
            break
    insert_entry = picked.get("stage2", picked.get("stage1"))
    if insert_entry is None:
        return {}
    insert = {**search_values(dict(picked["stage1"].params)), **insert_entry.params}
    params = {"insert": opt.insert_parameters(insert)}
    if "push" in picked:
        # the rule optimize_subject returns its push by, on the trials so far
        push, _ = returned_push(picked["push"], pick,
                                push_reference(opt.push_nominal(), stores["push"].header.space))
        params["push"] = opt.push_parameters(push, insert)
    return params


def _candidates(opt: SubjectOptimization, push: StoreSnapshot, confirm: StoreSnapshot,
                rule: str, reference: dict[str, float] | None) -> list[TrialEntry]:
    """The pushes the optimization chose to re-run (``push_candidates``, the same ranking);
    OptimizationError if the confirmation store re-ran others than them and ``reference``
    (the nominal push, where it lies outside the push's ranges)."""
    _, n_cand, _ = opt.cfg.push.confirm_plan(reference=reference is not None)
    candidates = push_candidates(push.trials, push.header.space, rule, seed=push.header.seed,
                                 n=n_cand)
    _check_reruns(confirm, [c.params for c in candidates] + ([] if reference is None
                                                            else [reference]),
                  f"a push that is not one of the push store's {n_cand} best successes")
    return candidates


def _insert_candidates(opt: SubjectOptimization, stage: StoreSnapshot, confirm: StoreSnapshot,
                       rule: str) -> list[TrialEntry]:
    """The insertion points the optimization chose to re-run (``insertion_candidates``, the
    same ranking); OptimizationError if the confirmation store re-ran others."""
    name = stage.directory.name
    section = opt.cfg.insertion_stage(name)
    _, n_cand, _ = section.confirm_plan(section.budget)
    candidates = insertion_candidates(stage.trials, stage.header.space, rule,
                                      seed=stage.header.seed, n=n_cand,
                                      nominal=stage.header.nominal_trial)
    _check_reruns(confirm, [c.params for c in candidates],
                  f"an insertion that is not one of the {name} store's points to confirm")
    return candidates


def _check_reruns(confirm: StoreSnapshot, chosen: list[dict[str, float]], what: str) -> None:
    """OptimizationError unless every re-run in ``confirm`` is one of ``chosen``'s."""
    for t in confirm.trials:
        if {k: v for k, v in t.params.items() if k != REPEAT} not in chosen:
            raise OptimizationError(f"{confirm.directory}: a re-run of {what}: the two "
                                    "stores are not of one optimization")


def load_stores(directory: str | Path) -> dict[str, StoreSnapshot]:
    """The stage stores of one subject's optimization that exist."""
    out = {}
    for stage in CHAIN:
        d = Path(directory) / stage
        if (d / HEADER_FILE).exists():
            out[stage] = TrialStore.load(d)
    return out


def success_curve(scenario: Scenario, nominal: NominalSkill, *, seed: int, subject: int,
                  cfg: OptimizationConfig, directory: str | Path, reps: int,
                  points: list[int], known: dict[int, int] | None = None,
                  cell: Cell | None = None, trial_cell: TrialCell | None = None
                  ) -> SuccessCurve:
    """Successes out of ``reps`` of the skill after each of ``points`` trials.

    known: successes already measured at some points (the HMM and HMM+BO executions, which
    run at the same layouts), not executed again.
    cell: where the executions run (``execute_skill``'s; by default the scenario's
        simulated cell of this subject); trial_cell: the optimization's (``optimize_subject``'s),
        which turns the stores' trials into the skill's parameters.
    """
    stores = load_stores(directory)
    total = sum(len(s.trials) for s in stores.values())
    opt: SubjectOptimization | None = None  # built (its approach run) only if needed
    rankings = Rankings()
    known = dict(known or {})
    trials, successes = [], []
    for k in points:
        k_eff = min(k, total)
        if k_eff in known:
            n_ok = known[k_eff]
        else:
            if opt is None:
                opt = SubjectOptimization(scenario, nominal, seed=seed, subject=subject,
                                          cfg=cfg, cell=trial_cell)
            params = anytime_parameters(opt, stores, k_eff, cfg.recommend, rankings)
            ex = execute_skill(scenario, Skill(nominal=nominal, parameters=params,
                                               search=search_config(scenario)), seed=seed,
                               subject=subject, reps=reps, cell=cell)
            n_ok = ex.successes
            known[k_eff] = n_ok
        trials.append(k)
        successes.append(n_ok)
    return SuccessCurve(optimizer=cfg.optimizer, trials=trials, successes=successes, reps=reps,
                        trials_run=total,
                        abandoned_trials=sum(s.n_abandoned for s in stores.values()),
                        robot_minutes=robot_minutes(stores, points, trial_cell.return_time_s
                                                    if trial_cell is not None
                                                    else return_time_s()))


def robot_minutes(stores: dict[str, StoreSnapshot], points: list[int], return_s: float
                  ) -> list[float]:
    """Per point k, the robot time of the chain's first k trials (stage 1, stage 2, push,
    confirmation), each with an arm's return ``return_s`` [min]; [] if any trial's
    duration is not known (journaled before durations were kept)."""
    chain = [t for stage in CHAIN if stage in stores for t in stores[stage].trials]
    if any(t.robot_time_s <= 0 for t in chain):
        return []
    spent = np.cumsum([0.0] + [t.robot_time_s + return_s for t in chain])
    return [round(float(spent[min(k, len(chain))]) / 60, 3) for k in points]
