"""A short real optimization on the simulated cell improves on the nominal skill."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from assemblylearn.errors import OptimizationError
from assemblylearn.evaluation.curve import anytime_parameters, checkpoints, load_stores
from assemblylearn.evaluation.execute import execute_skill
from assemblylearn.evaluation.optimize_skill import (
    SubjectOptimization,
    optimize_subject,
)
from assemblylearn.evaluation.stage_figure import stage_figure
from assemblylearn.evaluation.synth import synthesize_subject
from assemblylearn.learning.learner import learn_skill
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.optimization.store import TrialStore
from assemblylearn.sim.teacher import TeacherConfig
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
    assert res.trials == 45 and not res.skipped
    # the push's 10: 7 searched, then its 3 best successes run once more each
    assert len(res.stages["push"].values) == 7 and len(res.stages["confirm"].values) == 3
    for name in ("stage1", "stage2", "push"):  # the returned trial is one that ran
        st = res.stages[name]
        assert st.best_index is not None and st.values[st.best_index] == st.best_value
        assert not st.penalized[st.best_index] or all(st.penalized)
    # the first trial of each stage is the skill the robot had: stage 1 at the learned pose
    xf = nominal["insert"].final_pose
    first = TrialStore.load(tmp_path / "opt" / "stage1").trials[0].params
    assert first == {"x_m": xf[0], "y_m": xf[1], "psi_rad": xf[5]}
    s2 = TrialStore.load(tmp_path / "opt" / "stage2").trials[0].params
    assert s2["z_m"] == xf[2] and s2["k_z_n_per_m"] == paper.control.stiffness()[2]
    p0 = TrialStore.load(tmp_path / "opt" / "push").trials[0].params  # the paper's ranges hold it
    assert p0 == {"z_m": nominal["push"].final_pose[2], "k_z_n_per_m": 2500.0, "alpha_rad": 0.0}
    assert res.nominal_moved_into_box == {}
    assert (tmp_path / "opt" / "stage1" / "trials.jsonl").exists()
    # only the trial each stage returns keeps its full record (keep_records = "returned");
    # the confirmation's re-runs return none (its pick is the push store's)
    for name in ("stage1", "stage2", "push"):
        kept = sorted(p.name for p in (tmp_path / "opt" / name).glob("trial-*.h5"))
        assert kept == [f"trial-{res.stages[name].best_index:04d}.h5"], (name, kept)
    assert not list((tmp_path / "opt" / "confirm").glob("trial-*.h5"))
    assert stage_figure(res, tmp_path / "costs.png").stat().st_size > 10_000
    before = execute_skill(paper, Skill(nominal=nominal), seed=SEED, subject=SUBJECT, reps=REPS)
    after = execute_skill(paper, Skill(nominal=nominal, parameters=res.parameters),
                          seed=SEED, subject=SUBJECT, reps=REPS)
    print(f"nominal {before.successes}/{REPS} {before.failure_reasons}, "
          f"optimized {after.successes}/{REPS} {after.failure_reasons}")
    assert after.successes > before.successes
    # the skill after k trials of the chain: nominal, stage 1's insertion, ..., the result
    opt = SubjectOptimization(paper, nominal, seed=SEED, subject=SUBJECT, cfg=cfg)
    stores = load_stores(tmp_path / "opt")
    assert anytime_parameters(opt, stores, 0, cfg.recommend) == {}
    # after 10 trials: the insertion of one of stage 1's first 10 trials, at the learned depth
    early = anytime_parameters(opt, stores, 10, cfg.recommend)
    assert set(early) == {"insert"} and early["insert"].dz_final_m == 0.0
    assert early["insert"] in [opt.insert_parameters(t.params) for t in stores["stage1"].trials[:10]]
    # 5 trials into stage 2: one of stage 2's first five trials (its first is stage 1's result
    # at the learned depth and the default stiffness, so it may be the one kept)
    mid = anytime_parameters(opt, stores, 30, cfg.recommend)
    assert set(mid) == {"insert"}
    assert mid["insert"] in [opt.insert_parameters(t.params) for t in stores["stage2"].trials[:5]]
    assert anytime_parameters(opt, stores, 45, cfg.recommend) == res.parameters
    assert anytime_parameters(opt, stores, 1000, cfg.recommend) == res.parameters
    # the confirmation's candidates are the optimization's own ranking: stores that do not
    # fit it (here: read as if one candidate had been re-run) are refused by name
    one = dataclasses.replace(cfg, push=dataclasses.replace(cfg.push, confirm_candidates=1))
    with pytest.raises(OptimizationError, match="confirm: a re-run of a push"):
        anytime_parameters(SubjectOptimization(paper, nominal, seed=SEED, subject=SUBJECT,
                                               cfg=one), stores, 45, cfg.recommend)
    assert checkpoints((25, 10, 10)) == [0, 8, 17, 25, 28, 32, 35, 38, 42, 45]


@pytest.mark.slow
def test_relocated_optimization_tunes_the_search_and_keeps_it(tmp_path: Path) -> None:
    """In `relocated` stage 1 searches the search's parameters beside x, y, ψ; stage 2 and
    the optimized skill keep the ones stage 1 chose; the trials' J reads the verified J#2."""
    from assemblylearn.config import from_mapping
    from assemblylearn.evaluation.optimize_skill import optimization_layout
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.sim.scripted import scripted_plans
    from assemblylearn.sim.simulator import Simulator
    from assemblylearn.skill.nominal import nominal_from_plans

    sc = load_scenario("relocated")
    nominal = nominal_from_plans(scripted_plans(Simulator(sc.sim_config(), sc.layout.nominal()), sc.trial))
    cfg = from_mapping(OptimizationConfig, {**sc.optimization, "optimizer": "random"}
                       ).with_budgets(4, 2, 3)
    res = optimize_subject(sc, nominal, seed=0, subject=2, cfg=cfg, directory=tmp_path / "o")
    s1 = TrialStore.load(tmp_path / "o" / "stage1")
    assert "search_pitch_m" in s1.header.space.names
    first = s1.trials[0].params  # the nominal point: the search's defaults
    assert first["search_pitch_m"] == sc.search.defaults.pitch_m
    chosen = res.stages["stage1"].best_params
    assert chosen is not None
    got = res.parameters["insert"].search
    assert got is not None and got.pitch_m == pytest.approx(chosen["search_pitch_m"])
    s2 = TrialStore.load(tmp_path / "o" / "stage2")
    assert not any(n.startswith("search_") for n in s2.header.space.names)
    lay = optimization_layout(sc, 0, 2)
    assert abs(lay.x_m - sc.layout.nominal_x_m) + abs(lay.y_m) > 0.002  # really relocated


