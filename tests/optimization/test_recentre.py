"""Stage 1's re-centring: after a success its search found away from where it aimed, the
next trial aims where the search found the hole (``optimization.recentre``)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from assemblylearn.errors import ConfigError, OptimizationError
from assemblylearn.optimization import TrialOutcome, TrialStore, run_optimization
from assemblylearn.optimization.config import OptimizationConfig, Stage1Config
from assemblylearn.optimization.costs import FOUND_TERMS
from assemblylearn.optimization.recentre import recentred, recentring, stage1_recentring
from assemblylearn.optimization.trial import TrialEntry
from tests.optimization.helpers import SPACE, header_for, small_engine

# the hole, 3 mm and 4 mm from the box's centre (0.45, −0.02) and turned 1.2° from ψ = 0.1
HOLE = {"x_m": 0.453, "y_m": -0.024, "psi_rad": 0.1 + math.radians(1.2)}
SEARCH_RADIUS_M = 0.006  # a trial aimed this close finds the hole; farther, it gives up
MIN_SHIFT_M = 0.001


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
    first = _entry(aim, searched(aim))
    assert propose([first]) is not None
    straight = _entry(HOLE, searched(HOLE), 1)
    assert propose([first, straight, _entry(far, searched(far), 2)]) is None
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
    at_hole = [t for t in trials if all(abs(t.params[k] - HOLE[k]) < 1e-9 for k in HOLE)]
    assert len(at_hole) == 1  # proposed once; then the engine goes on
    # without re-centring the engine alone never lands on the hole within this budget
    plain = _run(tmp_path / "p", optimizer, 9, propose=False)
    assert plain.best is not None and plain.best.value < -0.5


def test_a_resumed_stage_proposes_what_the_uninterrupted_one_did(tmp_path: Path) -> None:
    whole = _run(tmp_path / "a", "bo", 8)
    _run(tmp_path / "b", "bo", 3)
    resumed = _run(tmp_path / "b", "bo", 8, resume=True)
    assert [t.params for t in resumed.trials] == [t.params for t in whole.trials]


def test_an_engine_that_must_be_told_its_own_suggestions_refuses_a_proposal(tmp_path: Path) -> None:
    with pytest.raises(OptimizationError, match="no trial can be proposed"):
        _run(tmp_path / "c", "cma", 4)


def test_recentring_is_off_by_default_needs_a_search_and_keeps_old_digests() -> None:
    assert stage1_recentring(SPACE, Stage1Config(), searches=True) is None
    on = Stage1Config(recentre=True)
    assert stage1_recentring(SPACE, on, searches=True) is not None
    with pytest.raises(OptimizationError, match=r"recentre.*\[search\] is not enabled"):
        stage1_recentring(SPACE, on, searches=False)
    with pytest.raises(ConfigError, match="recentre_min_m"):
        Stage1Config(recentre=True, recentre_min_m=0.0)
    off, moved = OptimizationConfig(), OptimizationConfig(stage1=on)
    assert off.stage_digest("stage1") != moved.stage_digest("stage1")
    assert off.stage_digest("stage2") == moved.stage_digest("stage2")
