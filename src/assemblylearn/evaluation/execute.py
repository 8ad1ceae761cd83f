"""Executing a skill for repetitions at the scenario's execution layouts."""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path
from typing import Any

from assemblylearn.demos.record import SUBTASKS
from assemblylearn.errors import RecordError
from assemblylearn.evaluation.results import ExecutionResult, Repetition, add_failure_examples
from assemblylearn.scenario.loader import Scenario
from assemblylearn.scenario.search import SearchConfig
from assemblylearn.seam.cell import Cell
from assemblylearn.seam.record import TrialRecord, load_trial_record, save_trial_record
from assemblylearn.skill.account import SearchAccount
from assemblylearn.skill.skill import Skill, run_skill


def search_config(scenario: Scenario) -> SearchConfig:
    """The scenario's search by touch; for a task of meshes, set to its parts' measured
    capture and fall radii (``sim.task_scene.task_search``), never the gearbox's."""
    if not scenario.is_mesh_task:
        return scenario.search
    from assemblylearn.sim.task_scene import task_cell, task_search  # MuJoCo: tasks only

    return task_search(scenario.search, task_cell(scenario.sim_config()))


def search_account(records: list[TrialRecord]) -> dict[str, Any] | None:
    """What the insertion's search did (``Repetition.search``), or None if it did not search."""
    rec = next((r for r in records if r.subtask == "insert"), None)
    acct = None if rec is None else SearchAccount.of(rec)
    if acct is None:
        return None
    paths = [p.get("xy", [])[::2] for p in acct.paths_xy_m]
    return {"time_s": float(acct.search_time_s), "contact": acct.contact,
            "falls": int(acct.falls), "engaged": acct.engaged, "paths_xy_m": paths}


def execute_skill(scenario: Scenario, skill: Skill, *, seed: int, subject: int, reps: int,
                  out_dir: str | Path | None = None, first_rep: int = 0,
                  cell: Cell | None = None) -> ExecutionResult:
    """Run ``skill`` ``reps`` times, each with the parts re-placed (and the installed gear's
    tooth phase new), as docs/design.md's protocol says.

    cell: where it runs (``seam.cell.Cell``: ``sim.cells``, ``franka.cells``): by default
        the simulated cell of the scenario's subject (a fresh execution layout per
        repetition, the simulator's verdict: seated, meshed, no safety stop); a
        ``FrankaCell`` runs on a real arm and asks its operator.
    Each repetition's subtask records go to ``out_dir/rep-NN-SUBTASK.h5`` when given.
    """
    if cell is None:
        # imported here: the real arm's path runs where MuJoCo is not installed
        from assemblylearn.sim.cells import SimCell

        cell = SimCell(scenario, seed=seed, subject=subject)
    wall0 = time.perf_counter()
    outcomes: list[Repetition] = []
    sim_time = 0.0
    first = skill.subtasks()[0]
    start = skill.setpoint(first)
    for rep in range(first_rep, first_rep + reps):
        backend, layout = cell.start_repetition(rep, start.pos[0], start.quat[0])
        records = run_skill(skill, backend, default_stiffness=scenario.control.stiffness())
        verdict = cell.judge(records, len(skill.subtasks()))
        outcomes.append(Repetition(rep=rep, success=verdict.success, reason=verdict.text,
                                   failure=verdict.key, layout=layout,
                                   search=search_account(records)))
        sim_time += sum(r.sim_time_s for r in records)
        if out_dir is not None:
            for r in records:
                save_trial_record(r, Path(out_dir) / f"rep-{rep:02d}-{r.subtask}.h5")
    failed = [o for o in outcomes if not o.success]
    examples: dict[str, list[str]] = {}
    for o in failed:
        add_failure_examples(examples, {o.failure: [o.reason]})
    return ExecutionResult(successes=sum(o.success for o in outcomes), reps=reps,
                           failure_reasons=dict(Counter(o.failure for o in failed)),
                           failure_examples=examples, repetitions=outcomes,
                           sim_time_s=sim_time, wall_time_s=time.perf_counter() - wall0)


def render_repetition(scenario: Scenario, records_dir: str | Path, *, seed: int, subject: int,
                      rep: int, path: str | Path, fps: int = 30) -> int:
    """Render repetition ``rep`` of an execution whose records ``execute_skill`` wrote into
    ``records_dir`` (``rep-NN-SUBTASK.h5``), replayed at that repetition's layout, every
    subtask as it ran (the insertion's search by touch included); returns the frames."""
    from assemblylearn.sim.simulator import Simulator
    from assemblylearn.sim.video import render_records

    files = [Path(records_dir) / f"rep-{rep:02d}-{sub}.h5" for sub in SUBTASKS]
    records = [load_trial_record(f) for f in files if f.exists()]
    if not records:
        raise RecordError(f"{records_dir}: no records of repetition {rep}")
    sim = Simulator(scenario.sim_config(), scenario.execution_layout(seed, subject, rep))
    return render_records(sim, records, path, fps=fps)
