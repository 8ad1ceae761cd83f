"""The paper's experiment as a campaign: per subject, teach → learn → execute (HMM) →
optimize → execute (HMM+BO), every artefact in one run directory.

One subject is one task. Each of its steps is skipped when its output is already in the
run directory (demonstrations, skill, executions; the optimization resumes from its
trial stores), and a finished subject leaves ``subjects/ID.json``, so a killed campaign
resumes without recomputing finished work. Subjects run in parallel on the ``local``
executor (a process per core, BLAS and torch threads pinned to 1).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from assemblylearn.config import from_mapping, require
from assemblylearn.demos.storage import read_demonstrations, write_demonstrations
from assemblylearn.errors import RecordError
from assemblylearn.evaluation.curve import checkpoints, success_curve
from assemblylearn.evaluation.execute import execute_skill, search_config
from assemblylearn.evaluation.executors import PREPARE, RUN, run_on_pool, run_on_ray
from assemblylearn.evaluation.optimize_skill import optimize_subject, sim_trial_cell
from assemblylearn.evaluation.priors import lenders, lending
from assemblylearn.evaluation.report import write_report
from assemblylearn.evaluation.results import (
    CampaignSummary,
    ExecutionResult,
    SubjectResult,
    SuccessCurve,
    add_failure_examples,
)
from assemblylearn.evaluation.rundir import RunDir
from assemblylearn.evaluation.stage_figure import stage_figure
from assemblylearn.evaluation.synth import subject_id, synthesize_subject
from assemblylearn.optimization.config import OPTIMIZERS, OptimizationConfig
from assemblylearn.scenario.loader import Scenario, load_scenario
from assemblylearn.scenario.search import SearchConfig
from assemblylearn.sim.cells import SimCell
from assemblylearn.sim.teacher import TeacherConfig
from assemblylearn.skill.nominal import NominalSkill, load_nominal_skill, save_nominal_skill
from assemblylearn.skill.optimized import save_optimized_parameters
from assemblylearn.skill.skill import Skill


@dataclass(frozen=True, kw_only=True)
class CampaignConfig:
    """What a campaign runs; ``quick()`` is the reduced one the README's main job uses."""

    scenario: str = "paper"
    subjects: int = 15
    reps: int = 10
    seed: int = 0
    per_subtask: int = 5
    # trials of stage 1, stage 2, pushing; None: the scenario's [optimization] budgets
    # (``resolved``), as ``optimize`` takes them
    budgets: tuple[int, int, int] | None = None
    optimizer: str = "bo"
    # which trials keep their full record (OptimizationConfig.keep_records); None: the
    # scenario's
    keep_records: str | None = None
    # the report's videos: one repetition per method of the worst subject, rendered
    videos: bool = False
    # optimizers whose success-versus-trials curve is measured (``optimizer`` among them
    # re-uses the HMM+BO optimization; the others run their own into optimization-NAME/)
    optimizers: tuple[str, ...] = ()
    curve_points_per_stage: int = 3
    # subjects lend what transfers (``lending``): 0 off; else the subjects run in waves of
    # this many, and each starts from what the subjects of the waves before it found
    lend_wave: int = 0

    def __post_init__(self) -> None:
        for name in (self.optimizer, *self.optimizers):
            require(name in OPTIMIZERS,
                    f"optimizer: unknown optimizer {name!r}, expected one of {list(OPTIMIZERS)}")
        require(len(set(self.optimizers)) == len(self.optimizers),
                f"optimizers: each optimizer once, got {list(self.optimizers)}")
        require(self.curve_points_per_stage >= 1,
                f"curve_points_per_stage must be >= 1, got {self.curve_points_per_stage}")
        require(self.subjects >= 1, f"subjects must be >= 1, got {self.subjects}")
        require(isinstance(self.lend_wave, int) and self.lend_wave >= 0,
                f"lend_wave must be a whole number >= 0 (0: subjects lend nothing), got "
                f"{self.lend_wave!r}")
        require(self.reps >= 1, f"reps must be >= 1, got {self.reps}")
        require(self.per_subtask >= 2, f"per_subtask must be >= 2, got {self.per_subtask}")
        require(self.budgets is None or all(b >= 1 for b in self.budgets),
                f"budgets must be >= 1, got {self.budgets}")
        require(self.keep_records in (None, "all", "returned", "none"),
                f"keep_records must be 'all', 'returned' or 'none', got {self.keep_records!r}")

    @property
    def stage_budgets(self) -> tuple[int, int, int]:
        """The budgets of a resolved config (``resolved``)."""
        if self.budgets is None:
            raise ValueError("the campaign's budgets are the scenario's: resolve the config first")
        return self.budgets

    def resolved(self, sc: Scenario) -> CampaignConfig:
        """This config with the scenario's [optimization] budgets where none were given."""
        if self.budgets is not None:
            return self
        ocfg = from_mapping(OptimizationConfig, sc.optimization,
                            source=f"scenario {self.scenario!r} [optimization]")
        return dataclasses.replace(self, budgets=ocfg.budgets)

    @classmethod
    def quick(cls, **overrides: Any) -> CampaignConfig:
        base: dict[str, Any] = {"subjects": 3, "reps": 3, "per_subtask": 3, "budgets": (16, 8, 6)}
        base.update(overrides)
        return cls(**base)


