"""Stage 1's re-centring: after a success its search found away from where it aimed, the
next trial aims where the search found the hole (``optimization.recentre``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from assemblylearn.errors import ConfigError, OptimizationError
from assemblylearn.optimization import TrialOutcome, TrialStore, make_engine, run_optimization
from assemblylearn.optimization.config import OptimizationConfig, Stage1Config
from assemblylearn.optimization.costs import FOUND_TERMS
from assemblylearn.optimization.journal import JOURNAL_FILE
from assemblylearn.optimization.recentre import recentred, recentring, stage1_recentring
from assemblylearn.optimization.trial import TrialEntry
from tests.optimization.helpers import SPACE, header_for, small_engine

# the hole, 3 mm and 4 mm from the box's centre (0.45, −0.02) and turned 1.2° from ψ = 0.1
HOLE = {"x_m": 0.453, "y_m": -0.024, "psi_rad": 0.1 + math.radians(1.2)}
SEARCH_RADIUS_M = 0.006  # a trial aimed this close finds the hole; farther, it gives up
MIN_SHIFT_M = 0.001
# the default config's stage 1 and push digests, as stores made before re-centring and the
# push's bound recorded them (at 4ad3ca2)
PAPER_STAGE1_DIGEST = "2c19cec52fa1b1fb3d0d99810cab30f4b0738829222c1680999d9da5be4a9680"
PAPER_PUSH_DIGEST = "92f460d81496d016570180c279661c1e152566a35191700ebffcfc49e477b287"


def searched(params: dict[str, float]) -> TrialOutcome:
    """A synthetic insertion that searches: found within SEARCH_RADIUS_M of the hole, with
    J falling with the distance it had to search; the found terms as the verified J#2's."""
    dx, dy = HOLE["x_m"] - params["x_m"], HOLE["y_m"] - params["y_m"]
    d = math.hypot(dx, dy)
    if d > SEARCH_RADIUS_M:
        return TrialOutcome(value=-10.0, terms={"L": 1.0}, status="failed",
                            reason="search: no hole", penalized=True)
    found = dict(zip(FOUND_TERMS, (dx, dy, HOLE["psi_rad"] - params["psi_rad"]), strict=True))
    return TrialOutcome(value=-d / 0.001, terms={"L": 0.0, **found})


def _entry(params: dict[str, float], outcome: TrialOutcome, index: int = 0) -> TrialEntry:
    return TrialEntry(index=index, params=params, value=outcome.value, terms=dict(outcome.terms),
                      status=outcome.status, reason=outcome.reason, penalized=outcome.penalized,
                      record_file=None)


def _run(directory: Path, optimizer: str, budget: int, *, resume: bool = False,
         propose: bool = True):
    with TrialStore.open(directory, header_for(optimizer, 3), resume=resume) as store:
        return run_optimization(SPACE, searched, small_engine(optimizer, 3), store, budget,
                                propose=recentring(SPACE, MIN_SHIFT_M) if propose else None)


def test_a_success_found_away_from_its_aim_is_moved_onto_the_hole() -> None:
    aim = {"x_m": 0.45, "y_m": -0.02, "psi_rad": 0.1}
    point = recentred(_entry(aim, searched(aim)), SPACE, MIN_SHIFT_M)
    assert point is not None
    assert all(point[k] == pytest.approx(HOLE[k], abs=1e-12) for k in HOLE)
    # aimed within the minimum shift: nothing to move
    near = {"x_m": HOLE["x_m"] - 0.0007, "y_m": HOLE["y_m"], "psi_rad": 0.1}
    assert recentred(_entry(near, searched(near)), SPACE, MIN_SHIFT_M) is None
    # a failure, or a success the cost penalised, says nothing of where the hole is
    far = {"x_m": 0.4426, "y_m": -0.0126, "psi_rad": 0.1}
    assert recentred(_entry(far, searched(far)), SPACE, MIN_SHIFT_M) is None
    ok = searched(aim)
    penalised = TrialOutcome(value=ok.value, terms=ok.terms, penalized=True)
    assert recentred(_entry(aim, penalised), SPACE, MIN_SHIFT_M) is None
    # a success without a search's terms (the paper's J#2) proposes nothing
    plain = TrialOutcome(value=-1.0, terms={"L": 0.0})
    assert recentred(_entry(aim, plain), SPACE, MIN_SHIFT_M) is None
    # the cost's verdict counts, never the simulator's (a trial's status)
    judged = TrialOutcome(value=ok.value, terms=ok.terms, status="failed", reason="not meshed")
    assert recentred(_entry(aim, judged), SPACE, MIN_SHIFT_M) == point


