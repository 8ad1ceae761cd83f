"""BO finds the success basin of a stage-1-like function in fewer trials than random search.

The function (``Stage1LikeFunction``): x, y ± 7.5 mm, ψ ± 5°; a success disc of 2 mm radius
(ψ within 4° of the hole's) in a flat, noisy penalty plateau: ≈ 4.5 % of the box, as the
pilot found on the simulator. Each seed draws its own hole and seeds both engines. Trials
until the first basin hit are counted (budget + 1 if never), the median over 10 seeds compared.
"""

from __future__ import annotations

import json
import math
import statistics

import pytest

from assemblylearn.optimization import OptimizationConfig, make_engine
from assemblylearn.optimization.testfunctions import Stage1LikeFunction

SEEDS = range(10)
BUDGET = 40


def trials_to_basin(name: str, seed: int) -> int:
    f = Stage1LikeFunction.sample(seed)
    options = OptimizationConfig(optimizer=name).engine_options(stage="stage1")  # type: ignore[arg-type]
    engine = make_engine(name, f.space, seed=seed, options=options)
    for k in range(BUDGET):
        p = engine.ask()
        engine.tell(p, f(p).value)
        if f.in_basin(p):
            return k + 1
    return BUDGET + 1


def test_the_stage1_like_function_is_shaped_as_intended() -> None:
    f = Stage1LikeFunction.sample(0)
    assert 0.035 < f.basin_fraction() < 0.06
    hole = {"x_m": f.hole_x_m, "y_m": f.hole_y_m, "psi_rad": f.hole_psi_rad}
    far = {"x_m": f.space["x_m"].low, "y_m": f.space["y_m"].low, "psi_rad": f.hole_psi_rad}
    assert f(hole).value > -1.2 and f(hole).status == "success"
    assert f(far).value < -15.0 and f(far).penalized
    assert f(far).value < -20.0 * math.exp(-1.0)  # below the BO engine's penalty level
    assert f(far).value == f(dict(far)).value  # the same parameters give the same J


def compare(seeds: range) -> dict[str, object]:
    bo = [trials_to_basin("bo", s) for s in seeds]
    rnd = [trials_to_basin("random", s) for s in seeds]
    return {"seeds": len(seeds), "budget": BUDGET, "bo_median": statistics.median(bo),
            "random_median": statistics.median(rnd),
            "bo_missed": sum(b > BUDGET for b in bo), "random_missed": sum(r > BUDGET for r in rnd),
            "bo_trials": bo if len(seeds) <= 10 else None, "random_trials": rnd if len(seeds) <= 10 else None}


@pytest.mark.slow
def test_bo_reaches_the_basin_in_fewer_trials_than_random_search() -> None:
    result = compare(SEEDS)
    print("\nBO vs random, trials to the basin:", json.dumps(result))
    assert result["bo_median"] < result["random_median"]  # type: ignore[operator]


@pytest.mark.slow
def test_the_advantage_holds_over_many_seeds() -> None:
    # before its first success BO only takes Sobol points (no GP fit), so many seeds are cheap;
    # 200 seeds make the comparison statistically meaningful (10 seeds alone are not)
    result = compare(range(100, 300))
    print("\nBO vs random over 200 seeds:", json.dumps(result))
    assert result["bo_median"] < result["random_median"]  # type: ignore[operator]
    assert result["bo_missed"] < result["random_missed"]  # type: ignore[operator]