def _pin_threads() -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def _json_load(path: Path) -> dict[str, Any] | None:
    try:
        data: dict[str, Any] = json.loads(path.read_text())
        return data
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def _json_dump(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True))
    os.replace(tmp, path)


def run_subject(root: str, cfg: CampaignConfig, index: int) -> SubjectResult:
    """Everything for subject ``index``; each finished step is reused on a rerun."""
    _pin_threads()
    rd = RunDir(Path(root))
    cfg = cfg.resolved(load_scenario(cfg.scenario))
    sid = subject_id(index)
    path = rd.root / "subjects" / f"{sid}.json"
    done = _json_load(path)
    if done is None or done.get("reps") != cfg.reps:
        results = _teach_learn_optimize(rd, cfg, index)
        _json_dump(path, results.to_json())
    else:
        results = dataclasses.replace(SubjectResult.from_json(done, source=str(path)),
                                      recomputed=False)
    if cfg.optimizers:
        results = dataclasses.replace(results, curves={
            name: _curve(rd, cfg, index, name, results) for name in cfg.optimizers})
    return results


def _optimization_config(sc: Scenario, cfg: CampaignConfig, optimizer: str) -> Any:
    """The scenario's [optimization] settings with the campaign's optimizer, seed, budgets."""
    base = from_mapping(OptimizationConfig, {**sc.optimization, "optimizer": optimizer,
                                             "seed": cfg.seed},
                        source=f"scenario {cfg.scenario!r} [optimization]")
    if cfg.keep_records is not None:
        base = dataclasses.replace(base, keep_records=cfg.keep_records)
    return base.with_budgets(*cfg.stage_budgets)


def prepare_subject(root: str, cfg: CampaignConfig, index: int) -> None:
    """What subject ``index`` needs before it optimizes, which borrows nothing: its
    demonstrations, nominal skill and the nominal skill's executions, each kept where
    ``run_subject`` reuses it (and the steps' times in ``execution/ID/prepared.json``).
    A campaign that lends runs these while the wave before the subject's finishes."""
    _pin_threads()
    rd = RunDir(Path(root))
    cfg = cfg.resolved(load_scenario(cfg.scenario))
    sid = subject_id(index)
    done = _json_load(rd.root / "subjects" / f"{sid}.json")
    if done is not None and done.get("reps") == cfg.reps:
        return
    sc = load_scenario(cfg.scenario)
    *_, steps = _prepare(rd, cfg, index, sc, SimCell(sc, seed=cfg.seed, subject=index),
                         _search(sc))
    _json_dump(rd.execution(sid) / PREPARED, {"step_wall_s": steps})


PREPARED = "prepared.json"


def _search(sc: Scenario) -> SearchConfig | None:
    """The subject's search by touch (the task's own numbers), or None without one."""
    return search_config(sc) if sc.search.enabled else None


