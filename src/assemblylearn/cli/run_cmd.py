"""``assemblylearn optimize``, ``reproduce`` and ``execute``: a subject's optimization,
the paper's whole experiment, and a skill's repetitions in the simulated cell or on an arm."""

from __future__ import annotations

import dataclasses
import json as _json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Annotated, Any, cast

import typer
from rich.progress import BarColumn, Progress, TextColumn
from rich.table import Table

from assemblylearn.cli.common import (
    VIDEO_SUFFIXES,
    BackendName,
    ExecutorName,
    JsonOpt,
    KeepRecords,
    OptimizerName,
    ScenarioOpt,
    SkillName,
    check_out_dir,
    check_output,
    check_subject,
    emit,
    err_console,
    fail,
    guarded,
    out_console,
)
from assemblylearn.config import from_mapping, merged, read_toml_table
from assemblylearn.demos.record import subject_number
from assemblylearn.errors import AssemblyLearnError, ConfigError
from assemblylearn.provenance import describe, resolved_scenario
from assemblylearn.scenario.loader import load_scenario

KeepRecordsOpt = Annotated[KeepRecords | None, typer.Option(
    help="Which optimization trials keep their full 1 kHz record: returned (each stage's "
         "returned trial; the default), all, or none. Every trial's summary and cost terms "
         "stay in its journal.")]


# what makes two scenarios one task: the parts and the taught geometry (the arm, its
# name and its description may differ: a simulated Panda is the twin of a real FR3)
TASK_SECTIONS = ("scene", "tcp_offset_m", "layout", "trial")


def _twin_skill(run: Path, subject: str, ours: dict[str, Any]) -> dict[str, Any]:
    """The optimized parameters of ``subject`` in the twin's run directory ``run``; a clear
    error if it is another task (``TASK_SECTIONS`` of the resolved scenarios differ) or the
    subject was not optimized there."""
    from assemblylearn.evaluation.rundir import RunDir
    from assemblylearn.skill.optimized import load_optimized_parameters

    twin = RunDir(run)
    info = twin.read_info()
    theirs = info.get("scenario_resolved")
    if not isinstance(theirs, dict):
        raise AssemblyLearnError(f"--prior-from {run}: its run.json does not record the "
                                 "resolved scenario (made before it was kept), so it cannot "
                                 "be told to be a run of the same task")
    differ = [k for k in TASK_SECTIONS if theirs.get(k) != ours.get(k)]
    if differ:
        raise AssemblyLearnError(f"--prior-from {run}: a run of another task (scenario "
                                 f"{info.get('scenario')!r}; {', '.join(differ)} differ)")
    if not twin.skill(subject).exists():
        raise AssemblyLearnError(f"--prior-from {run}: no skill of subject {subject} "
                                 f"({twin.skill(subject)} missing)")
    params = load_optimized_parameters(twin.skill(subject))
    if "insert" not in params:
        raise AssemblyLearnError(f"--prior-from {twin.skill(subject)}: no optimized insertion")
    return params


