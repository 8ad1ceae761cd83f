"""Subjects of one cell lend what transfers: stage 2's stiffness and the push's depth below
the learned push, K_z and α; never x, y, ψ, a subject's own executions, or its layout."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from assemblylearn.config import from_mapping
from assemblylearn.errors import RecordError
from assemblylearn.evaluation.campaign import CampaignConfig, run_campaign
from assemblylearn.evaluation.optimize_skill import optimize_subject
from assemblylearn.evaluation.priors import TRANSFERABLE, lenders, lending, waves
from assemblylearn.evaluation.results import SubjectResult
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.optimization.store import TrialStore
from tests.evaluation.test_seam import PointArm, PointCell, _vertical_skill


def test_waves_and_lenders_follow_the_wave_size_alone() -> None:
    assert waves(5, 2) == [[0, 1], [2, 3], [4]]
    assert [lenders(i, 2) for i in range(5)] == [[], [], [0, 1], [0, 1], [0, 1, 2, 3]]
    assert waves(5, 0) == [[0, 1, 2, 3, 4]] and lenders(4, 0) == []
    with pytest.raises(ValueError, match="lend_wave"):
        CampaignConfig(lend_wave=-1)


def _result(sid: str, lends: dict[str, dict[str, float]], **poison: object) -> dict[str, object]:
    r = SubjectResult(subject=sid, reps=10, hmm_successes=3, hmm_bo_successes=9, trials=18,
                      lends=lends)
    return {**r.to_json(), **poison}


def test_the_prior_is_the_median_of_the_lenders_transferable_values(tmp_path: Path) -> None:
    """Poison test: the lenders' executions, layouts and any non-transferable value they
    wrote (x, y, ψ) never enter the prior; the borrower's own file is never read."""
    (tmp_path / "subjects").mkdir()

    def prior_of(index: int) -> dict[str, dict[str, float]]:
        return lending([tmp_path / "subjects" / f"{j:02d}.json" for j in lenders(index, 2)],
                       f"{index:02d}")

    push = [{"z_offset_m": -0.004, "k_z_n_per_m": 1200.0, "alpha_rad": 0.2},
            {"z_offset_m": -0.008, "k_z_n_per_m": 1400.0, "alpha_rad": 0.16}]
    clean = [_result(f"{j:02d}", {"stage2": {"k_translational_n_per_m": 2000.0 + 200 * j},
                                  "push": push[j]}) for j in range(2)]
    for j, data in enumerate(clean):
        (tmp_path / "subjects" / f"{j:02d}.json").write_text(json.dumps(data))
    prior = prior_of(2)
    assert prior == {"push": {"alpha_rad": pytest.approx(0.18), "k_z_n_per_m": 1300.0,
                              "z_offset_m": pytest.approx(-0.006)},
                     "stage2": {"k_translational_n_per_m": 2100.0}}
    # poisoned lenders: other executions and layouts, x, y, ψ written among what they lend,
    # and the borrower's own file full of values: the same prior
    for j, data in enumerate(clean):
        bad = _result(f"{j:02d}", {stage: {**v, "x_m": 9.0, "y_m": -9.0, "psi_rad": 3.0}
                                   for stage, v in data["lends"].items()},  # type: ignore[union-attr]
                      hmm_successes=0, hmm_bo_successes=0, layout={"x_m": 1.0, "y_m": 2.0},
                      hmm_bo_failure_reasons={"push: goal": 10})
        (tmp_path / "subjects" / f"{j:02d}.json").write_text(json.dumps(bad))
    (tmp_path / "subjects" / "02.json").write_text(json.dumps(
        _result("02", {"stage2": {"k_translational_n_per_m": 1.0}})))
    assert prior_of(2) == prior
    assert not set(prior["stage2"]) - set(TRANSFERABLE["stage2"])
    assert prior_of(1) == {}  # the first wave borrows nothing
    (tmp_path / "subjects" / "01.json").unlink()
    with pytest.raises(RecordError, match=r"01.*lends to subject 02.*not finished"):
        prior_of(2)