def test_once_a_trial_went_straight_in_nothing_more_is_proposed() -> None:
    propose = recentring(SPACE, MIN_SHIFT_M)
    aim = {"x_m": 0.45, "y_m": -0.02, "psi_rad": 0.1}
    far = {"x_m": 0.449, "y_m": -0.025, "psi_rad": 0.09}
    first, last = _entry(aim, searched(aim)), _entry(far, searched(far), 2)
    assert propose([first]) is not None and propose([first, last]) is not None
    # the hole reached at another ψ than the last trial's: only having gone in stops it
    straight = _entry({**HOLE, "psi_rad": 0.11}, searched({**HOLE, "psi_rad": 0.11}), 1)
    assert recentred(last, SPACE, MIN_SHIFT_M) != straight.params
    assert propose([first, straight, last]) is None
    # and never a point a trial already ran at
    assert propose([_entry(HOLE, searched(far), 0), _entry(far, searched(far), 1)]) is None


def test_a_hole_beyond_the_box_is_aimed_at_from_its_edge() -> None:
    edge_x = SPACE.parameters[0].high
    aim = {"x_m": edge_x - 0.002, "y_m": -0.02, "psi_rad": 0.1}
    out = TrialOutcome(value=-1.0, terms={"L": 0.0, "found_dx_m": 0.005, "found_dy_m": 0.0})
    point = recentred(_entry(aim, out), SPACE, MIN_SHIFT_M)
    assert point is not None and point["x_m"] == edge_x and point["psi_rad"] == 0.1
    # already on the edge: the move is clipped away, so nothing is proposed
    on_edge = {**aim, "x_m": edge_x}
    assert recentred(_entry(on_edge, out), SPACE, MIN_SHIFT_M) is None


@pytest.mark.parametrize("optimizer", ["random", "bo"])
def test_the_trial_after_a_found_hole_aims_at_it_once(tmp_path: Path, optimizer: str) -> None:
    res = _run(tmp_path / "s", optimizer, 9)
    trials = res.trials
    first = next(t for t in trials if t.status == "success")
    assert math.hypot(first.terms["found_dx_m"], first.terms["found_dy_m"]) > MIN_SHIFT_M
    after = trials[first.index + 1]
    assert all(after.params[k] == pytest.approx(HOLE[k], abs=1e-9) for k in HOLE)
    assert after.value == pytest.approx(0.0, abs=1e-9)  # straight into the hole
    assert res.best is not None and res.best.index == after.index
    # once in, nothing more is proposed: every later success is the engine's own point
    for t in trials[after.index + 1:]:
        if not t.penalized:
            assert t.params != recentred(trials[t.index - 1], SPACE, MIN_SHIFT_M)
    # the journal marks the proposed trial, and it alone
    starts = [json.loads(x) for x in (tmp_path / "s" / JOURNAL_FILE).read_text().splitlines()
              if '"start"' in x]
    assert [x["index"] for x in starts if x.get("proposed")] == [after.index]


