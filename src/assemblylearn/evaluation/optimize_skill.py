"""The three optimizations of one subject on the simulated cell, chained (paper §V-D).

Insertion stage 1 (x, y, ψ of the insertion setpoint) → stage 2 (x, y, ψ around stage 1's
best, final depth z, stiffness) → pushing (final depth below the learned push's final
pose, K_z, wiggle α, at stage 2's x, y, ψ) → the optimized skill, saved beside the
nominal one. The approach is executed, not optimized, as in the paper.

The trials run on a ``TrialCell`` (``seam.cell``; by default the simulated cell at the
subject's optimization layout) and never name a simulator. Every trial starts where its
subtask starts: the cell returns there after each trial (the simulator restores the state it
had; a real arm moves back to the joint configuration), except the installed gear, which a
real cell leaves wherever the previous push turned it: in the simulator each pushing trial
meets it at a tooth phase drawn from the trial's parameters (so a resumed trial sees the
same phase).

Every stage's first trial is the skill the robot already has: the nominal parameters
(stage 1: the learned final pose; stage 2: stage 1's result with the learned depth and
the controller's stiffness; pushing: the learned push's depth, with K_z and α brought into
their ranges where the nominal values lie outside). Since no stage returns a trial the
robot saw fail while one it saw succeed exists (``optimization.recommend``), the optimized
skill is never worse than the nominal one as the robot measured both.

The push's last trials confirm: its best candidates (successes, ranked by the stage's
rule) run again at tooth phases of their own, and the push returns the candidate that
succeeded most often (``PushConfig.confirm_plan``; the re-runs carry a ``repeat`` number,
which only draws the phase). Where the nominal push lies outside the push's ranges (so that
trial 0 runs it brought into them), the confirmation runs the nominal push itself as often,
and the push keeps it if it succeeded in a larger share of its runs than the best
candidate; if no pushing trial succeeded, the push keeps the nominal one, not trial 0.

An insertion stage may confirm too (``InsertionConfirmConfig``; off unless the scenario
asks): its best successes and its nominal point run again with the setpoint moved a
placement error's length in a few directions, and the stage returns the point that
succeeded most often, so that a success seen at one placement only does not displace the
robot's own insertion.

Each stage has its own trial store (``optimization/ID/stage1``, ``stage1-confirm``,
``stage2``, ``stage2-confirm``, ``push``, ``confirm``: ``CHAIN``), so a killed optimization
resumes in the stage it was in, and finished stages are not run again.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from assemblylearn.errors import OptimizationError
from assemblylearn.evaluation.confirmation import (
    CONFIRM,
    REPEAT,
    confirm_shifts,
    confirm_store,
    confirmation_points,
    confirmation_space,
    insertion_candidates,
    push_candidates,
    returned_push,
    shifted_objective,
)
from assemblylearn.evaluation.execute import search_config
from assemblylearn.evaluation.optimization_summary import OptimizationSummary, summarize
from assemblylearn.evaluation.priors import (
    lent,
    lent_point,
    nominal_point,
    push_reference,
    transferable,
    twin_first,
    twin_points,
)
from assemblylearn.optimization.config import STAGES, OptimizationConfig, config_digest
from assemblylearn.optimization.costs import EZ_FAILURE, insertion_cost, pushing_cost
from assemblylearn.optimization.engine import Engine, FixedEngine, derived_seed
from assemblylearn.optimization.engines import make_engine
from assemblylearn.optimization.loop import LoopProgress, OptimizationResult, Propose, run_optimization
from assemblylearn.optimization.recentre import stage1_recentring
from assemblylearn.optimization.recommend import confirmed, recommend
from assemblylearn.optimization.space import (
    ROTATIONAL_STIFFNESS,
    SEARCH_PREFIX,
    SHARED_STIFFNESS,
    TRANSLATIONAL_STIFFNESS,
    SearchSpace,
    insertion_stage1_space,
    insertion_stage2_space,
    pushing_space,
    search_values,
    stiffness_from_params,
)
from assemblylearn.optimization.stopping import stop_check
from assemblylearn.optimization.store import StoreHeader, TrialStore, set_aside, supersede
from assemblylearn.optimization.trial import TrialOutcome, outcome_from_record
from assemblylearn.provenance import provenance
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import Scenario
from assemblylearn.scenario.search import SearchParameters
from assemblylearn.seam.cell import TrialCell
from assemblylearn.skill.nominal import NominalSkill
from assemblylearn.skill.skill import Skill, SubtaskParameters, run_skill

# the repetition index of the layout the optimization runs at: the parts as placed for
# autonomous work, with one draw of the per-repetition jitter
OPTIMIZATION_REPETITION = 1_000_000


def optimization_layout(scenario: Scenario, seed: int, subject: int) -> Layout:
    return scenario.execution_layout(seed, subject, OPTIMIZATION_REPETITION)


def sim_trial_cell(scenario: Scenario, seed: int, subject: int) -> TrialCell:
    """The simulated cell a subject optimizes in: its optimization layout."""
    # imported here: the real arm's path runs where MuJoCo is not installed
    from assemblylearn.sim.cells import SimTrialCell

    return SimTrialCell(scenario, optimization_layout(scenario, seed, subject))


class SubjectOptimization:
    """One subject's cell (by default the simulated one at its optimization layout) and
    the objectives, which run on the cell's backend and never name a simulator."""

    def __init__(self, scenario: Scenario, nominal: NominalSkill, *, seed: int, subject: int,
                 cfg: OptimizationConfig, cell: TrialCell | None = None) -> None:
        self.scenario, self.nominal, self.cfg = scenario, nominal, cfg
        self._draw = 0
        self.cell: TrialCell = cell or sim_trial_cell(scenario, seed, subject)
        self.backend = self.cell.backend
        self.k_default = scenario.control.stiffness()
        self.skill = Skill(nominal=nominal, search=search_config(scenario))
        start = self.skill.setpoint("approach")
        self.cell.prepare(start.pos[0], start.quat[0])
        approach = run_skill(self.skill, self.backend, default_stiffness=self.k_default,
                             subtasks=["approach"])
        if not approach[-1].succeeded:
            raise OptimizationError(f"subject {subject}: the nominal approach failed "
                                    f"({approach[-1].reason}); nothing to optimize from")
        self.insert_start = self.cell.checkpoint()
        self.insert_final = nominal["insert"].final_pose  # x, y, z, φ, θ, ψ
        self.push_final = nominal["push"].final_pose

    # --------------------------------------------------------------- parameters
    def insert_parameters(self, params: dict[str, float]) -> SubtaskParameters:
        """The insertion at ``params``: x, y, ψ, and (stage 2) z and stiffness; with a search,
        its parameters (``search_*``, stage 1's; the search's defaults for those absent)."""
        xf = self.insert_final
        search = None
        if self.skill.searches:
            assert self.skill.search is not None
            base = self.skill.search.defaults.to_dict()
            given = {k[len(SEARCH_PREFIX):]: v for k, v in search_values(params).items()}
            search = SearchParameters.from_dict({**base, **given})
        return SubtaskParameters(
            dx_m=params["x_m"] - xf[0], dy_m=params["y_m"] - xf[1],
            dpsi_rad=params.get("psi_rad", xf[5]) - xf[5],
            dz_final_m=params.get("z_m", xf[2]) - xf[2],
            stiffness=_six(stiffness_from_params(params, self.k_default)), search=search)

    def search_nominal(self) -> dict[str, float]:
        """The search's default parameters under stage 1's names ({} without a search)."""
        if not self.skill.searches:
            return {}
        assert self.skill.search is not None
        return {SEARCH_PREFIX + k: v for k, v in self.skill.search.defaults.to_dict().items()}

    def push_parameters(self, params: dict[str, float], insert_best: dict[str, float]
                        ) -> SubtaskParameters:
        """The push at stage 2's x, y, ψ and stiffness, with its own depth, K_z and α; its
        force where blocked bounded if ``PushConfig.blocked_force_fraction`` asks, except
        for the nominal push (the robot's own, run as it was taught)."""
        pf = self.push_final
        k = stiffness_from_params(insert_best, self.k_default)
        k[2] = params["k_z_n_per_m"]
        own = {n: params[n] for n in ("z_m", "k_z_n_per_m", "alpha_rad")} == self.push_nominal()
        frac = None if own else self.cfg.push.blocked_force_fraction
        return SubtaskParameters(
            dx_m=insert_best["x_m"] - pf[0], dy_m=insert_best["y_m"] - pf[1],
            # turned to the insertion's ψ (its learned one where ψ is not tuned)
            dpsi_rad=insert_best.get("psi_rad", self.insert_final[5]) - pf[5],
            dz_final_m=params["z_m"] - pf[2],
            stiffness=_six(k),
            wiggle_amplitude_rad=params["alpha_rad"],
            wiggle_omega_rad_s=self.cfg.push.omega_rad_per_s,
            max_pressing_force_n=None if frac is None else frac * self.scenario.monitors.safety_force_n)

    # --------------------------------------------------------------- objectives
    def redraw(self, draw: int) -> None:
        """The next trial is the ``draw``-th new attempt of one the simulator's own trouble
        ended (0: a first attempt); the cell draws anew for it (``TrialCell.redraw``)."""
        self._draw = draw

    def insert_objective(self, params: dict[str, float]) -> TrialOutcome:
        self.cell.restore(self.insert_start)
        if self._draw:
            self.cell.redraw(params, self._draw)
        skill = self.skill.with_parameters("insert", self.insert_parameters(params))
        rec = run_skill(skill, self.backend, default_stiffness=self.k_default,
                        subtasks=["insert"])[-1]
        return outcome_from_record(rec, lambda r: insertion_cost(
            r, self.cfg.insertion_cost, home_z_m=float(self.insert_final[2])))

    def push_start(self, insert_best: dict[str, float], draw: int = 0) -> tuple[object, str]:
        """The state after the best insertion, where every pushing trial starts, and ""
        or the failure that insertion's cost saw (a safety stop, e_z over the threshold; the
        simulator's verdict is not read). ``draw``: the cell's draw the best insertion was
        scored under (its attempts abandoned before it), so that it runs as it was scored."""
        self.cell.restore(self.insert_start)
        if draw:
            self.cell.redraw(insert_best, draw)
        skill = self.skill.with_parameters("insert", self.insert_parameters(insert_best))
        rec = run_skill(skill, self.backend, default_stiffness=self.k_default,
                        subtasks=["insert"])[-1]
        cost = insertion_cost(rec, self.cfg.insertion_cost, home_z_m=float(self.insert_final[2]))
        if cost.failure == EZ_FAILURE:
            return self.cell.checkpoint(), f"{EZ_FAILURE} at t={cost.failure_time_s:.3f} s"
        # a failure of the robot's own (safety stop, instability, timeout) is its reason
        return self.cell.checkpoint(), rec.reason if cost.failure else ""

    def push_objective(self, start: object, insert_best: dict[str, float]
                       ) -> Callable[[dict[str, float]], TrialOutcome]:
        def objective(params: dict[str, float]) -> TrialOutcome:
            self.cell.restore(start)
            self.cell.before_push(params)
            if self._draw:
                self.cell.redraw(params, self._draw)
            skill = self.skill.with_parameters("push", self.push_parameters(params, insert_best))
            rec = run_skill(skill, self.backend, default_stiffness=self.k_default,
                            subtasks=["push"])[-1]
            return outcome_from_record(rec, lambda r: pushing_cost(
                r, self.cfg.push_cost, home_z_m=float(self.push_final[2])))

        return objective

    def twin_runs(self, twin: Mapping[str, SubtaskParameters] | None, stage: str,
                  space: SearchSpace, first: dict[str, float],
                  insert_best: Mapping[str, float] | None = None) -> list[dict[str, float]]:
        """The twin's optimized skill as a point of ``stage`` (``priors.twin_points``), run
        ``StopConfig.prior_runs`` times before the nominal point ``first``."""
        point = twin_points(twin, stage, insert_final=self.insert_final,
                            push_final=self.push_final, k_default=self.k_default, insert_best=insert_best,
                            bounded=self.cfg.push.blocked_force_fraction is not None)
        return twin_first(space, first, point, runs=self.cfg.stop.prior_runs or 1)

    # --------------------------------------------------------------- nominal points
    def nominal_stiffness_params(self) -> dict[str, float]:
        """The controller's stiffness under the names of stage 2's space (both modes)."""
        k = self.k_default
        out = {n: float(k[i]) for i, n in enumerate(TRANSLATIONAL_STIFFNESS + ROTATIONAL_STIFFNESS)}
        out[SHARED_STIFFNESS[0]] = float(k[0])
        out[SHARED_STIFFNESS[1]] = float(k[3])
        return out

    def push_nominal(self) -> dict[str, float]:
        """The nominal push's depth, K_z and α (before they are brought into the box)."""
        return {"z_m": float(self.push_final[2]), "k_z_n_per_m": float(self.k_default[2]),
                "alpha_rad": 0.0}


