"""Executing a skill for repetitions at the scenario's execution layouts."""

from __future__ import annotations

import re
import time
from collections import Counter
from pathlib import Path

from assemblylearn.evaluation.results import ExecutionResult, Repetition
from assemblylearn.sim.scenario import Scenario
from assemblylearn.sim.simulator import Simulator
from assemblylearn.skill.record import save_trial_record
from assemblylearn.skill.skill import Skill, run_skill


def failure_kind(reason: str) -> str:
    """The reason's first clause with its numbers masked, for counting failures by kind:
    ``insert: blocked: gear rests on the shaft top``, ``push: safety stop: estimated force
    # N above # N``."""
    head = reason.split(",")[0].split(" at t=")[0].split(" (")[0]
    return re.sub(r"[-+]?\d+(\.\d+)?", "#", head).strip()


def execute_skill(scenario: Scenario, skill: Skill, *, seed: int, subject: int, reps: int,
                  out_dir: str | Path | None = None, first_rep: int = 0) -> ExecutionResult:
    """Run ``skill`` ``reps`` times, each at a fresh execution layout; the parts are re-placed
    (and the installed gear's tooth phase differs) every repetition, as DESIGN's protocol says.

    Success is the simulator's verdict after the push: seated, meshed, no safety stop.
    Each repetition's subtask records go to ``out_dir/rep-NN-SUBTASK.h5`` when given.
    """
    wall0 = time.perf_counter()
    outcomes: list[Repetition] = []
    sim_time = 0.0
    for rep in range(first_rep, first_rep + reps):
        layout = scenario.execution_layout(seed, subject, rep)
        sim = Simulator(scenario.sim_config(), layout)
        records = run_skill(skill, sim, default_stiffness=scenario.control.stiffness())
        last = records[-1]
        ok = (len(records) == len(skill.subtasks()) and last.succeeded
              and bool(last.summary.get("seated")) and bool(last.summary.get("meshed")))
        outcomes.append(Repetition(rep=rep, success=ok,
                                   reason="" if ok else f"{last.subtask}: {last.reason}",
                                   layout={"x_m": layout.x_m, "y_m": layout.y_m,
                                           "psi_rad": layout.psi_rad,
                                           "tooth_phase_rad": layout.tooth_phase_rad}))
        sim_time += sum(r.sim_time_s for r in records)
        if out_dir is not None:
            for r in records:
                save_trial_record(r, Path(out_dir) / f"rep-{rep:02d}-{r.subtask}.h5")
    failures = Counter(failure_kind(o.reason) for o in outcomes if not o.success)
    return ExecutionResult(successes=sum(o.success for o in outcomes), reps=reps,
                           failure_reasons=dict(failures), repetitions=outcomes,
                           sim_time_s=sim_time, wall_time_s=time.perf_counter() - wall0)
