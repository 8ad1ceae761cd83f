"""Trials the simulator's own trouble ends are abandoned: journaled, never scored nor told
to the engine, and run again with the same parameters after a new draw of the cell."""

from __future__ import annotations

import json
from pathlib import Path

from assemblylearn.optimization import TrialOutcome, TrialStore, run_optimization
from assemblylearn.optimization.journal import ABANDONED_EVENT, JOURNAL_FILE
from assemblylearn.optimization.loop import MAX_DRAWS
from tests.optimization.helpers import SPACE, header_for, small_engine, smooth_value


class FlakyCell:
    """An objective whose trials ``breaks`` fail as a simulation would on their first
    ``times`` draws; it remembers the draws it was given."""

    def __init__(self, breaks: set[int], times: int = 1) -> None:
        self.breaks, self.times = breaks, times
        self.calls = 0
        self.draw = 0
        self.trial = -1
        self.draws: list[tuple[int, int]] = []

    def redraw(self, draw: int) -> None:
        self.draw = draw

    def __call__(self, params: dict[str, float]) -> TrialOutcome:
        if self.draw == 0:  # a trial's first attempt
            self.trial += 1
        trial = self.trial
        self.draws.append((trial, self.draw))
        self.calls += 1
        value = smooth_value(SPACE, params)
        if trial in self.breaks and self.draw < self.times:
            return TrialOutcome(value=-99.0, status="abandoned",
                                reason="instability: physics diverged (MuJoCo warning)")
        return TrialOutcome(value=value, terms={"bowl": value})


def _run(path: Path, cell: FlakyCell, budget: int) -> list[float]:
    with TrialStore.open(path, header_for("random", 3), resume=True) as store:
        res = run_optimization(SPACE, cell, small_engine("random", 3), store, budget,
                               redraw=cell.redraw)
    assert [t.index for t in res.trials] == list(range(budget))
    return [t.value for t in res.trials]


def test_an_abandoned_trial_is_run_again_with_a_new_draw_and_never_scored(tmp_path: Path) -> None:
    clean = _run(tmp_path / "clean", FlakyCell(set()), 6)
    cell = FlakyCell({2, 4})
    values = _run(tmp_path / "flaky", cell, 6)
    assert values == clean  # the engine never saw the abandoned attempts
    assert (2, 1) in cell.draws and (4, 1) in cell.draws and cell.calls == 8
    lines = [json.loads(x) for x in (tmp_path / "flaky" / JOURNAL_FILE).read_text().splitlines()]
    gone = [ln for ln in lines if ln["event"] == ABANDONED_EVENT]
    assert [ln["index"] for ln in gone] == [2, 4] and "physics diverged" in gone[0]["reason"]
    snapshot = TrialStore.load(tmp_path / "flaky")
    assert all(t.status != "abandoned" and t.value > -99 for t in snapshot.trials)
    assert snapshot.n_abandoned == 2 and sorted(snapshot.abandoned) == [2, 4]  # for reports
    # resumed, the store knows what was abandoned: nothing runs again, the counts stay
    with TrialStore.open(tmp_path / "flaky", header_for("random", 3), resume=True) as store:
        assert store.abandoned_of(2) == 1 and store.abandoned_of(3) == 0
        res = run_optimization(SPACE, cell, small_engine("random", 3), store, 6,
                               redraw=cell.redraw)
    assert res.n_abandoned == 2 and cell.calls == 8


def test_a_trial_that_breaks_on_every_draw_is_scored_as_failed(tmp_path: Path) -> None:
    cell = FlakyCell({1}, times=10)
    _run(tmp_path / "s", cell, 3)
    assert [d for t, d in cell.draws if t == 1] == list(range(MAX_DRAWS + 1))
    trial = TrialStore.load(tmp_path / "s").trials[1]
    assert trial.status == "failed" and trial.value == -99.0 and "diverged" in trial.reason


def test_without_a_redraw_an_abandoned_outcome_is_scored(tmp_path: Path) -> None:
    cell = FlakyCell({0})
    with TrialStore.open(tmp_path / "s", header_for("random", 3), resume=False) as store:
        res = run_optimization(SPACE, cell, small_engine("random", 3), store, 2)
    assert res.trials[0].status == "failed" and res.n_abandoned == 0 and cell.calls == 2
