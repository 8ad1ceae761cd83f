"""A short real optimization on the simulated cell improves on the nominal skill."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from assemblylearn.demos.synth import synthesize_subject
from assemblylearn.demos.teacher import TeacherConfig
from assemblylearn.evaluation.curve import anytime_parameters, checkpoints, load_stores
from assemblylearn.evaluation.execute import execute_skill
from assemblylearn.evaluation.optimize_skill import (
    SubjectOptimization,
    optimize_subject,
    stage_figure,
)
from assemblylearn.learning.learner import learn_skill
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.skill.skill import Skill

SEED, SUBJECT, REPS = 1, 0, 8


@pytest.mark.slow
def test_optimized_skill_succeeds_more_often_than_the_nominal_one(paper, tmp_path: Path) -> None:
    demos = synthesize_subject(paper, SUBJECT, seed=SEED, per_subtask=5, cfg=TeacherConfig())
    nominal = learn_skill(demos).skill
    base = OptimizationConfig(optimizer="random", seed=0)
    cfg = dataclasses.replace(base, stage1=dataclasses.replace(base.stage1, budget=25),
                              stage2=dataclasses.replace(base.stage2, budget=10),
                              push=dataclasses.replace(base.push, budget=10))
    res = optimize_subject(paper, nominal, seed=SEED, subject=SUBJECT, cfg=cfg,
                           directory=tmp_path / "opt")
    assert res["trials"] == 45 and not res["skipped"]
    for st in res["stages"].values():  # the returned trial is one that ran
        assert st["values"][st["best_index"]] == st["best_value"]
    assert (tmp_path / "opt" / "stage1" / "trials.jsonl").exists()
    assert stage_figure(res, tmp_path / "costs.png").stat().st_size > 10_000
    before = execute_skill(paper, Skill(nominal=nominal), seed=SEED, subject=SUBJECT, reps=REPS)
    after = execute_skill(paper, Skill(nominal=nominal, parameters=res["parameters"]),
                          seed=SEED, subject=SUBJECT, reps=REPS)
    print(f"nominal {before['successes']}/{REPS} {before['failure_reasons']}, "
          f"optimized {after['successes']}/{REPS} {after['failure_reasons']}")
    assert after["successes"] > before["successes"]
    # the skill after k trials of the chain: nominal, stage 1's insertion, ..., the result
    opt = SubjectOptimization(paper, nominal, seed=SEED, subject=SUBJECT, cfg=cfg)
    stores = load_stores(tmp_path / "opt")
    assert anytime_parameters(opt, stores, 0, cfg.recommend) == {}
    early = anytime_parameters(opt, stores, 10, cfg.recommend)
    assert set(early) == {"insert"} and early["insert"].dz_final_m == 0.0
    mid = anytime_parameters(opt, stores, 30, cfg.recommend)  # 5 trials into stage 2
    assert set(mid) == {"insert"} and mid["insert"] != early["insert"]
    assert anytime_parameters(opt, stores, 45, cfg.recommend) == res["parameters"]
    assert anytime_parameters(opt, stores, 1000, cfg.recommend) == res["parameters"]
    assert checkpoints((25, 10, 10)) == [0, 8, 17, 25, 28, 32, 35, 38, 42, 45]