def _prepare(rd: RunDir, cfg: CampaignConfig, index: int, sc: Scenario, cell: SimCell,
             search: SearchConfig | None
             ) -> tuple[NominalSkill, ExecutionResult, ExecutionResult | None, dict[str, float]]:
    """Subject ``index``'s demonstrations, nominal skill and its executions (HMM, and
    HMM+search with a search), each reused where it was made before; and each step's
    wall time [s] (a reused step: its time when it was made, where that was kept)."""
    from assemblylearn.learning.learner import learn_skill
    from assemblylearn.learning.plot import plot_learning

    steps: dict[str, float] = {}
    clock = [time.perf_counter()]

    def lap(step: str) -> None:
        now = time.perf_counter()
        steps[step] = now - clock[0]
        clock[0] = now

    sid = subject_id(index)
    demos_path = rd.demos(sid)
    # what is there is used, whoever made it (the simulated teacher, an import, a recording):
    # a file that does not read is the user's to look at, never silently made anew
    if demos_path.exists():
        demos = read_demonstrations(demos_path)
    else:
        demos = synthesize_subject(sc, index, seed=cfg.seed, per_subtask=cfg.per_subtask,
                                   cfg=TeacherConfig())
        write_demonstrations(demos_path, demos)
    lap("demonstrations")
    fig3 = rd.report() / f"fig3-subject-{sid}.png"
    if rd.skill(sid).exists():
        nominal = load_nominal_skill(rd.skill(sid))
        if index == 0 and not fig3.exists():  # lost (a full disk): learning is deterministic
            plot_learning(learn_skill(demos), fig3)
    else:
        learning = learn_skill(demos)
        save_nominal_skill(learning.skill, rd.skill(sid))
        nominal = learning.skill
        if index == 0:
            plot_learning(learning, fig3)
    lap("learning")
    hmm = _execution(rd.execution(sid) / "nominal.json", cfg.reps,
                     lambda: execute_skill(sc, Skill(nominal=nominal), seed=cfg.seed,
                                           subject=index, reps=cfg.reps, cell=cell))
    lap("hmm_execution")
    hmm_search = None
    if search is not None:  # the nominal skill with the search by touch: HMM+search
        hmm_search = _execution(
            rd.execution(sid) / "nominal-search.json", cfg.reps,
            lambda: execute_skill(sc, Skill(nominal=nominal, search=search), seed=cfg.seed,
                                  subject=index, reps=cfg.reps, cell=cell))
        lap("hmm_search_execution")
    return nominal, hmm, hmm_search, steps


def _teach_learn_optimize(rd: RunDir, cfg: CampaignConfig, index: int) -> SubjectResult:
    wall0 = time.perf_counter()
    sid = subject_id(index)
    sc = load_scenario(cfg.scenario)
    cell = SimCell(sc, seed=cfg.seed, subject=index)  # the subject's executions
    search = _search(sc)
    nominal, hmm, hmm_search, steps = _prepare(rd, cfg, index, sc, cell, search)
    # steps made ahead (prepare_subject) count with the time they took then
    made = _json_load(rd.execution(sid) / PREPARED)
    ahead = {k: float(v) for k, v in (made or {}).get("step_wall_s", {}).items()}
    wall0 += sum(steps.get(k, 0.0) for k in ahead) - sum(ahead.values())
    steps.update(ahead)
    clock = [time.perf_counter()]

    def lap(step: str) -> None:
        now = time.perf_counter()
        steps[step] = now - clock[0]
        clock[0] = now

    ocfg = _optimization_config(sc, cfg, cfg.optimizer)
    prior = lending([rd.root / "subjects" / f"{subject_id(j)}.json"
                     for j in lenders(index, cfg.lend_wave)], sid)
    opt = optimize_subject(sc, nominal, seed=cfg.seed, subject=index, cfg=ocfg,
                           directory=rd.optimization(sid), resume=True,
                           cell=sim_trial_cell(sc, cfg.seed, index), prior=prior)
    save_optimized_parameters(rd.skill(sid), opt.parameters,
                              {"optimizer": cfg.optimizer, "budgets": list(cfg.stage_budgets)})
    stage_figure(opt, rd.optimization(sid) / "costs.png", title=f"subject {sid}")
    lap("optimization")
    bo = _execution(rd.execution(sid) / "optimized.json", cfg.reps,
                    lambda: execute_skill(sc, Skill(nominal=nominal, parameters=opt.parameters,
                                                    search=search),
                                          seed=cfg.seed, subject=index, reps=cfg.reps,
                                          cell=cell))
    lap("hmm_bo_execution")
    times = {} if hmm_search is None else {"hmm_search": hmm_search.search_times_s,
                                           "hmm_bo": bo.search_times_s}
    return SubjectResult(
        subject=sid, reps=cfg.reps, hmm_successes=hmm.successes, hmm_bo_successes=bo.successes,
        trials=opt.trials, hmm_failure_reasons=hmm.failure_reasons,
        hmm_bo_failure_reasons=bo.failure_reasons,
        stage_values={s: v.values for s, v in opt.stages.items()},
        stage_penalized={s: v.penalized for s, v in opt.stages.items()},
        stage_statuses={s: v.statuses for s, v in opt.stages.items()},
        abandoned_trials={s: v.abandoned for s, v in opt.stages.items() if v.abandoned},
        stage_stops={s: v.stopped for s, v in opt.stages.items() if v.stopped},
        robot_time_s=opt.robot_time_s,
        skipped=opt.skipped, sim_time_s=hmm.sim_time_s + bo.sim_time_s
        + (hmm_search.sim_time_s if hmm_search else 0.0),
        wall_time_s=time.perf_counter() - wall0, step_wall_s=steps, recomputed=True,
        hmm_search_successes=None if hmm_search is None else hmm_search.successes,
        hmm_search_failure_reasons={} if hmm_search is None else hmm_search.failure_reasons,
        search_time_s=times, failure_examples=_examples(hmm=hmm, hmm_search=hmm_search, hmm_bo=bo),
        lends=opt.lends, prior=prior)