@pytest.mark.slow
def test_relocated_fast_aims_the_trial_after_a_found_hole_at_it(tmp_path: Path) -> None:
    """`relocated-fast`'s stage 1 re-centres: the nominal insertion's search finds the
    gearbox ~26 mm from where it was taught, the next trial aims there, goes straight in
    (no search on the top, found within the capture radius), and is what stage 1 returns."""
    import math

    from assemblylearn.config import from_mapping
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.sim.scripted import scripted_plans
    from assemblylearn.sim.simulator import Simulator
    from assemblylearn.skill.nominal import nominal_from_plans

    sc = load_scenario("relocated-fast")
    assert sc.search is not None
    nominal = nominal_from_plans(scripted_plans(Simulator(sc.sim_config(), sc.layout.nominal()), sc.trial))
    cfg = from_mapping(OptimizationConfig, sc.optimization).with_budgets(6, 1, 3)
    res = optimize_subject(sc, nominal, seed=0, subject=2, cfg=cfg, directory=tmp_path / "o")
    trials = TrialStore.load(tmp_path / "o" / "stage1").trials
    first, after = trials[0], trials[1]

    def shift(t):
        return t.terms["found_dx_m"], t.terms["found_dy_m"]

    assert first.status == "success" and math.hypot(*shift(first)) > 0.01
    for name, d in zip(("x_m", "y_m"), shift(first), strict=True):
        assert after.params[name] == pytest.approx(first.params[name] + d, abs=1e-9)
    assert after.status == "success" and after.terms["t_search_s"] == 0.0
    assert math.hypot(*shift(after)) < sc.search.capture_radius_m
    assert res.stages["stage1"].best_params == after.params


@pytest.mark.slow
def test_a_push_bounded_where_blocked_never_meets_the_reflex() -> None:
    """`relocated-fast` bounds the push's force where the gear is blocked (0.8 × the 40 N
    reflex): a push 18 mm below the taught one at K_z 1460 N/m, which stops on the reflex at
    some tooth phases, runs without a stop at every phase once bounded; the robot's own push
    is never bounded."""
    import math

    from assemblylearn.config import from_mapping
    from assemblylearn.optimization.costs import FOUND_TERMS
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.seam.record import FailureKind
    from assemblylearn.skill.skill import run_skill

    sc = load_scenario("relocated-fast")
    nominal = learn_skill(synthesize_subject(sc, 10, seed=5, per_subtask=5,
                                             cfg=TeacherConfig())).skill
    cfg = from_mapping(OptimizationConfig, sc.optimization)
    assert cfg.push.blocked_force_fraction == 0.8
    limit = 0.8 * sc.monitors.safety_force_n
    stops = {}
    for frac in (None, 0.8):
        opt = SubjectOptimization(sc, nominal, seed=5, subject=10, cfg=dataclasses.replace(
            cfg, push=dataclasses.replace(cfg.push, blocked_force_fraction=frac)))
        xf = opt.insert_final
        aim = {"x_m": xf[0], "y_m": xf[1], "psi_rad": xf[5], **opt.search_nominal()}
        found = opt.insert_objective(aim)  # the search finds the shaft: aim there
        assert not found.penalized
        best = {**aim, "x_m": aim["x_m"] + found.terms[FOUND_TERMS[0]],
                "y_m": aim["y_m"] + found.terms[FOUND_TERMS[1]]}
        start, why = opt.push_start(best)
        assert why == ""
        deep = {"z_m": float(opt.push_final[2]) - 0.018, "k_z_n_per_m": 1460.0,
                "alpha_rad": math.radians(8.0)}
        assert (opt.push_parameters(deep, best).max_pressing_force_n is None) == (frac is None)
        assert opt.push_parameters(opt.push_nominal(), best).max_pressing_force_n is None
        stops[frac] = []
        for phase in (-0.1, -0.075, -0.05, 0.0, 0.05, 0.1):
            opt.cell.restore(start)
            opt.cell.sim.set_tooth_phase(phase)
            skill = opt.skill.with_parameters("push", opt.push_parameters(deep, best))
            rec = run_skill(skill, opt.backend, default_stiffness=opt.k_default,
                            subtasks=["push"])[-1]
            stops[frac].append(rec.failure_kind is FailureKind.SAFETY_STOP)
            if frac is not None:
                assert float(np.max(np.linalg.norm(rec.f_hat[:, :3], axis=1))) < limit + 4.0
    assert any(stops[None]) and not any(stops[0.8])
