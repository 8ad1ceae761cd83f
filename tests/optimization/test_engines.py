"""The four engines behind ask/tell: they improve on a smooth function, are deterministic
given their seed, rebuild from a history, and leave the global random states alone."""

from __future__ import annotations

import numpy as np
import pytest

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization import BoConfig, CmaConfig, make_engine
from assemblylearn.optimization.engine import Engine
from tests.optimization.helpers import SPACE, smooth_value

ENGINES = ("random", "bo", "cma", "tpe")
# budget, and the best J each must reach (the bowl's maximum is 0; a uniform point scores
# about −10 · 3 · (1/12 + 0.04) ≈ −3.7 on average)
BUDGET = {"random": 30, "bo": 20, "cma": 40, "tpe": 30}
REACH = {"random": -0.5, "bo": -0.05, "cma": -0.5, "tpe": -0.1}


def run(engine: Engine, n: int) -> tuple[list[dict[str, float]], list[float]]:
    asked, values = [], []
    for _ in range(n):
        p = engine.ask()
        v = smooth_value(SPACE, p)
        engine.tell(p, v)
        asked.append(p)
        values.append(v)
    return asked, values


@pytest.mark.parametrize("name", ENGINES)
def test_engine_improves_on_a_smooth_function(name: str) -> None:
    _, values = run(make_engine(name, SPACE, seed=0), BUDGET[name])
    print(f"{name}: best of first 5 {max(values[:5]):.3f}, best {max(values):.4f}")
    assert max(values) >= REACH[name]
    assert max(values) > max(values[:5])
    if name != "random":
        # the engines that learn sample better points at the end than at the start
        assert np.mean(values[-10:]) > np.mean(values[:10])


@pytest.mark.parametrize("name", ENGINES)
def test_same_seed_same_sequence_other_seed_other_sequence(name: str) -> None:
    n = 9 if name == "bo" else 12
    a, va = run(make_engine(name, SPACE, seed=3), n)
    b, vb = run(make_engine(name, SPACE, seed=3), n)
    c, _ = run(make_engine(name, SPACE, seed=4), n)
    assert a == b and va == vb
    assert a != c
    for p in a:
        assert SPACE.contains(p)


@pytest.mark.parametrize("name", ENGINES)
def test_replay_rebuilds_the_state_of_an_uninterrupted_run(name: str) -> None:
    n = 9 if name == "bo" else 17  # cma: 17 = two generations of 7 and part of a third
    asked, values = run(make_engine(name, SPACE, seed=5), n)
    for k in (0, 4, n - 1):
        fresh = make_engine(name, SPACE, seed=5)
        fresh.replay(list(zip(asked[:k], values[:k], strict=True)))
        assert fresh.ask() == asked[k]


@pytest.mark.parametrize("name", ["cma", "tpe"])
def test_replay_refuses_a_history_the_engine_did_not_suggest(name: str) -> None:
    asked, values = run(make_engine(name, SPACE, seed=5), 3)
    fresh = make_engine(name, SPACE, seed=6)
    with pytest.raises(OptimizationError, match="written by another engine"):
        fresh.replay(list(zip(asked, values, strict=True)))


def test_ask_tell_contract() -> None:
    e = make_engine("cma", SPACE, seed=0)
    with pytest.raises(OptimizationError, match="without ask"):
        e.tell(SPACE.from_unit(np.full(3, 0.5)), -1.0)
    p = e.ask()
    with pytest.raises(OptimizationError, match="called again"):
        e.ask()
    with pytest.raises(OptimizationError, match="outstanding"):
        e.tell(SPACE.from_unit(np.full(3, 0.5)), -1.0)
    with pytest.raises(OptimizationError, match="finite"):
        e.tell(p, float("nan"))
    e.tell(p, -1.0)


def test_cma_hands_out_its_population_one_point_at_a_time() -> None:
    e = make_engine("cma", SPACE, seed=1, options=CmaConfig(popsize=4))
    from assemblylearn.optimization.cma_engine import CmaEngine

    assert isinstance(e, CmaEngine) and e.popsize == 4
    run(e, 9)
    assert e._es.countiter == 2  # two full generations told, the third under way


def test_bo_starts_with_sobol_then_uses_the_gp() -> None:
    e = make_engine("bo", SPACE, seed=2, options=BoConfig(n_initial=4))
    asked, _ = run(e, 8)
    assert e.n_sobol_fallbacks_ == 0  # the smooth bowl has structure: the GP is used

    import torch

    sobol = torch.quasirandom.SobolEngine(3, scramble=True, seed=2).draw(4, dtype=torch.float64).numpy()
    np.testing.assert_allclose([SPACE.to_unit(p) for p in asked[:4]], sobol, atol=1e-12)