def _examples(**executions: ExecutionResult | None) -> dict[str, list[str]]:
    """Per method and failure key (``METHOD/SUBTASK: KIND``), the words of a few failures."""
    out: dict[str, list[str]] = {}
    for method, e in executions.items():
        if e is not None:
            add_failure_examples(out, {f"{method}/{k}": v for k, v in e.failure_examples.items()})
    return out


def _execution(path: Path, reps: int, run: Callable[[], ExecutionResult]) -> ExecutionResult:
    """The execution cached at ``path`` if it has ``reps`` repetitions, else ``run()``'s."""
    cached = _json_load(path)
    if cached is not None and cached.get("reps") == reps:
        return ExecutionResult.from_json(cached, source=str(path))
    result = run()
    _json_dump(path, result.to_json())
    return result


def _curve(rd: RunDir, cfg: CampaignConfig, index: int, optimizer: str,
           results: SubjectResult) -> SuccessCurve:
    """Subject ``index``'s success-versus-trials curve for ``optimizer`` (kept in
    ``curves/OPTIMIZER/ID.json``); a baseline first runs its own optimization."""
    sid = subject_id(index)
    path = rd.root / "curves" / optimizer / f"{sid}.json"
    points = checkpoints(cfg.stage_budgets, cfg.curve_points_per_stage)
    cached = _json_load(path)
    if cached is not None and cached.get("trials") == points and cached.get("reps") == cfg.reps:
        return SuccessCurve.from_json(cached, source=str(path))
    wall0 = time.perf_counter()
    sc = load_scenario(cfg.scenario)
    nominal = load_nominal_skill(rd.skill(sid))
    ocfg = _optimization_config(sc, cfg, optimizer)
    known = {0: results.hmm_successes if results.hmm_search_successes is None
             else results.hmm_search_successes}
    if optimizer == cfg.optimizer:
        directory = rd.optimization(sid)
        known[results.trials] = results.hmm_bo_successes
    else:
        directory = rd.root / f"optimization-{optimizer}" / sid
        # from the prior the subject's own optimization got (what earlier subjects lent):
        # the optimizers compared from the same start
        optimize_subject(sc, nominal, seed=cfg.seed, subject=index, cfg=ocfg,
                         directory=directory, resume=True, cell=sim_trial_cell(sc, cfg.seed, index),
                         prior=results.prior)
    curve = success_curve(sc, nominal, seed=cfg.seed, subject=index, cfg=ocfg,
                          directory=directory, reps=cfg.reps, points=points, known=known,
                          cell=SimCell(sc, seed=cfg.seed, subject=index),
                          trial_cell=sim_trial_cell(sc, cfg.seed, index))
    curve = dataclasses.replace(curve, subject=sid, wall_time_s=time.perf_counter() - wall0)
    _json_dump(path, curve.to_json())
    return curve


# the tasks the executors run (module-level functions, which a process pool can pickle)
TASKS = {RUN: run_subject, PREPARE: prepare_subject}


