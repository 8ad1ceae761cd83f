"""A stage stops when what it would return is settled; its budget is a cap."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from assemblylearn.errors import ConfigError
from assemblylearn.optimization import TrialStore, run_optimization
from assemblylearn.optimization.config import OptimizationConfig, StopConfig
from assemblylearn.optimization.journal import JOURNAL_FILE, STOPPED_EVENT
from assemblylearn.optimization.stopping import stop_check
from tests.optimization.helpers import (
    OPTIMUM_UNIT,
    SPACE,
    header_for,
    small_engine,
    smooth_objective,
)

CAP = 40
SETTLED = StopConfig(rule="settled", min_trials=1, patience=3)


def _run(directory: Path, seed: int, budget: int, stop: StopConfig, *, resume: bool = False):
    engine = small_engine("bo", seed)
    with TrialStore.open(directory, header_for("bo", seed), resume=resume) as store:
        return run_optimization(SPACE, smooth_objective, engine, store, budget,
                                stop=stop_check(stop, SPACE, "observed", seed=seed,
                                                n_design=engine.n_design))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_settled_stage_stops_before_its_cap_near_the_optimum(tmp_path: Path, seed: int) -> None:
    res = _run(tmp_path / "s", seed, CAP, SETTLED)
    assert len(res.trials) < CAP and res.stopped.startswith("settled")
    best = max(res.trials, key=lambda t: t.value)
    # J = −10 ‖u − u*‖² (+ a 0.01 ripple): within 0.1 of the optimum's J, 1 % of the bowl
    assert best.value >= -0.1
    assert np.linalg.norm(SPACE.to_unit(best.params) - OPTIMUM_UNIT) <= 0.1
    # nothing settles while the engine is still on its space-filling design
    assert len(res.trials) >= small_engine("bo", seed).n_design + SETTLED.patience


def test_a_stopped_stage_stays_stopped_and_a_raised_cap_goes_on_where_it_stopped(
        tmp_path: Path) -> None:
    first = _run(tmp_path / "s", 0, CAP, SETTLED)
    n = len(first.trials)
    again = _run(tmp_path / "s", 0, CAP, SETTLED, resume=True)
    assert len(again.trials) == n and again.stopped == first.stopped
    lines = [json.loads(x) for x in (tmp_path / "s" / JOURNAL_FILE).read_text().splitlines()]
    stops = [x for x in lines if x["event"] == STOPPED_EVENT]
    assert [x["after"] for x in stops] == [n]  # journaled once
    assert TrialStore.load(tmp_path / "s").stopped == (n, first.stopped)
    # under the fixed rule the same store goes on to the cap with the suggestions an
    # uninterrupted fixed run makes: the rule changes how many trials run, not which
    more = _run(tmp_path / "s", 0, n + 3, StopConfig(), resume=True)
    fixed = _run(tmp_path / "f", 0, n + 3, StopConfig())
    assert [t.params for t in more.trials] == [t.params for t in fixed.trials]
    assert more.stopped == fixed.stopped == ""
    assert TrialStore.load(tmp_path / "s").stopped is None  # it went on: no longer stopped


def test_the_fixed_rule_leaves_the_stages_as_they_were() -> None:
    assert stop_check(StopConfig(), SPACE, "model", seed=0) is None
    base = OptimizationConfig()
    settled = dataclasses.replace(base, stop=SETTLED)
    assert all(base.stage_digest(s) == settled.stage_digest(s) for s in ("stage1", "stage2", "push"))


def test_a_stop_rule_is_checked() -> None:
    with pytest.raises(ConfigError, match=r"stop.rule: expected one of \['fixed', 'settled'\]"):
        StopConfig(rule="early")
    with pytest.raises(ConfigError, match=r"stop\.patience"):
        StopConfig(patience=0)


def test_an_interrupted_trial_is_finished_before_the_rule_is_asked(tmp_path: Path) -> None:
    first = _run(tmp_path / "s", 0, CAP, SETTLED)
    n = len(first.trials)
    # trial n started (say under the fixed rule, with a raised cap) and the process died
    engine = small_engine("bo", 0)
    with TrialStore.open(tmp_path / "s", header_for("bo", 0), resume=True) as store:
        engine.replay([(t.params, t.value) for t in store.trials])
        started = engine.ask()
        store.begin(n, started)
    # resumed under the rule, which had stopped the stage after n: the started trial runs
    # (it may change what the stage returns, and the rule then decides anew)
    again = _run(tmp_path / "s", 0, CAP, SETTLED, resume=True)
    assert again.n_rerun == 1 and again.trials[n].params == started
    assert len(again.trials) > n and again.stopped
    assert TrialStore.load(tmp_path / "s").stopped == (len(again.trials), again.stopped)


def _entries(values: list[float], failed: set[int] = frozenset()) -> list:  # type: ignore[assignment]
    from assemblylearn.optimization.trial import TrialEntry

    rng = np.random.default_rng(0)
    return [TrialEntry(index=i, params=SPACE.from_unit(rng.random(SPACE.dim)), value=v,
                       terms={}, status="success", reason="", penalized=i in failed,
                       record_file=None) for i, v in enumerate(values)]


def test_under_small_caps_a_recommendation_that_survives_patience_trials_stops_the_stage(
        ) -> None:
    """wait_for_design = false, ei_test = false: the stage stops after the first trial n
    (n >= min_trials) that ends ``patience`` trials none of which displaced the success it
    would return, whatever the engine's design; never on a failure."""
    rule = StopConfig(rule="settled", min_trials=4, patience=3, wait_for_design=False,
                      ei_test=False)
    check = stop_check(rule, SPACE, "observed", seed=0, n_design=20)
    assert check is not None
    trials = _entries([-1.0, -3.0, -2.5, -4.0, -0.5, -2.0, -3.0, -1.5])
    verdicts = [check(trials[:n]) for n in range(1, len(trials) + 1)]
    # the nominal held through trials 1-3: stop after 4
    assert [bool(v) for v in verdicts[:4]] == [False, False, False, True]
    assert "trial 0" in verdicts[3]
    # trial 4 displaced it: not before 3 more trials held trial 4
    later = [check(trials[:n]) for n in range(5, 9)]
    assert [bool(v) for v in later] == [False, False, False, True] and "trial 4" in later[3]
    # a stage whose every trial failed never settles (it returns its nominal point)
    failing = _entries([-9.0] * 8, failed=set(range(8)))
    fresh = stop_check(rule, SPACE, "observed", seed=0, n_design=20)  # one per stage
    assert fresh is not None and not any(fresh(failing[:n]) for n in range(1, 9))
    # waiting for the design keeps the same stage going
    waiting = stop_check(dataclasses.replace(rule, wait_for_design=True), SPACE, "observed",
                         seed=0, n_design=20)
    assert waiting is not None and not any(waiting(trials[:n]) for n in range(1, 9))
    with pytest.raises(ConfigError, match=r"stop\.ei_test"):
        StopConfig(ei_test=1)  # type: ignore[arg-type]


