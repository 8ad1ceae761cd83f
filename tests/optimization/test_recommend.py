"""The recommendation rule: a lucky trial among failing neighbours is not returned by the
model rule, and the observed rule is the plain best J."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from assemblylearn.optimization.recommend import confirmed, rank, recommend
from assemblylearn.optimization.space import Parameter, SearchSpace
from assemblylearn.optimization.trial import TrialEntry

SPACE = SearchSpace((Parameter(name="x", low=0.0, high=1.0, unit="-"),
                     Parameter(name="y", low=0.0, high=1.0, unit="-")))


def entries(points: list[tuple[float, float, float]]) -> list[TrialEntry]:
    return [TrialEntry(index=i, params={"x": x, "y": y}, value=v, terms={}, status="success",
                       reason="", penalized=v < -5, record_file=None)
            for i, (x, y, v) in enumerate(points)]


def noisy_landscape(seed: int) -> list[tuple[float, float, float]]:
    """x < 0.5 fails (J ≈ −17) at most draws, but one trial there was lucky and scored best;
    x > 0.5 works at every draw (J ≈ −1 ± 0.1)."""
    rng = np.random.default_rng(seed)
    pts = []
    for _ in range(30):
        x, y = rng.uniform(size=2)
        v = -17.0 + rng.normal(0, 0.3) if x < 0.5 else -1.0 + rng.normal(0, 0.1)
        pts.append((float(x), float(y), float(v)))
    pts.append((0.25, 0.5, -0.4))  # the lucky draw
    pts += [(0.27, 0.52, -17.2), (0.23, 0.48, -16.9)]  # its neighbours failed
    return pts


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_model_rule_passes_over_a_lucky_trial_among_failures(seed: int) -> None:
    trials = entries(noisy_landscape(seed))
    observed = recommend(trials, SPACE, "observed")
    model = recommend(trials, SPACE, "model", seed=seed)
    assert observed is not None and observed.params["x"] == 0.25
    assert model is not None and model.params["x"] > 0.5
    # deterministic for the same trials and seed
    again = recommend(trials, SPACE, "model", seed=seed)
    assert again is not None and again.index == model.index


def test_few_or_equal_trials_fall_back_to_the_best_j() -> None:
    few = entries([(0.1, 0.1, -3.0), (0.5, 0.5, -1.0), (0.9, 0.9, -2.0)])
    assert recommend(few, SPACE, "model").index == 1  # type: ignore[union-attr]
    flat = entries([(0.1 * i, 0.1, -2.0) for i in range(8)])
    assert recommend(flat, SPACE, "model").index == 0  # type: ignore[union-attr]
    assert recommend([], SPACE, "model") is None
    with pytest.raises(ValueError, match="recommendation must be one of"):
        recommend(few, SPACE, "median")


@pytest.mark.parametrize("rule", ["observed", "model"])
def test_a_lone_success_among_failures_is_returned(rule: str) -> None:
    # 39 failures (J ≈ −12, the penalty) and one success (J ≈ −1.1): the model's floor
    # averages the success away, but a stage never returns a failure while a success exists
    rng = np.random.default_rng(3)
    pts = [(float(x), float(y), -12.0 + float(rng.normal(0, 0.5))) for x, y in rng.uniform(size=(39, 2))]
    pts.insert(16, (0.8, 0.2, -1.1))
    trials = entries(pts)
    picked = recommend(trials, SPACE, rule, seed=0)
    assert picked is not None and picked.index == 16


def test_a_penalised_trial_with_the_best_j_is_not_returned() -> None:
    # penalised is what the robot saw, not a J threshold: a failure may score above a success
    trials = entries([(0.1, 0.1, -3.0), (0.5, 0.5, -1.0), (0.9, 0.9, -2.0)])
    trials[1] = dataclasses.replace(trials[1], penalized=True)
    assert recommend(trials, SPACE, "observed").index == 2  # type: ignore[union-attr]



@pytest.mark.parametrize("rule", ["observed", "model"])
def test_a_stage_that_saw_no_success_returns_its_nominal_point(rule: str) -> None:
    """Never worse: with every trial failed, the first trial (the nominal parameters the
    stage starts from), not the failure that scored best."""
    rng = np.random.default_rng(3)
    trials = [dataclasses.replace(t, penalized=True) for t in entries(
        [(0.5, 0.5, -12.0)] + [(float(x), float(y), float(-8 - x)) for x, y in rng.uniform(size=(9, 2))])]
    assert max(trials, key=lambda t: t.value).index != 0
    assert recommend(trials, SPACE, rule).index == 0  # type: ignore[union-attr]
    assert [t.index for t in rank(trials, SPACE, rule)] == [0]


def test_rank_lists_each_parameter_set_once_best_first() -> None:
    trials = entries([(0.1, 0.1, -3.0), (0.5, 0.5, -1.0), (0.5, 0.5, -1.5), (0.9, 0.9, -2.0)])
    assert [t.index for t in rank(trials, SPACE, "observed")] == [1, 3, 0]


def test_confirmation_picks_the_candidate_that_succeeded_most_often() -> None:
    lucky, steady = entries([(0.2, 0.2, -0.5), (0.7, 0.7, -1.0)])

    def rerun(c: TrialEntry, j: int, value: float, failed: bool) -> TrialEntry:
        return dataclasses.replace(c, index=10 + j, params={**c.params, "repeat": float(j)},
                                   value=value, penalized=failed)

    reruns = [rerun(lucky, 1, -9.0, True), rerun(lucky, 2, -0.6, False),
              rerun(steady, 1, -1.1, False), rerun(steady, 2, -1.0, False)]
    assert confirmed([lucky, steady], reruns) is steady
    assert confirmed([lucky, steady], []) is lucky  # no re-runs: the better J, ranked first
    assert confirmed([], reruns) is None


def test_the_confirmation_keeps_the_nominal_push_where_it_did_better() -> None:
    """The nominal push (outside the ranges, run only in the confirmation) is returned when
    a larger share of its runs succeeded than of the best candidate's; a tie keeps the
    candidate."""
    cand, = entries([(0.7, 0.7, -1.0)])
    nominal = {"x": 1.5, "y": 0.0}

    def run(params: dict[str, float], j: int, failed: bool) -> TrialEntry:
        return dataclasses.replace(cand, index=10 + j, params={**params, "repeat": float(j)},
                                   value=-9.0 if failed else -1.2, penalized=failed)

    half = [run(cand.params, 1, True)]  # the candidate: 1 of 2
    pick = confirmed([cand], half + [run(nominal, 2, False)], reference=nominal)
    assert pick is not None and pick.params == nominal and pick.index == 12
    assert confirmed([cand], half + [run(nominal, 2, True)], reference=nominal) is cand
    tie = half + [run(nominal, 2, False), run(nominal, 3, True)]  # 1 of 2 each
    assert confirmed([cand], tie, reference=nominal) is cand
    assert confirmed([cand], half, reference=nominal) is cand  # the nominal not run yet
    assert confirmed([], [run(nominal, 2, False)], reference=nominal) is None