def run_campaign(cfg: CampaignConfig, out: str | Path, *, workers: int = 1,
                 executor: str = "local", ray_address: str | None = None,
                 progress: Callable[[SubjectResult], None] | None = None,
                 rerun_changed: bool = False) -> CampaignSummary:
    """Run (or resume) the campaign into ``out``; returns the summary (also in the report).

    executor: ``local`` (a process per worker) or ``ray``; both run the same subject tasks,
    each deterministic in (seed, subject), so both give the same results.
    rerun_changed: a run directory made under other values of the scenario is set aside
        (``RunDir.set_aside``) and the campaign run again; without it, RecordError.
    """
    sc = load_scenario(cfg.scenario)  # fail early on a bad scenario
    cfg = cfg.resolved(sc)
    rd = RunDir(Path(out))
    if rd.info_path.exists():
        try:
            rd.check_scenario(sc)
        except RecordError:
            if not rerun_changed:
                raise
            rd.set_aside()
    recommend = _optimization_config(sc, cfg, cfg.optimizer).recommend
    for name in cfg.optimizers:  # a baseline the scenario cannot take fails now, not at its turn
        _optimization_config(sc, cfg, name)
    rd.write_info({"scenario": cfg.scenario, "seed": cfg.seed, "subjects": cfg.subjects,
                   "per_subtask": cfg.per_subtask, "reps": cfg.reps,
                   "budgets": list(cfg.stage_budgets), "optimizer": cfg.optimizer,
                   "recommend": recommend, "search": sc.search.enabled,
                   "lend_wave": cfg.lend_wave},
                  identity=("scenario", "seed", "per_subtask", "reps", "budgets", "optimizer",
                            "recommend", "search", "lend_wave"), scenario=sc)
    wall0, started = time.perf_counter(), time.time()
    results: list[SubjectResult] = []
    if executor not in ("local", "ray"):
        raise ValueError(f"executor must be 'local' or 'ray', got {executor!r}")
    try:
        if executor == "ray":
            _pin_threads()
            results = run_on_ray(TASKS, str(rd.root), cfg, workers, ray_address, progress)
        elif workers <= 1:
            for i in range(cfg.subjects):
                r = run_subject(str(rd.root), cfg, i)
                results.append(r)
                if progress:
                    progress(r)
        else:
            _pin_threads()
            run_on_pool(TASKS, str(rd.root), cfg, min(workers, cfg.subjects), results,
                        progress)
    except KeyboardInterrupt:
        # what finished is kept (every step writes its results as it goes); the report
        # covers it, and the same command goes on from there
        # a worker may have written its subject's file before its result reached this
        # process: the files on disk are what finished
        results = _finished_on_disk(rd, cfg, results, since=started)
        if results:
            write_report(rd, cfg, results, wall_time_s=time.perf_counter() - wall0)
        raise CampaignInterrupted(finished=len(results), subjects=cfg.subjects,
                                  report=rd.report() / "README.md" if results else None) from None
    results.sort(key=lambda r: r.subject)
    return write_report(rd, cfg, results, wall_time_s=time.perf_counter() - wall0)


def _finished_on_disk(rd: RunDir, cfg: CampaignConfig, results: list[SubjectResult], *,
                      since: float) -> list[SubjectResult]:
    """``results`` and every other subject whose files are complete in ``rd`` (its
    ``subjects/ID.json`` for these reps and, with curves asked for, each optimizer's curve),
    in subject order; one whose file was written after ``since`` (epoch seconds) was
    computed by this run."""
    have = {r.subject: r for r in results}
    points = None
    if cfg.optimizers:
        points = checkpoints(cfg.stage_budgets, cfg.curve_points_per_stage)
    for i in range(cfg.subjects):
        sid = subject_id(i)
        if sid in have:
            continue
        path = rd.root / "subjects" / f"{sid}.json"
        done = _json_load(path)
        if done is None or done.get("reps") != cfg.reps:
            continue
        try:
            r = dataclasses.replace(SubjectResult.from_json(done, source=str(path)),
                                    recomputed=path.stat().st_mtime >= since)
        except (RecordError, OSError):  # not finished as far as this report can tell
            continue
        if cfg.optimizers:
            curves: dict[str, SuccessCurve] = {}
            for name in cfg.optimizers:
                cpath = rd.root / "curves" / name / f"{sid}.json"
                cached = _json_load(cpath)
                if cached is None or cached.get("trials") != points or \
                        cached.get("reps") != cfg.reps:
                    break
                curves[name] = SuccessCurve.from_json(cached, source=str(cpath))
            else:
                r = dataclasses.replace(r, curves=curves)
            if len(curves) != len(cfg.optimizers):
                continue
        have[sid] = r
    return [have[k] for k in sorted(have)]


class CampaignInterrupted(Exception):
    """The campaign was interrupted (SIGINT) after ``finished`` of ``subjects`` subjects."""

    def __init__(self, *, finished: int, subjects: int, report: Path | None) -> None:
        super().__init__(f"interrupted after {finished} of {subjects} subjects")
        self.finished, self.subjects, self.report = finished, subjects, report