def test_a_twins_point_that_succeeded_in_each_of_its_runs_stops_the_stage() -> None:
    """prior_runs: the first ``n_prior`` trials are the twin's point's runs; the stage stops
    once each of them succeeded, whatever ``min_trials``. One failed run leaves the stage to
    the ordinary rule; without a twin's point (``n_prior`` 0) nothing changes."""
    rule = StopConfig(rule="settled", min_trials=4, patience=3, wait_for_design=False,
                      ei_test=False, prior_runs=2)
    ordinary = dataclasses.replace(rule, prior_runs=None)

    def verdicts(stop: StopConfig, trials: list, n_prior: int) -> list[str]:
        check = stop_check(stop, SPACE, "observed", seed=0, n_design=20, n_prior=n_prior)
        assert check is not None
        return [check(trials[:n]) for n in range(1, len(trials) + 1)]

    held = _entries([-1.0, -1.1, -3.0, -2.5, -4.0])
    got = verdicts(rule, held, 2)
    assert [bool(v) for v in got[:2]] == [False, True]
    assert "each of its 2 runs" in got[1]
    # the same trials without a twin's point, or without the option: min_trials and patience
    for stop, n_prior in ((rule, 0), (ordinary, 2)):
        assert [bool(v) for v in verdicts(stop, held, n_prior)] == [False] * 3 + [True, True]
    # a run of the twin's point failed: it never stops the stage, which goes on as before
    failed = _entries([-1.0, -9.0, -3.0, -2.5, -4.0, -3.5], failed={1})
    got = verdicts(rule, failed, 2)
    assert "twin" not in "".join(got) and got == verdicts(ordinary, failed, 2)
    with pytest.raises(ConfigError, match=r"stop\.prior_runs: expected an integer"):
        StopConfig(rule="settled", prior_runs=0)
    with pytest.raises(ConfigError, match=r"stop\.prior_runs: needs rule"):
        StopConfig(prior_runs=1)