def stage_seed(cfg: OptimizationConfig, subject: int, stage: str) -> int:
    """The seed of ``stage``'s engine and ranking for ``subject`` (its store keeps it)."""
    return derived_seed(cfg.seed, subject, STAGES.index(stage))


def _run_stage(stage: str, space: SearchSpace, objective: Callable[[dict[str, float]], TrialOutcome],
               cfg: OptimizationConfig, directory: Path, budget: int, *, resume: bool,
               subject: int, progress: Callable[[str, LoopProgress], None] | None,
               initial: list[dict[str, float]], superseded: dict[str, str],
               start: Mapping[str, object] | None = None,
               made_by: dict[str, object] | None = None,
               redraw: Callable[[int], None] | None = None,
               nominal_index: int = 0, confirms: str | None = None,
               identity: Mapping[str, object] | None = None,
               propose: Propose | None = None) -> OptimizationResult:
    """One stage: ``initial`` (the nominal point; the confirmation's re-runs) first, then
    the engine's suggestions, up to ``budget``; ``best`` is the trial the stage returns.

    start: what the stage's trials depend on beyond their space (the push: the insertion it
        starts from and takes x, y, ψ and stiffness from); part of the store's identity.
    made_by: the provenance a new store's header records (not part of its identity).
    redraw: the cell's new draw for a trial run again (``run_optimization``).
    nominal_index: which of ``initial`` is the nominal point (a twin's point may run first).
    confirms: the stage whose candidates this store re-runs (``initial`` alone, no search);
        identity: what else its trials depend on (an insertion's shifts).
    propose: the next trial from the finished ones, before the engine (re-centring)."""
    if confirms is not None:
        offset = 0 if confirms == "push" else 1 + STAGES.index(confirms)
        seed = derived_seed(cfg.seed, subject, len(STAGES) + offset)
        digest = config_digest({confirms: cfg.stage_digest(confirms), "points": initial,
                                "start": start} | dict(identity or {}))
        engine: Engine = FixedEngine(space, seed=seed, initial=initial)
    else:
        seed = stage_seed(cfg, subject, stage)
        digest = config_digest({"stage": cfg.stage_digest(stage), "initial": initial}
                               | ({} if start is None else {"start": start}))
        engine = make_engine(cfg.optimizer, space, seed=seed,
                             options=cfg.engine_options(stage=stage), initial=initial)
    header = StoreHeader(optimizer=engine.name, seed=seed, space=space, config_hash=digest,
                         label=f"subject {subject}, {stage}, {cfg.optimizer} with seed {cfg.seed}",
                         provenance=made_by, nominal_trial=nominal_index)
    if resume and stage != "stage1":
        supersede(directory / stage, header, superseded)
    with TrialStore.open(directory / stage, header, resume=resume,
                         keep_records=cfg.keep_records) as store:
        stop = None if confirms is not None else stop_check(
            cfg.stop, space, cfg.recommend, seed=seed, n_design=engine.n_design,
            n_prior=nominal_index)
        result = run_optimization(space, objective, engine, store, budget,
                                  progress=None if progress is None
                                  else (lambda p: progress(stage, p)), redraw=redraw,
                                  stop=stop, propose=propose)
    picked = recommend(result.trials, space, cfg.recommend, seed=seed, nominal=nominal_index)
    return dataclasses.replace(result, best=picked)