def test_a_subject_takes_only_what_transfers_from_a_prior(paper, tmp_path: Path) -> None:
    """A prior that also names x, y, ψ and depths: stage 2's second trial is the nominal
    point with the lent stiffness alone, the push's second trial the lent K_z and α at the
    lent depth below this subject's own learned push."""
    base = from_mapping(OptimizationConfig, dict(paper.optimization), source="paper")
    cfg = dataclasses.replace(base, optimizer="random", seed=0).with_budgets(4, 4, 6)
    nominal = _vertical_skill()
    prior = {"stage2": {"k_x_n_per_m": 1800.0, "k_psi_nm_per_rad": 900.0,
                        "x_m": 0.9, "y_m": 0.4, "psi_rad": 1.0, "z_m": 0.0},
             "push": {"z_offset_m": -0.005, "k_z_n_per_m": 1200.0, "alpha_rad": 0.2,
                      "x_m": 0.9, "z_m": 0.3}}
    res = optimize_subject(paper, nominal, seed=0, subject=0, cfg=cfg, directory=tmp_path / "o",
                           cell=PointCell(PointArm(np.array([0.5, 0.0]), 0.13)), prior=prior)
    s2 = TrialStore.load(tmp_path / "o" / "stage2").trials
    first, lent = s2[0].params, s2[1].params
    stiffness = {k for k in first if k.startswith("k_")}
    assert {k: v for k, v in lent.items() if k not in stiffness} == \
        {k: v for k, v in first.items() if k not in stiffness}
    assert {k: lent[k] for k in stiffness if lent[k] != first[k]} == \
        {"k_x_n_per_m": 1800.0, "k_psi_nm_per_rad": 900.0}
    p = TrialStore.load(tmp_path / "o" / "push").trials[1].params
    z_push = float(nominal["push"].final_pose[2])
    assert p == pytest.approx({"z_m": z_push - 0.005, "k_z_n_per_m": 1200.0, "alpha_rad": 0.2})
    assert set(res.lends) == {"stage2", "push"}
    assert not {k for v in res.lends.values() for k in v} - {
        k for v in TRANSFERABLE.values() for k in v}


@pytest.mark.parametrize("finish", ["first", "last", "shuffled"])
def test_a_wave_runs_after_the_waves_it_borrows_from_and_the_next_one_prepares_meanwhile(
        finish: str) -> None:
    """The executors' schedule, whatever order the tasks finish in: a subject runs only
    once every subject of the waves before it has finished running and its own
    preparation (if any) has finished; the next wave prepares while a wave runs; every
    subject runs once and prepares at most once."""
    import random

    from assemblylearn.evaluation.executors import PREPARE, RUN, drive

    cfg = CampaignConfig(subjects=7, lend_wave=3)
    events: list[tuple[str, str, int]] = []
    rng = random.Random(3)

    def submit(kind: str, i: int) -> tuple[str, int]:
        events.append(("start", kind, i))
        return kind, i

    def first_done(pending: set[tuple[str, int]]) -> tuple[tuple[str, int], object]:
        order = sorted(pending, key=lambda h: [e[1:] for e in events].index(h))
        handle = {"first": order[0], "last": order[-1],
                  "shuffled": rng.choice(order)}[finish]
        events.append(("end", *handle))
        return handle, handle[1] if handle[0] == RUN else None

    results: list[object] = []
    drive(cfg, submit, first_done, results, None)  # type: ignore[arg-type]
    assert sorted(results) == list(range(7))
    starts = [(k, i) for e, k, i in events if e == "start"]
    assert sorted(i for k, i in starts if k == RUN) == list(range(7))
    assert sorted(i for k, i in starts if k == PREPARE) == list(range(3, 7))
    for j in range(3, 7):
        at = events.index(("start", RUN, j))
        ended = {(k, i) for e, k, i in events[:at] if e == "end"}
        assert {(RUN, i) for i in lenders(j, 3)} <= ended and (PREPARE, j) in ended
        # it prepared while the wave before it ran
        assert events.index(("start", PREPARE, j)) < max(
            events.index(("end", RUN, i)) for i in lenders(j, 3))


@pytest.mark.slow
def test_a_lending_campaign_gives_the_same_result_with_one_and_two_workers(tmp_path: Path) -> None:
    cfg = CampaignConfig.quick(subjects=3, reps=2, budgets=(6, 4, 6), lend_wave=2)
    one = run_campaign(cfg, tmp_path / "one", workers=1).to_json()
    two = run_campaign(cfg, tmp_path / "two", workers=2).to_json()
    volatile = {"wall_time_s", "step_wall_s", "report", "recomputed_subjects", "provenance"}
    assert {k: v for k, v in one.items() if k not in volatile} == \
        {k: v for k, v in two.items() if k not in volatile}
    subjects = [json.loads((tmp_path / "two" / "subjects" / f"0{j}.json").read_text())
                for j in range(3)]
    assert subjects[0]["prior"] == subjects[1]["prior"] == {}
    assert subjects[2]["prior"] and "stage2" in subjects[2]["prior"]
    for j in range(3):
        assert subjects[j] == {**json.loads((tmp_path / "one" / "subjects" / f"0{j}.json")
                                            .read_text()),
                               "wall_time_s": subjects[j]["wall_time_s"],
                               "step_wall_s": subjects[j]["step_wall_s"]}