def optimize(
    run: Annotated[Path, typer.Argument(help="The run directory (with skill-ID.h5).")],
    subject: Annotated[str, typer.Option(help="Subject ID, e.g. 00.")],
    budgets: Annotated[str | None, typer.Option(
        help="Trials of stage 1, stage 2, pushing (default: the scenario's, 60,50,30).")] = None,
    keep_records: KeepRecordsOpt = None,
    optimizer: Annotated[OptimizerName | None, typer.Option(
        help="The optimizer (default: the config's, bo).")] = None,
    optimizer_seed: Annotated[int | None, typer.Option(
        help="Seed of the optimizer's suggestions (default: the scenario's [optimization] "
             "seed, 0); the run's own seed (layouts, tooth phases) is run.json's.")] = None,
    config: Annotated[Path | None, typer.Option(
        help="TOML file with an [optimization] table (ranges, gains, engines, budgets); its "
             "keys replace the scenario's, and options given here replace both.")] = None,
    resume: Annotated[bool, typer.Option(help="Continue a killed optimization.")] = False,
    repair: Annotated[bool, typer.Option(
        help="With --resume: first cut a damaged or hand-edited trial journal after its last "
             "sound line (the rest kept beside it) and drop records that are missing or "
             "changed; the trials after the cut run again.")] = False,
    backend: Annotated[BackendName, typer.Option(
        help="sim (the simulated cell) or franka (a real arm at --robot-ip: it moves back to "
             "each subtask's start between trials).")] = BackendName.sim,
    robot_ip: Annotated[str | None, typer.Option(help="The arm's address (--backend franka).")]
    = None,
    prior_from: Annotated[Path | None, typer.Option(
        help="A run directory of the same task on the simulated twin, with this subject "
             "optimized there: each stage runs the twin's optimized skill first, then its "
             "nominal point, and spends the rest of its budget from there.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Optimize insertion (two stages) and pushing by trials on the simulated cell or an arm."""
    from assemblylearn.evaluation.optimize_skill import optimize_subject
    from assemblylearn.evaluation.rundir import RunDir, run_scenario
    from assemblylearn.evaluation.stage_figure import stage_figure
    from assemblylearn.optimization.config import OptimizationConfig
    from assemblylearn.skill.nominal import load_nominal_skill
    from assemblylearn.skill.optimized import save_optimized_parameters

    if backend == "franka" and not robot_ip:
        fail("--backend franka needs --robot-ip")
    rd = RunDir(run)
    triple = None if budgets is None else _budget_triple(budgets)
    check_subject(subject)
    info = rd.read_info()
    sc = run_scenario(rd)
    # the scenario's [optimization] settings, then the config file's over them, then
    # the options given on the command line over both
    table = dict(sc.optimization)
    source = f"scenario {info['scenario']!r} [optimization]"
    if config is not None:
        table = merged(table, read_toml_table(config, "optimization"))
        source = f"{config} [optimization] over {source}"
    base = from_mapping(OptimizationConfig, table, source=source)
    try:
        cfg = dataclasses.replace(base, optimizer=cast(Any, str(optimizer or base.optimizer)),
                                  seed=base.seed if optimizer_seed is None else optimizer_seed)
        if triple is not None:
            cfg = cfg.with_budgets(*triple)
        if keep_records is not None:
            cfg = dataclasses.replace(cfg, keep_records=cast(Any, str(keep_records)))
    except ConfigError as exc:
        raise AssemblyLearnError(f"--budgets/--optimizer/--optimizer-seed: {exc}") from exc
    b1, b2, b3 = cfg.budgets
    optimizer_name, seed = cfg.optimizer, cfg.seed
    if repair:
        if not resume:
            raise AssemblyLearnError("--repair goes with --resume")
        from assemblylearn.optimization.store import HEADER_FILE, TrialStore

        for store_dir in sorted(rd.optimization(subject).glob(f"*/{HEADER_FILE}")):
            for line in TrialStore.repair(store_dir.parent):
                err_console.print(f"repaired: {line}", markup=False, highlight=False)
    nominal = load_nominal_skill(rd.skill(subject))
    missing = [s for s in ("approach", "insert", "push") if s not in nominal.subtasks]
    if missing:
        raise AssemblyLearnError(f"{rd.skill(subject)}: the skill lacks subtask(s) {missing}")
    twin = None if prior_from is None else _twin_skill(prior_from, subject,
                                                       resolved_scenario(sc))
    total = b1 + b2 + b3
    trial_cell = None
    if backend == "franka":  # before the progress bar, which would redraw over the prompt
        from assemblylearn.franka.cells import FrankaTrialCell, franka_backend

        robot = franka_backend(str(robot_ip), sc)
        _ask_operator("place the parts for autonomous work, keep clear of the arm, "
                      "then press Enter")
        trial_cell = FrankaTrialCell(robot)
    with Progress(TextColumn("{task.description}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total}  best J {task.fields[best]}"),
                  console=err_console, transient=as_json) as bar:
        task = bar.add_task(f"subject {subject}", total=total, best="–")
        done: dict[str, int] = {}  # trials per store so far (a confirmation follows its stage)

        def progress(stage: str, p: Any) -> None:
            done[stage] = p.n_done
            bar.update(task, completed=sum(done.values()),
                       description=f"subject {subject} {stage}", best=f"{p.best.value:.3f}")

        res = optimize_subject(sc, nominal, seed=int(info["seed"]), subject=subject_number(subject),
                               cfg=cfg, directory=rd.optimization(subject), resume=resume,
                               progress=progress, cell=trial_cell, twin=twin)
    save_optimized_parameters(rd.skill(subject), res.parameters,
                              {"optimizer": optimizer_name, "seed": seed, "budget": [b1, b2, b3],
                               "best": {k: v.best_value for k, v in res.stages.items()},
                               "skipped": res.skipped})
    fig = stage_figure(res, rd.optimization(subject) / "costs.png",
                       title=f"subject {subject}, {optimizer_name}")
    for stage, kept in res.superseded.items():
        err_console.print(f"note: {stage} started again from the new result of the stage "
                          f"before it; its earlier trials are kept in {kept}", markup=False)
    out = {"subject": subject, "optimizer": optimizer_name, "seed": seed, "trials": res.trials,
           "best": {k: v.best_value for k, v in res.stages.items()},
           "best_params": {k: v.best_params for k, v in res.stages.items()},
           "skipped": res.skipped, "figure": str(fig), "superseded": res.superseded,
           "nominal_moved_into_box": res.nominal_moved_into_box,
           "nominal_kept": res.nominal_kept,
           "resumed_trials": sum(v.n_resumed for v in res.stages.values())}
    if as_json:
        emit(out, as_json, "optimize")
        return
    stages = Table(title=f"subject {subject}: {res.trials} trials, {optimizer_name} (seed {seed})")
    for col in ("stage", "trials", "seen to fail", "returned trial", "its J"):
        stages.add_column(col, justify="left" if col == "stage" else "right")
    for name, st in res.stages.items():
        stages.add_row(name, str(len(st.values)), str(sum(st.penalized)),
                      "—" if st.best_index is None else str(st.best_index),
                      "—" if st.best_value is None else f"{st.best_value:.3f}")
    out_console.print(stages)
    for name, why in res.skipped.items():
        out_console.print(f"{name} skipped: {why}", markup=False, highlight=False)
    for name, why in res.nominal_kept.items():
        out_console.print(f"{name} keeps the nominal parameters: {why}", markup=False,
                          highlight=False)
    out_console.print(f"optimized skill saved in {rd.skill(subject)}; costs per trial: {fig}",
                      markup=False, highlight=False)


def _keep_records(value: KeepRecords | None) -> str | None:
    return None if value is None else str(value)


def _campaign_table(res: Any, out: Path) -> None:
    """The campaign's result for people: rates with Wilson intervals beside the paper's,
    the worst subject, the subjects made worse, where the report is."""
    def pct(rate: float, ci: list[float] | None) -> str:
        return f"{100 * rate:.1f} %" + ("" if not ci else f"  ({100 * ci[0]:.0f}–{100 * ci[1]:.0f} %)")

    table = Table(title=f"{res.scenario}: {res.subjects} subjects × {res.reps} repetitions, "
                        f"seed {res.seed}, budgets {'+'.join(map(str, res.budgets))}")
    table.add_column("method")
    table.add_column("success (95 % Wilson)", justify="right")
    table.add_column("paper (real robot)", justify="right")
    table.add_row("HMM", pct(res.hmm_success_rate, res.hmm_success_ci),
                  f"{100 * res.paper_hmm_success_rate:.0f} %")
    searched = res.hmm_search_success_rate is not None
    if searched:
        table.add_row("HMM+search", pct(res.hmm_search_success_rate, res.hmm_search_success_ci), "—")
    table.add_row("HMM+search+BO" if searched else "HMM+BO",
                  pct(res.hmm_bo_success_rate, res.hmm_bo_success_ci),
                  f"{100 * res.paper_hmm_bo_success_rate:.0f} %")
    out_console.print(table)
    worst = res.worst_subject
    lines = [f"worst subject: {worst.subject}, {worst.hmm_bo_successes}/{res.reps} after "
             f"optimization ({worst.hmm_successes}/{res.reps} before)",
             f"made worse by the optimization: {', '.join(res.worse_than_nominal) or 'none'}",
             f"wall time {res.wall_time_s:.0f} s; report: {out / res.report}",
             f"made by: {describe(res.provenance)}"]
    for line in lines:
        out_console.print(line, markup=False, highlight=False)


def _optimizer_list(text: str | None) -> tuple[str, ...]:
    if text is None:
        return ()
    from assemblylearn.optimization.config import OPTIMIZERS

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in OPTIMIZERS]
    if bad or not names:
        raise AssemblyLearnError(f"--optimizers: expected a comma-separated list of bo, random, "
                                 f"cma, tpe, got {text!r}")
    return names


def _int_triple(text: str) -> tuple[int, int, int] | None:
    """Three comma-separated integers (trial budgets), or None."""
    try:
        values = [int(p) for p in text.split(",")]
    except ValueError:
        return None
    return (values[0], values[1], values[2]) if len(values) == 3 else None


def _budget_triple(text: str) -> tuple[int, int, int]:
    triple = _int_triple(text)
    if triple is None or min(triple) < 1:
        raise AssemblyLearnError(f"--budgets: expected three positive trial counts like "
                                 f"40,35,25 (stage 1, stage 2, pushing), got {text!r}")
    return triple


def reproduce(
    scenario: ScenarioOpt = "paper",
    subjects: Annotated[int | None, typer.Option(
        min=1, help="Subjects (default 15; --quick: 3).")] = None,
    reps: Annotated[int | None, typer.Option(
        min=1, help="Repetitions per method (default 10; --quick: 3).")] = None,
    out: Annotated[Path | None, typer.Option(
        help="The run directory (default runs/SCENARIO, with --quick runs/SCENARIO-quick).")] = None,
    quick: Annotated[bool, typer.Option(
        help="3 subjects, 3 repetitions, 3 demonstrations, budgets 16,8,6.")] = False,
    executor: Annotated[ExecutorName, typer.Option(
        help="local (a process per core) or ray.")] = ExecutorName.local,
    ray_address: Annotated[str | None, typer.Option(help="Ray cluster address (ray executor).")]
    = None,
    workers: Annotated[int, typer.Option(min=1, help="Parallel subjects.")] = 2,
    lend_wave: Annotated[int, typer.Option(
        min=0, help="Subjects lend what transfers (stage 2's stiffness; the push's depth, "
                    "K_z, α): they run in waves of this many, each starting from the median "
                    "of what the waves before it found. 0: none.")] = 0,
    seed: Annotated[int, typer.Option(
        help="Seed of the run: subjects' layouts, styles and demonstrations, placement "
             "errors, jitter and tooth phases (as demos synth --seed).")] = 0,
    optimizer: Annotated[OptimizerName, typer.Option(help="The optimizer.")] = OptimizerName.bo,
    optimizers: Annotated[str | None, typer.Option(
        help="Comma-separated optimizers (e.g. bo,random,cma,tpe) whose success versus "
             "trials spent is measured; the baselines run their own optimizations.")] = None,
    budgets: Annotated[str | None, typer.Option(
        help="Trials of stage 1, stage 2 and pushing, e.g. 40,35,25 (default: the scenario's, "
             "60,50,30; --quick: 16,8,6).")] = None,
    keep_records: KeepRecordsOpt = None,
    videos: Annotated[bool | None, typer.Option(
        "--videos/--no-videos",
        help="Render one repetition per method of the worst subject into the report "
             "(default: on, off with --quick).")] = None,
    rerun_changed: Annotated[bool, typer.Option(
        help="If --out was made under other values of the scenario, move its results into "
             "--out/superseded-N/ and run again (without it: refused).")] = False,
    as_json: JsonOpt = False,
) -> None:
    """The paper's experiment: per subject teach, learn, execute (HMM), optimize, execute
    (HMM+BO); resumable; a report with success rates and Wilson intervals."""
    from assemblylearn.evaluation.campaign import CampaignConfig, CampaignInterrupted, run_campaign
    from assemblylearn.evaluation.rundir import RunDir

    extra: dict[str, Any] = {"scenario": scenario, "seed": seed, "optimizer": str(optimizer),
                             "optimizers": _optimizer_list(optimizers),
                             "keep_records": _keep_records(keep_records),
                             "videos": not quick if videos is None else videos}
    if budgets is not None:
        extra["budgets"] = _budget_triple(budgets)
    if subjects is not None:
        extra["subjects"] = subjects
    if reps is not None:
        extra["reps"] = reps
    if lend_wave:
        extra["lend_wave"] = lend_wave
    try:
        cfg = CampaignConfig.quick(**extra) if quick else CampaignConfig(**extra)
    except ConfigError as exc:  # the campaign config's own checks
        fail(exc)
    if cfg.videos:  # before hours of work, not after
        from assemblylearn.sim.video import check_rendering

        check_rendering()
    if out is None:
        out = Path("runs") / (Path(scenario).stem + ("-quick" if quick else ""))
    check_out_dir(out, "--out")
    rd = RunDir(out)
    if rd.info_path.exists() and not rerun_changed:  # before the progress bar draws
        rd.check_scenario(load_scenario(scenario))
    try:
        with Progress(console=err_console, transient=as_json) as bar:
            task = bar.add_task("subjects", total=cfg.subjects)
            res = run_campaign(cfg, out, workers=workers, executor=str(executor),
                               ray_address=ray_address, progress=lambda r: bar.advance(task),
                               rerun_changed=rerun_changed)
    except CampaignInterrupted as stop:
        where = f"; the report of those is {stop.report}" if stop.report else ""
        sys.stderr.write(f"interrupted: {stop.finished} of {stop.subjects} subjects finished"
                         f"{where}; run the same command again to go on from there\n")
        raise typer.Exit(code=130) from None
    if as_json:
        emit(res.to_json(), as_json, "reproduce")
    else:
        _campaign_table(res, out)


def execute(
    run: Annotated[Path, typer.Argument(help="The run directory (made by demos synth).")],
    subject: Annotated[str, typer.Option(help="Subject ID, e.g. 00.")],
    skill: Annotated[SkillName, typer.Option(help="Which skill of the subject.")] = SkillName.nominal,
    reps: Annotated[int, typer.Option(min=1, help="Repetitions.")] = 10,
    backend: Annotated[BackendName, typer.Option(
        help="sim (the simulated cell) or franka (a real arm at --robot-ip, with its "
             "operator re-placing the parts and judging each repetition).")] = BackendName.sim,
    robot_ip: Annotated[str | None, typer.Option(help="The arm's address (--backend franka).")]
    = None,
    search: Annotated[bool | None, typer.Option(
        "--search/--no-search",
        help="Insert with the search by touch (default: as the run's scenario says).")] = None,
    video: Annotated[Path | None, typer.Option(
        help="Write an MP4 (or GIF) of one repetition as it ran, the search by touch included "
             "(--backend sim).")] = None,
    video_rep: Annotated[int | None, typer.Option(
        min=0, help="Which repetition --video shows (default: the first that failed, else 0).")]
    = None,
    as_json: JsonOpt = False,
) -> None:
    """Execute a subject's skill for repetitions at the execution layouts (parts re-placed)."""
    from assemblylearn.evaluation.execute import execute_skill, search_config
    from assemblylearn.evaluation.rundir import RunDir, run_scenario
    from assemblylearn.skill.nominal import load_nominal_skill
    from assemblylearn.skill.skill import Skill
    from assemblylearn.storage import DIR_MODE

    if skill not in ("nominal", "optimized"):
        fail(AssemblyLearnError(f"--skill must be 'nominal' or 'optimized', got {skill!r}"))
    if backend == "franka" and not robot_ip:
        fail("--backend franka needs --robot-ip")
    if video is not None:
        from assemblylearn.sim.video import check_rendering

        if backend != "sim":
            fail("--video replays the simulator's state: it needs --backend sim")
        if video_rep is not None and video_rep >= reps:
            fail(f"--video-rep {video_rep}: only repetitions 0 to {reps - 1} run (--reps {reps})")
        check_output(video, "--video", suffixes=VIDEO_SUFFIXES)
        check_rendering()
    rd = RunDir(run)
    info = rd.read_info()
    sc = run_scenario(rd)
    check_subject(subject)
    nominal = load_nominal_skill(rd.skill(subject))
    searching = sc.search.enabled if search is None else search
    how = dataclasses.replace(search_config(sc), enabled=True) if searching else None
    if skill == "optimized":
        from assemblylearn.skill.optimized import load_optimized_parameters

        the_skill = Skill(nominal=nominal,
                          parameters=load_optimized_parameters(rd.skill(subject)), search=how)
    else:
        the_skill = Skill(nominal=nominal, search=how)
    # the records go to a new folder that replaces the previous execution's only when
    # complete, so that no record of an earlier --reps is left beside the new ones;
    # the summary is RUN/execution/ID/SKILL/summary.json (the campaign's own summaries,
    # RUN/execution/ID/SKILL.json, are not touched)
    out = rd.execution(subject) / skill
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{skill}.", dir=out.parent))
    try:
        cell = None
        if backend == "franka":
            from assemblylearn.franka.cells import FrankaCell, assembled_question, franka_backend

            cell = FrankaCell(franka_backend(str(robot_ip), sc), ask=_ask_operator,
                              assembled=assembled_question(sc))
            ex = execute_skill(sc, the_skill, seed=int(info["seed"]), subject=subject_number(subject),
                               reps=reps, out_dir=staging, cell=cell)
        else:
            with err_console.status(f"executing {skill} skill of subject {subject}"):
                ex = execute_skill(sc, the_skill, seed=int(info["seed"]),
                                   subject=subject_number(subject), reps=reps, out_dir=staging)
        res = {**ex.to_json(), "subject": subject, "skill": skill, "out": str(out),
               "backend": backend, "search": searching}
        (staging / "summary.json").write_text(_json.dumps(res, indent=2, sort_keys=True))
        os.chmod(staging, DIR_MODE)  # mkdtemp makes it 0700
        if out.exists():
            old = out.with_name(f".{skill}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(out, old)
            os.replace(staging, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, out)
    except BaseException:
        # an execution stopped half-way (a reflex on the arm, Ctrl-C) keeps what it recorded
        if staging.exists() and any(staging.iterdir()):
            k = 1
            while out.with_name(f"{skill}.partial-{k}").exists():
                k += 1
            os.replace(staging, out.with_name(f"{skill}.partial-{k}"))
            err_console.print(f"note: the repetitions recorded so far are kept in "
                              f"{out.with_name(f'{skill}.partial-{k}')}", markup=False)
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    if video is not None:
        from assemblylearn.evaluation.execute import render_repetition

        failed = [r.rep for r in ex.repetitions if not r.success]
        rep = video_rep if video_rep is not None else (failed[0] if failed else 0)
        with err_console.status(f"rendering repetition {rep} into {video.name!r}"):
            res["video"] = {"path": str(video), "rep": rep,
                            "frames": render_repetition(sc, out, seed=int(info["seed"]),
                                                        subject=subject_number(subject), rep=rep,
                                                        path=video)}
    if not as_json:
        res = {k: v for k, v in res.items() if k != "repetitions"}
    emit(res, as_json, f"execute {skill}")


def _ask_operator(question: str) -> str:
    """A question to the person at the cell on stderr (stdout stays the JSON), the answer
    from stdin."""
    sys.stderr.write(f"{question} ")
    sys.stderr.flush()
    answer = sys.stdin.readline()
    if not answer:
        raise AssemblyLearnError("the operator's answer is needed, but standard input is closed")
    return answer


def register(app: typer.Typer) -> None:
    """Add ``optimize``, ``reproduce`` and ``execute`` to ``app``, in that order."""
    app.command("optimize")(guarded(optimize))
    app.command("reproduce")(guarded(reproduce))
    app.command("execute")(guarded(execute))