def test_bo_follows_the_sobol_sequence_until_a_trial_escapes_the_penalty_band() -> None:
    e = make_engine("bo", SPACE, seed=2, options=BoConfig(n_initial=4, penalty_level=-7.0))
    rng = np.random.default_rng(0)
    asked = []
    for _ in range(8):
        p = e.ask()
        asked.append(p)
        e.tell(p, -16.0 + 0.1 * float(rng.standard_normal()))  # failures: penalty and noise
    assert e.n_plateau_suggestions_ == 4

    import torch

    sobol = torch.quasirandom.SobolEngine(3, scramble=True, seed=2).draw(8, dtype=torch.float64).numpy()
    np.testing.assert_allclose([SPACE.to_unit(p) for p in asked], sobol, atol=1e-12)
    p = e.ask()  # still Sobol point 8
    e.tell(p, -1.5)  # a success
    e.ask()
    assert e.n_plateau_suggestions_ == 5 and e.n_sobol_fallbacks_ == 0  # the GP took over


def test_engines_leave_global_random_states_alone() -> None:
    import torch

    np_outer = np.random.get_state(legacy=False)  # noqa: NPY002 - restored at the end
    torch_outer = torch.random.get_rng_state()
    try:
        np.random.seed(1234)  # noqa: NPY002 - the global state is what is being checked
        torch.manual_seed(99)
        np_before = np.random.get_state(legacy=False)  # noqa: NPY002
        torch_before = torch.random.get_rng_state().clone()
        for name in ENGINES:
            run(make_engine(name, SPACE, seed=0), 8)
        np_after = np.random.get_state(legacy=False)  # noqa: NPY002
        np.testing.assert_array_equal(np_after["state"]["key"], np_before["state"]["key"])
        assert np_after["state"]["pos"] == np_before["state"]["pos"]
        assert torch.equal(torch.random.get_rng_state(), torch_before)
    finally:
        np.random.set_state(np_outer)  # noqa: NPY002
        torch.random.set_rng_state(torch_outer)


@pytest.mark.parametrize("name", ENGINES)
def test_given_initial_points_come_first_and_resume_like_own_suggestions(name: str) -> None:
    centre = SPACE.from_unit(np.full(SPACE.dim, 0.5))
    corner = SPACE.from_unit(np.array([0.1, 0.9, 0.2]))
    n = 8 if name == "bo" else 12
    asked, values = run(make_engine(name, SPACE, seed=7, initial=[centre, corner]), n)
    assert asked[0] == centre and asked[1] == corner
    own = run(make_engine(name, SPACE, seed=7), n - 2)[0]
    if name in ("bo", "random"):  # the design after the given points is the engine's own
        assert asked[2:] == own
    for k in (1, 2, n - 1):
        fresh = make_engine(name, SPACE, seed=7, initial=[centre, corner])
        fresh.replay(list(zip(asked[:k], values[:k], strict=True)))
        assert fresh.ask() == asked[k]


def test_an_initial_point_outside_the_box_is_refused() -> None:
    outside = SPACE.from_unit(np.full(SPACE.dim, 0.5))
    outside["x_m"] += 1.0
    with pytest.raises(OptimizationError, match=r"initial point 0 .* outside the search space"):
        make_engine("random", SPACE, seed=0, initial=[outside])


@pytest.mark.parametrize("name", ["bo", "random"])
def test_a_given_point_that_is_one_of_the_engines_own_draws_is_not_run_twice(name: str) -> None:
    """A twin that ran the same space with the same engine and seed returns one of its
    design points as often as not; given it first, the engine's design skips it and is
    otherwise its own, in order, and resumes as it ran."""
    own = run(make_engine(name, SPACE, seed=3), 5)[0]
    # the twin returned its third draw (turned into a skill and back: equal to 1e-9)
    twin = {k: v * (1 + 1e-13) for k, v in own[2].items()}
    asked, values = run(make_engine(name, SPACE, seed=3, initial=[twin]), 5)
    assert asked[0] == twin
    assert asked[1:] == own[:2] + own[3:]
    fresh = make_engine(name, SPACE, seed=3, initial=[twin])
    fresh.replay(list(zip(asked[:3], values[:3], strict=True)))
    assert fresh.ask() == asked[3]