@pytest.mark.slow
def test_a_baseline_optimizer_starts_from_the_prior_its_subject_got(tmp_path: Path) -> None:
    """The curves compare the optimizers from one start: a baseline's optimization of a
    subject runs the same lent point as the campaign's optimizer did, right after the
    nominal one."""
    cfg = CampaignConfig.quick(subjects=2, reps=1, budgets=(4, 4, 4), lend_wave=1,
                               optimizers=("bo", "random"))
    run_campaign(cfg, tmp_path / "run", workers=1)
    second = json.loads((tmp_path / "run" / "subjects" / "01.json").read_text())
    assert "stage2" in second["prior"], second["prior"]
    bo = TrialStore.load(tmp_path / "run" / "optimization" / "01" / "stage2").trials
    random = TrialStore.load(tmp_path / "run" / "optimization-random" / "01" / "stage2").trials
    lent = second["prior"]["stage2"]  # the stiffness; x, y, psi are each stage 1's own
    for trials in (bo, random):
        assert {k: trials[1].params[k] for k in lent} == pytest.approx(lent)
        assert {k: trials[0].params[k] for k in lent} != pytest.approx(lent)  # the nominal
    first = TrialStore.load(tmp_path / "run" / "optimization-random" / "00" / "stage2").trials
    assert {k: first[1].params[k] for k in lent} != pytest.approx(lent)  # borrowed nothing


def test_the_twins_point_carries_the_search_it_tuned() -> None:
    """With a search by touch, stage 1's point from the twin is the twin's offsets and the
    search parameters it tuned, under stage 1's names."""
    from assemblylearn.evaluation.priors import twin_points
    from assemblylearn.optimization.space import SEARCH_PREFIX
    from assemblylearn.scenario.loader import load_scenario
    from assemblylearn.skill.skill import SubtaskParameters

    tuned = load_scenario("paper-search").search.defaults
    ins = SubtaskParameters(dx_m=0.001, search=tuned)
    pose = np.array([0.5, 0.0, 0.12, np.pi, 0.0, 0.1])
    point = twin_points({"insert": ins}, "stage1", insert_final=pose, push_final=pose,
                        k_default=np.full(6, 2500.0))
    assert point["x_m"] == pytest.approx(0.501) and point["psi_rad"] == pytest.approx(0.1)
    assert {k: v for k, v in point.items() if k.startswith(SEARCH_PREFIX)} == {
        SEARCH_PREFIX + k: pytest.approx(v) for k, v in tuned.to_dict().items()}
    assert twin_points(None, "stage1", insert_final=pose, push_final=pose,
                       k_default=np.full(6, 2500.0)) == {}


def test_a_twins_bounded_push_is_refused_where_pushes_are_not_bounded() -> None:
    """A twin's push whose force where blocked was bounded would press harder on a cell that
    bounds nothing: refused by name; where this cell bounds its pushes, it is a point."""
    from assemblylearn.errors import OptimizationError
    from assemblylearn.evaluation.priors import twin_points
    from assemblylearn.skill.skill import SubtaskParameters

    pose = np.array([0.5, 0.0, 0.12, np.pi, 0.0, 0.1])
    push = SubtaskParameters(dz_final_m=-0.01, stiffness=(2500.0, 2500.0, 1200.0, 500.0, 500.0, 500.0),
                             wiggle_amplitude_rad=0.14, max_pressing_force_n=32.0)
    kw = {"insert_final": pose, "push_final": pose, "k_default": np.full(6, 2500.0)}
    with pytest.raises(OptimizationError, match="blocked_force_fraction"):
        twin_points({"push": push}, "push", **kw)
    point = twin_points({"push": push}, "push", bounded=True, **kw)
    assert point == {"z_m": pytest.approx(0.11), "k_z_n_per_m": 1200.0, "alpha_rad": 0.14}
