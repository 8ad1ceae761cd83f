"""The learned skill's success on the gearbox as primitives and as meshes, at campaign size.

    .venv/bin/python benchmarks/mesh_crosscheck.py [--subjects 15] [--reps 10] [--seed 0]
        [--per-subtask 5] [--workers 2] [--json]

The gearbox exported from its primitives with its pin teeth (``task make
gearbox-meshes-teeth``: the shaft on its bearing, the installed gear as the partner) is a
task of meshes that must give the primitive scene's outcomes. A quick reproduction (3
subjects × 3) cannot tell: its HMM rates rest on 9 repetitions of skills taught in each
scene, and a recording a fraction of a millimetre off flips the HMM's pick. Here each
subject is taught and learned in each scene (the simulated teacher, the same seed), and
its learned skill (HMM, with the scenario's search where it has one) executed ``--reps``
times in its own scene and in the other one, at the same execution layouts. It prints, per
skill and cell, the successes with their Wilson interval, and how many subjects' skills
learned in the two scenes are the same skill.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from assemblylearn.evaluation.execute import execute_skill, search_config
from assemblylearn.evaluation.report import wilson_interval
from assemblylearn.evaluation.synth import synthesize_subject
from assemblylearn.provenance import provenance
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.sim import partgen
from assemblylearn.sim.teacher import TeacherConfig
from assemblylearn.skill.nominal import NominalSkill, load_nominal_skill, save_nominal_skill
from assemblylearn.skill.skill import Skill

SCENES = ("primitives", "meshes")


def _teach(scenario: str, index: int, seed: int, per_subtask: int, out: str) -> str:
    """Subject ``index`` taught and learned in ``scenario``; its skill's file."""
    from assemblylearn.learning.learner import learn_skill

    sc = load_scenario(scenario)
    demos = synthesize_subject(sc, index, seed=seed, per_subtask=per_subtask,
                               cfg=TeacherConfig())
    path = Path(out)
    save_nominal_skill(learn_skill(demos).skill, path)
    return str(path)


def _execute(scenario: str, skill: str, index: int, seed: int, reps: int) -> int:
    sc = load_scenario(scenario)
    return execute_skill(sc, Skill(nominal=load_nominal_skill(skill), search=search_config(sc)),
                         seed=seed, subject=index, reps=reps).successes


def _same(a: NominalSkill, b: NominalSkill) -> bool:
    """Whether two learned skills are the same paths to 0.1 mm / 1 mrad."""
    return all(np.allclose(a[s].final_pose, b[s].final_pose, atol=1e-4) for s in a.subtasks)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=15)
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--per-subtask", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="mesh-crosscheck-"))
    paper = load_scenario("paper")
    scenes = {"primitives": "paper",
              "meshes": str(partgen.write_gearbox_task(paper.scene, work / "task", teeth=True))}
    n = args.subjects
    with ProcessPoolExecutor(args.workers) as pool:
        taught = {(scene, i): pool.submit(_teach, sc, i, args.seed, args.per_subtask,
                                          str(work / f"{scene}-skill-{i:02d}.h5"))
                  for scene, sc in scenes.items() for i in range(n)}
        skills = {k: f.result() for k, f in taught.items()}
        runs = {(skill_of, cell, i): pool.submit(_execute, scenes[cell], skills[skill_of, i], i,
                                                 args.seed, args.reps)
                for skill_of in SCENES for cell in SCENES for i in range(n)}
        ok = {k: f.result() for k, f in runs.items()}
    total = n * args.reps
    rows: dict[str, Any] = {}
    for skill_of in SCENES:
        for cell in SCENES:
            s = sum(ok[skill_of, cell, i] for i in range(n))
            lo, hi = wilson_interval(s, total)
            rows[f"{skill_of} skills in the {cell}"] = {
                "successes": s, "of": total, "ci95": [round(lo, 3), round(hi, 3)],
                "per_subject": [ok[skill_of, cell, i] for i in range(n)]}
    same = sum(_same(load_nominal_skill(skills["primitives", i]),
                     load_nominal_skill(skills["meshes", i])) for i in range(n))
    out = {"subjects": n, "reps": args.reps, "seed": args.seed,
           "per_subtask": args.per_subtask, "same_learned_skill": same, "rates": rows,
           "provenance": provenance(paper)}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    table = Table(title=f"HMM on the gearbox as primitives and as meshes, seed {args.seed}, "
                        f"{n} subjects × {args.reps}")
    for col in ("skills learned in", "executed in", "successes", "95 % interval"):
        table.add_column(col)
    for name, r in rows.items():
        skill_of, cell = name.split(" skills in the ")
        table.add_row(skill_of, cell, f"{r['successes']}/{r['of']}",
                      f"[{r['ci95'][0]:.3f}, {r['ci95'][1]:.3f}]")
    Console().print(table)
    print(f"the same learned skill in both scenes: {same} of {n} subjects")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