@pytest.mark.parametrize("optimizer", ["random", "bo"])
def test_a_resumed_stage_proposes_what_the_uninterrupted_one_did(tmp_path: Path,
                                                                  optimizer: str) -> None:
    whole = _run(tmp_path / "a", optimizer, 8)
    cuts = range(1, 8) if optimizer == "random" else (2, 3, 5)
    for cut in cuts:
        _run(tmp_path / f"b{cut}", optimizer, cut)
        resumed = _run(tmp_path / f"b{cut}", optimizer, 8, resume=True)
        assert [t.params for t in resumed.trials] == [t.params for t in whole.trials], cut


def test_a_proposal_waits_for_the_given_points_and_resumes_mid_trial(tmp_path: Path) -> None:
    """Given points (a twin's, the nominal one) run first, proposal or not; a trial killed
    while running a proposed point is run again with it."""
    given = [{"x_m": 0.45, "y_m": -0.02, "psi_rad": 0.1}, {"x_m": 0.449, "y_m": -0.021, "psi_rad": 0.1}]

    def run(directory: Path, budget: int, objective=searched, resume: bool = False):
        engine = make_engine("random", SPACE, seed=3, initial=given)
        with TrialStore.open(directory, header_for("random", 3), resume=resume) as store:
            return run_optimization(SPACE, objective, engine, store, budget,
                                    propose=recentring(SPACE, MIN_SHIFT_M))

    whole = run(tmp_path / "w", 5).trials
    assert [t.params for t in whole[:2]] == given  # trial 0 found the hole, trial 1 still given
    assert all(whole[2].params[k] == pytest.approx(given[1][k] + d, abs=1e-12) for k, d in zip(
        ("x_m", "y_m"), (whole[1].terms["found_dx_m"], whole[1].terms["found_dy_m"]), strict=True))

    class Killed(Exception):
        pass

    def dies_in_trial_2(params: dict[str, float]) -> TrialOutcome:
        if params == whole[2].params:
            raise Killed
        return searched(params)

    with pytest.raises(Killed):
        run(tmp_path / "k", 5, dies_in_trial_2)
    assert TrialStore.load(tmp_path / "k").pending is not None
    again = run(tmp_path / "k", 5, resume=True)
    assert [t.params for t in again.trials] == [t.params for t in whole] and again.n_rerun == 1


def test_an_engine_that_must_be_told_its_own_suggestions_refuses_a_proposal(tmp_path: Path) -> None:
    with pytest.raises(OptimizationError, match="no trial can be proposed"):
        _run(tmp_path / "c", "cma", 4)


def test_recentring_is_off_by_default_needs_a_search_and_keeps_old_digests() -> None:
    from assemblylearn.optimization.cost_config import InsertionCostConfig

    on = Stage1Config(recentre=True)
    verified = InsertionCostConfig(variant="verified")
    assert stage1_recentring(SPACE, OptimizationConfig(insertion_cost=verified), True) is None
    cfg = OptimizationConfig(stage1=on, insertion_cost=verified)
    assert stage1_recentring(SPACE, cfg, searches=True) is not None
    for bad, searches in ((cfg, False), (OptimizationConfig(stage1=on), True)):
        with pytest.raises(OptimizationError, match=r"recentre.*\[search\] enabled.*verified"):
            stage1_recentring(SPACE, bad, searches=searches)
    with pytest.raises(ConfigError, match="recentre_min_m"):
        Stage1Config(recentre=True, recentre_min_m=0.0)
    # an engine that takes only its own suggestions is refused when the config is made
    for name in ("cma", "tpe"):
        with pytest.raises(ConfigError, match=f"recentre: the '{name}' engine"):
            OptimizationConfig(optimizer=name, stage1=on)
    off, moved = OptimizationConfig(), OptimizationConfig(stage1=on)
    assert off.stage_digest("stage1") != moved.stage_digest("stage1")
    assert off.stage_digest("stage2") == moved.stage_digest("stage2")
    # re-centring off leaves the digest a store made before re-centring existed recorded
    assert off.stage_digest("stage1") == PAPER_STAGE1_DIGEST
    assert off.stage_digest("push") == PAPER_PUSH_DIGEST
