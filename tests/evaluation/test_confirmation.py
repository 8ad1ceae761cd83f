"""An insertion stage's confirmation: a success seen at one placement only does not displace
the robot's own insertion (``InsertionConfirmConfig``)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from assemblylearn.errors import ConfigError, OptimizationError
from assemblylearn.evaluation.confirmation import (
    REPEAT,
    confirm_shifts,
    confirm_store,
    insertion_candidates,
)
from assemblylearn.evaluation.curve import anytime_parameters, load_stores
from assemblylearn.evaluation.optimize_skill import (
    SubjectOptimization,
    _confirm_insertion,
    _run_stage,
    optimize_subject,
)
from assemblylearn.evaluation.synth import synthesize_subject
from assemblylearn.learning.learner import learn_skill
from assemblylearn.optimization.config import OptimizationConfig, Stage1Config
from assemblylearn.optimization.space import insertion_stage1_space
from assemblylearn.optimization.store import TrialStore
from assemblylearn.optimization.trial import TrialOutcome
from assemblylearn.seam.record import load_trial_record
from assemblylearn.sim.teacher import TeacherConfig

LUCKY = (0.005, 0.0)  # a fast insertion that holds within 0.1 mm of where it was seen


def _insertion(calls: list[tuple[float, float]]):  # type: ignore[no-untyped-def]
    """A synthetic insertion around a hole at the origin: the robot's own point (0, 0) is
    slow and guided in from 2 mm; LUCKY is fast and holds only within 0.1 mm."""
    def objective(params: dict[str, float]) -> TrialOutcome:
        x, y = params["x_m"], params["y_m"]
        calls.append((x, y))
        if math.hypot(x - LUCKY[0], y - LUCKY[1]) < 1e-4:
            return TrialOutcome(value=-0.1)
        d = math.hypot(x, y)
        if d < 2e-3:
            return TrialOutcome(value=-1.0 - d)
        return TrialOutcome(value=-20.0, status="failed", reason="stuck", penalized=True)

    return objective


def _stage1(tmp_path: Path, candidates: int) -> tuple[object, list[tuple[float, float]]]:
    cfg = OptimizationConfig(optimizer="random", recommend="observed",
                             stage1=Stage1Config(budget=18, confirm_candidates=candidates))
    space = insertion_stage1_space(x_m=0.0, y_m=0.0, psi_rad=None, cfg=cfg.stage1)
    calls: list[tuple[float, float]] = []
    objective = _insertion(calls)
    n_search = cfg.stage1.confirm_plan(cfg.stage1.budget)[0]
    kw = dict(resume=False, subject=3, progress=None, superseded={}, made_by={},
              redraw=lambda draw: None)
    result = _run_stage("stage1", space, objective, cfg, tmp_path, n_search,
                        initial=[{"x_m": 0.0, "y_m": 0.0},
                                 {"x_m": LUCKY[0], "y_m": LUCKY[1]}], **kw)  # type: ignore[arg-type]
    result, conf = _confirm_insertion("stage1", space, result, objective, cfg, tmp_path,
                                      nominal_index=0, start=None, **kw)  # type: ignore[arg-type]
    return (result, conf), calls


def test_a_success_seen_at_one_placement_does_not_displace_the_robots_own(tmp_path: Path
                                                                          ) -> None:
    # without the confirmation the stage returns the fast, fragile point
    (plain, none), _ = _stage1(tmp_path / "plain", candidates=0)
    assert none is None and plain.best.params == {"x_m": LUCKY[0], "y_m": LUCKY[1]}
    assert not (tmp_path / "plain" / confirm_store("stage1")).exists()
    # with it: 12 searched, then the two best successes (the lucky point and the nominal
    # one, here the same two) re-run twice each with the setpoint moved 0.4 mm
    (res, conf), calls = _stage1(tmp_path / "confirmed", candidates=2)
    assert len(res.trials) == 12 and conf is not None and len(conf.trials) == 4
    assert res.best is not None and res.best.index == 0  # the robot's own insertion
    reruns = calls[12:]
    for (x, y), t in zip(reruns, conf.trials, strict=True):
        own = (t.params["x_m"], t.params["y_m"])
        assert math.hypot(x - own[0], y - own[1]) == pytest.approx(0.0004, rel=1e-9)
        assert t.params[REPEAT] in (1.0, 2.0)
    assert [t.penalized for t in conf.trials] == [True, True, False, False]
    # the store is the confirmation's, its trials the candidates' re-runs
    stored = TrialStore.load(tmp_path / "confirmed" / confirm_store("stage1"))
    assert [t.params for t in stored.trials] == [t.params for t in conf.trials]


def test_the_points_to_confirm_and_their_shifts() -> None:
    shifts = confirm_shifts(3, 0.0004, seed=7)
    assert np.allclose([math.hypot(*s) for s in shifts], 0.0004)
    angles = sorted(math.atan2(y, x) % (2 * math.pi) for x, y in shifts)
    assert np.allclose(np.diff(angles), 2 * math.pi / 3)
    assert confirm_shifts(3, 0.0004, seed=7) == shifts != confirm_shifts(3, 0.0004, seed=8)
    from assemblylearn.optimization.trial import TrialEntry

    def entry(i: int, value: float, penalized: bool = False) -> TrialEntry:
        return TrialEntry(index=i, params={"x_m": i * 1e-3, "y_m": 0.0}, value=value, terms={},
                          status="success", reason="", penalized=penalized, record_file=None)

    space = insertion_stage1_space(x_m=0.0, y_m=0.0, psi_rad=None)
    trials = [entry(0, -3.0), entry(1, -1.0), entry(2, -2.0), entry(3, -0.5, penalized=True)]
    got = insertion_candidates(trials, space, "observed", seed=0, n=1, nominal=0)
    assert [t.index for t in got] == [1, 0]  # the best success, then the nominal point
    assert insertion_candidates(trials, space, "observed", seed=0, n=2, nominal=3) \
        [:2] == [trials[1], trials[2]]  # a failed nominal point is not re-run
    # one point alone is not compared with anything
    assert insertion_candidates(trials[:1], space, "observed", seed=0, n=2, nominal=0) == []
    with pytest.raises(ConfigError, match="confirm_shift_m"):
        Stage1Config(confirm_shift_m=0.0)


@pytest.mark.slow
def test_the_paper_cell_confirms_its_insertion_and_the_curve_reads_it(paper, tmp_path: Path
                                                                      ) -> None:
    """Real physics: stage 1 re-runs its best points with the setpoint moved 0.4 mm (the
    records' commanded poses say so), and the skill after all the chain's trials is the
    optimization's result, the confirmation included."""
    demos = synthesize_subject(paper, 0, seed=1, per_subtask=5, cfg=TeacherConfig())
    nominal = learn_skill(demos).skill
    base = OptimizationConfig(optimizer="random", seed=0, keep_records="all")
    cfg = dataclasses.replace(
        base, stage1=dataclasses.replace(base.stage1, budget=9, confirm_candidates=2,
                                         confirm_runs=1)).with_budgets(9, 2, 2)
    res = optimize_subject(paper, nominal, seed=1, subject=0, cfg=cfg, directory=tmp_path)
    store = confirm_store("stage1")
    assert len(res.stages["stage1"].values) == 6
    assert store in res.stages, res.stages["stage1"].penalized  # two successes to compare
    stores = load_stores(tmp_path)
    assert len(stores[store].trials) in (2, 3)
    for t in stores[store].trials:
        own = next(s for s in stores["stage1"].trials
                   if s.params == {k: v for k, v in t.params.items() if k != REPEAT})
        a = load_trial_record(tmp_path / store / str(t.record_file)).xd_pos[-1]
        b = load_trial_record(tmp_path / "stage1" / str(own.record_file)).xd_pos[-1]
        assert math.hypot(*(a - b)[:2]) == pytest.approx(0.0004, abs=2e-5)
        assert abs(a[2] - b[2]) < 1e-9
    opt = SubjectOptimization(paper, nominal, seed=1, subject=0, cfg=cfg)
    assert anytime_parameters(opt, stores, 10_000, cfg.recommend) == res.parameters
    # read under a plan that would have re-run other points, the stores are refused by name
    other = dataclasses.replace(cfg, stage1=dataclasses.replace(cfg.stage1, confirm_candidates=1))
    with pytest.raises(OptimizationError, match="stage1-confirm: a re-run of an insertion"):
        anytime_parameters(SubjectOptimization(paper, nominal, seed=1, subject=0, cfg=other),
                           stores, 10_000, cfg.recommend)