def _confirm_insertion(stage: str, space: SearchSpace, result: OptimizationResult,
                       objective: Callable[[dict[str, float]], TrialOutcome],
                       cfg: OptimizationConfig, directory: Path, *, nominal_index: int,
                       subject: int, resume: bool,
                       progress: Callable[[str, LoopProgress], None] | None,
                       superseded: dict[str, str], made_by: dict[str, object],
                       redraw: Callable[[int], None], start: Mapping[str, object] | None
                       ) -> tuple[OptimizationResult, OptimizationResult | None]:
    """An insertion stage's confirmation (``InsertionConfirmConfig``): its result with the
    point that succeeded most often returned, and the re-runs' result (None where nothing
    was confirmed; a store left from an earlier run is set aside)."""
    section = cfg.insertion_stage(stage)
    _, n_cand, n_runs = section.confirm_plan(section.budget)
    store = confirm_store(stage)
    seed = stage_seed(cfg, subject, stage)
    candidates = insertion_candidates(result.trials, space, cfg.recommend, seed=seed,
                                      n=n_cand, nominal=nominal_index) if n_cand else []
    if not candidates or not n_runs:
        set_aside(directory / store, superseded)
        return result, None
    shifts = confirm_shifts(n_runs, section.confirm_shift_m, seed)
    points = confirmation_points(candidates, n_runs)
    conf = _run_stage(store, confirmation_space(space, n_runs), shifted_objective(objective, shifts),
                      cfg, directory, len(points), resume=resume, subject=subject,
                      progress=progress, initial=points, superseded=superseded, start=start,
                      made_by=made_by, redraw=redraw, confirms=stage,
                      identity={"shifts_m": shifts})
    pick = confirmed(candidates, conf.trials, label=REPEAT)
    return dataclasses.replace(result, best=pick), dataclasses.replace(conf, best=None)


def optimize_subject(scenario: Scenario, nominal: NominalSkill, *, seed: int, subject: int,
                     cfg: OptimizationConfig, directory: str | Path, resume: bool = False,
                     progress: Callable[[str, LoopProgress], None] | None = None,
                     cell: TrialCell | None = None,
                     prior: Mapping[str, Mapping[str, float]] | None = None,
                     twin: Mapping[str, SubtaskParameters] | None = None
                     ) -> OptimizationSummary:
    """Run the three optimizations and the push's confirmation; returns per stage the
    trials' costs and the trial it returns (the robot's successes ranked by
    ``cfg.recommend``; the push: its most often confirmed candidate), and the optimized
    parameters per subtask (``insert``, ``push``).

    prior: what other subjects of the cell found that transfers (``transferable``, under
        ``TRANSFERABLE``'s names): stage 2 and the push run it as their second trial,
        right after the nominal point, with this subject's own x, y, ψ and depth.
    twin: the optimized parameters of the same subject's skill on its simulated twin
        (``insert``, ``push``: offsets from the learned skill, stiffness, wiggle): each
        stage runs them first, before its nominal point (``twin_points``); a stage that
        sees no success still returns its nominal point."""
    directory = Path(directory)
    opt = SubjectOptimization(scenario, nominal, seed=seed, subject=subject, cfg=cfg, cell=cell)
    made_by = provenance(scenario)
    xf = opt.insert_final
    results: dict[str, OptimizationResult] = {}
    moved: dict[str, list[str]] = {}
    superseded: dict[str, str] = {}
    # a round part's turn changes nothing: no ψ in the insertion's spaces
    turns = scenario.insertion is None or "psi" in scenario.insertion.tuned
    s1 = insertion_stage1_space(x_m=xf[0], y_m=xf[1], psi_rad=xf[5] if turns else None,
                                cfg=cfg.stage1, search=opt.skill.searches)
    first1, moved["stage1"] = nominal_point(s1, {"x_m": xf[0], "y_m": xf[1], "psi_rad": xf[5],
                                                 **opt.search_nominal()})
    twin1 = opt.twin_runs(twin, "stage1", s1, first1)
    results["stage1"] = _run_stage("stage1", s1, opt.insert_objective, cfg, directory,
                                   cfg.stage1.confirm_plan(cfg.stage1.budget)[0],
                                   resume=resume, subject=subject,
                                   progress=progress, initial=twin1 + [first1],
                                   superseded=superseded, made_by=made_by, redraw=opt.redraw,
                                   nominal_index=len(twin1),
                                   propose=stage1_recentring(s1, cfg, opt.skill.searches))
    results["stage1"], conf1 = _confirm_insertion(
        "stage1", s1, results["stage1"], opt.insert_objective, cfg, directory,
        nominal_index=len(twin1), subject=subject, resume=resume, progress=progress,
        superseded=superseded, made_by=made_by, redraw=opt.redraw, start=None)
    if conf1 is not None:
        results[confirm_store("stage1")] = conf1
    best1 = _best(results["stage1"], "stage1")
    s2 = insertion_stage2_space(x_m=best1["x_m"], y_m=best1["y_m"], psi_rad=best1.get("psi_rad"),
                                z_f_m=xf[2], cfg=cfg.stage2)
    first2, moved["stage2"] = nominal_point(s2, {**best1, "z_m": float(xf[2]),
                                                 **opt.nominal_stiffness_params()})
    twin2 = opt.twin_runs(twin, "stage2", s2, first2, best1)
    initial2 = twin2 + [first2] + lent_point(s2, first2, lent(prior, "stage2"))
    # stage 2 keeps the search stage 1 chose (a store made without one differs in space)
    searched = search_values(best1)
    objective2 = lambda p: opt.insert_objective({**searched, **p})  # noqa: E731
    start2 = {"search": searched} if searched else None
    results["stage2"] = _run_stage("stage2", s2, objective2, cfg, directory,
                                   cfg.stage2.confirm_plan(cfg.stage2.budget)[0],
                                   resume=resume, subject=subject, progress=progress,
                                   initial=initial2, superseded=superseded, made_by=made_by,
                                   start=start2, redraw=opt.redraw, nominal_index=len(twin2))
    results["stage2"], conf2 = _confirm_insertion(
        "stage2", s2, results["stage2"], objective2, cfg, directory,
        nominal_index=len(twin2), subject=subject, resume=resume, progress=progress,
        superseded=superseded, made_by=made_by, redraw=opt.redraw, start=start2)
    if conf2 is not None:
        results[confirm_store("stage2")] = conf2
    best2 = {**searched, **_best(results["stage2"], "stage2")}
    r2 = results["stage2"]
    draw2 = 0 if r2.best is None else len(r2.abandoned.get(r2.best.index, []))
    start, insert_failure = opt.push_start(best2, draw2)
    if insert_failure:
        # the robot saw its best insertion fail: it would not go on to push (stores of an
        # earlier run's push are set aside, so that nothing reads them as this run's)
        for stage in ("push", CONFIRM):
            set_aside(directory / stage, superseded)
        return summarize(results, {"insert": opt.insert_parameters(best2)},
                         skipped={"push": f"the best insertion failed: {insert_failure}"},
                         moved=moved, superseded=superseded, directory=directory,
                         lends={},  # an insertion the robot saw fail lends nothing
                         keep_records=opt.cfg.keep_records, return_s=opt.cell.return_time_s,
                         layout=opt.cell.layout)
    # The paper gives the pushing depth range both as [z_opt − 20 mm, z_opt] (z_opt the
    # insertion's optimum) and as "exploiting x_f#3 selected by the HMM". Here the
    # insertion stops 10 mm onto a 30 mm shaft, so z_opt − 20 mm is the seat itself and
    # the push could never press; the range is taken below the push's learned final pose.
    s3 = pushing_space(z_opt_m=float(opt.push_final[2]), cfg=cfg.push)
    first3, moved["push"] = nominal_point(s3, opt.push_nominal())
    lent3 = lent(prior, "push")
    if "z_offset_m" in lent3:  # the depth below this subject's own learned push
        lent3["z_m"] = float(opt.push_final[2]) + lent3.pop("z_offset_m")
    twin3 = opt.twin_runs(twin, "push", s3, first3)
    initial3 = twin3 + [first3] + lent_point(s3, first3, lent3)
    reference = push_reference(opt.push_nominal(), s3)
    n_search, n_cand, n_runs = cfg.push.confirm_plan(reference=reference is not None)
    objective3 = opt.push_objective(start, best2)
    results["push"] = _run_stage("push", s3, objective3, cfg, directory, n_search,
                                 resume=resume, subject=subject, progress=progress,
                                 initial=initial3, superseded=superseded, start=best2,
                                 made_by=made_by, redraw=opt.redraw, nominal_index=len(twin3))
    push_seed = stage_seed(cfg, subject, "push")
    candidates = push_candidates(results["push"].trials, s3, cfg.recommend, seed=push_seed,
                                 n=n_cand)
    pushed = any(not t.penalized for t in results["push"].trials)  # a push succeeded
    kept: dict[str, str] = {}
    push_best = results["push"].best
    if push_best is None:
        raise OptimizationError("push: no finished trial")
    pick = None
    if candidates and n_runs:
        points = confirmation_points(candidates, n_runs, reference)
        conf = _run_stage(CONFIRM, confirmation_space(s3, n_runs, reference), objective3, cfg,
                          directory, len(points), resume=resume, subject=subject,
                          progress=progress, initial=points, superseded=superseded,
                          start=best2, made_by=made_by, redraw=opt.redraw, confirms="push")
        pick = confirmed(candidates, conf.trials, label=REPEAT, reference=reference)
        results[CONFIRM] = dataclasses.replace(conf, best=pick if pick is not None
                                               and pick.params == reference else None)
    else:
        set_aside(directory / CONFIRM, superseded)
    best3, why = returned_push(push_best, pick, reference)
    if why:
        # the nominal push: the confirmation returns it (one of its runs) or, where no push
        # succeeded, nothing does; the push's search returns none
        kept["push"] = why if pick is None else (
            f"{why} of its {n_runs} runs than the best candidate of its {1 + n_runs}")
        results["push"] = dataclasses.replace(results["push"], best=None)
    elif pick is not None:
        results["push"] = dataclasses.replace(results["push"], best=pick)
    # what transfers, only from returned trials the robot saw succeed
    lends = transferable(best2 if r2.best is not None and not r2.best.penalized else {},
                         None if "push" in kept or not pushed else best3,
                         push_final_z_m=float(opt.push_final[2]))
    return summarize(results, {"insert": opt.insert_parameters(best2),
                               "push": opt.push_parameters(best3, best2)}, skipped={},
                     moved=moved, superseded=superseded, directory=directory, kept=kept,
                     lends=lends, keep_records=opt.cfg.keep_records,
                     return_s=opt.cell.return_time_s, layout=opt.cell.layout)


def _best(result: OptimizationResult, stage: str) -> dict[str, float]:
    if result.best is None:
        raise OptimizationError(f"{stage}: no finished trial")
    return dict(result.best.params)


def _six(k: np.ndarray) -> tuple[float, float, float, float, float, float]:
    a = [float(v) for v in k]
    return (a[0], a[1], a[2], a[3], a[4], a[5])
