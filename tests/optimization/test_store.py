"""The trial store: what it writes, resuming, and every way of opening it wrongly.

A failing open must leave the store byte for byte as it was.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from assemblylearn.errors import OptimizationError
from assemblylearn.optimization import (
    OptimizationConfig,
    StoreHeader,
    TrialOutcome,
    TrialStore,
    insertion_stage1_space,
    run_optimization,
)
from assemblylearn.optimization.journal import CHAIN, HEADER_FILE, JOURNAL_FILE
from assemblylearn.optimization.journal import chained as next_link
from assemblylearn.seam.record import load_trial_record
from tests.optimization.helpers import SPACE, header_for, run_into, small_engine, smooth_objective


def snapshot(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}


def journal_lines(directory: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (directory / JOURNAL_FILE).read_text().splitlines()]


def chained(directory: Path, *events: dict[str, object]) -> bytes:
    """Journal lines for ``events`` that continue the store's checksum chain, as the store
    itself would write them."""
    previous, out = str(journal_lines(directory)[-1][CHAIN]), b""
    for e in events:
        previous = next_link(previous, e)
        out += (json.dumps({**e, CHAIN: previous}) + "\n").encode()
    return out


def unchained(lines: list[bytes]) -> list[bytes]:
    """A journal's lines as written before the checksum chain existed."""
    out = []
    for line in lines:
        obj = json.loads(line)
        obj.pop(CHAIN, None)
        out.append(json.dumps(obj).encode())
    return out


def test_every_trial_is_journaled_before_and_after_with_its_record(tmp_path: Path) -> None:
    res = run_into(tmp_path / "s", "random", 0, 4, resume=False)
    lines = journal_lines(tmp_path / "s")
    assert [(x["event"], x["index"]) for x in lines] == [(e, i) for i in range(4) for e in ("start", "end")]
    for i, t in enumerate(res.trials):
        assert lines[2 * i]["params"] == t.params
        assert lines[2 * i + 1]["value"] == t.value and lines[2 * i + 1]["record"] == f"trial-{i:04d}.h5"
        rec = load_trial_record(tmp_path / "s" / t.record_file)  # type: ignore[operator]
        assert rec.x_pos[0, 0] == t.value
    header = json.loads((tmp_path / "s" / HEADER_FILE).read_text())
    assert header["optimizer"] == "random" and header["seed"] == 0
    assert header["space"] == SPACE.to_json()
    assert header["config_hash"] == OptimizationConfig(optimizer="random").stage_digest("stage1")
    # each end line keeps its record's summary, which outlives the record's arrays
    assert all(line["summary"] == {} for line in lines if line["event"] == "end")
    assert res.best == max(res.trials, key=lambda t: t.value)


def test_resume_extends_a_finished_optimization_without_repeating(tmp_path: Path) -> None:
    first = run_into(tmp_path / "s", "random", 0, 3, resume=False)
    more = run_into(tmp_path / "s", "random", 0, 6)
    ref = run_into(tmp_path / "ref", "random", 0, 6, resume=False)
    assert more.n_resumed == 3 and more.trials[:3] == first.trials
    assert [t.params for t in more.trials] == [t.params for t in ref.trials]
    # a budget already reached runs nothing
    again = run_into(tmp_path / "s", "random", 0, 4)
    assert again.trials == more.trials[:4] and again.n_rerun == 0  # its first 4: what budget 4 runs


def test_a_failing_objective_leaves_its_trial_running_and_resume_reruns_it(tmp_path: Path) -> None:
    calls: list[dict[str, float]] = []

    def flaky(params: dict[str, float]) -> TrialOutcome:
        calls.append(params)
        if len(calls) == 3:
            raise RuntimeError("robot lost power")
        return smooth_objective(params)

    with pytest.raises(RuntimeError, match="lost power"):
        run_into(tmp_path / "s", "random", 1, 5, flaky, resume=False)
    assert journal_lines(tmp_path / "s")[-1]["event"] == "start"
    snap = TrialStore.load(tmp_path / "s")
    assert len(snap.trials) == 2 and snap.pending is not None and snap.pending.index == 2
    res = run_into(tmp_path / "s", "random", 1, 5, flaky)
    assert calls[3] == calls[2]  # the interrupted trial again, with its parameters
    assert res.n_rerun == 1 and [t.attempts for t in res.trials] == [1, 1, 2, 1, 1]
    ref = run_into(tmp_path / "ref", "random", 1, 5, resume=False)
    assert [t.value for t in res.trials] == [t.value for t in ref.trials]


@pytest.mark.parametrize("change", ["optimizer", "seed", "space", "config"])
def test_opening_a_store_of_another_run_is_refused_and_changes_nothing(tmp_path: Path, change: str) -> None:
    run_into(tmp_path / "s", "random", 0, 2, resume=False)
    before = snapshot(tmp_path / "s")
    good = header_for("random", 0)
    other = {
        "optimizer": header_for("tpe", 0),
        "seed": header_for("random", 1),
        "space": header_for("random", 0, insertion_stage1_space(x_m=0.46, y_m=-0.02, psi_rad=0.1)),
        "config": StoreHeader(optimizer="random", seed=0, space=SPACE, config_hash="0" * 64),
    }[change]
    assert other != good
    with pytest.raises(OptimizationError, match="belongs to another run") as err:
        TrialStore.open(tmp_path / "s", other, resume=True)
    assert change.replace("config", "config hash").replace("space", "search space") in str(err.value)
    assert snapshot(tmp_path / "s") == before


def test_an_existing_store_needs_resume(tmp_path: Path) -> None:
    run_into(tmp_path / "s", "random", 0, 2, resume=False)
    before = snapshot(tmp_path / "s")
    with pytest.raises(OptimizationError, match=r"already holds an optimization .* 2 finished trials"):
        TrialStore.open(tmp_path / "s", header_for("random", 0), resume=False)
    assert snapshot(tmp_path / "s") == before


def test_the_loop_refuses_an_engine_of_another_run_and_a_bad_budget(tmp_path: Path) -> None:
    with TrialStore.open(tmp_path / "s", header_for("random", 0)) as store:
        with pytest.raises(OptimizationError, match="seed 0 ≠ engine seed 1"):
            run_optimization(SPACE, smooth_objective, small_engine("random", 1), store, 3)
        for budget in (0, -1):
            with pytest.raises(OptimizationError, match=f"positive number of trials, got {budget}$"):
                run_optimization(SPACE, smooth_objective, small_engine("random", 0), store, budget)
        assert store.trials == []


def test_a_truncated_last_line_is_an_unfinished_write(tmp_path: Path) -> None:
    d = tmp_path / "s"
    run_into(d, "random", 2, 3, resume=False)
    complete = (d / JOURNAL_FILE).read_bytes()
    # the process died while writing trial 3's start line: the trial never started
    torn = b'{"event":"start","index":3,"params":{"x_m":0.45'
    with open(d / JOURNAL_FILE, "ab") as fh:
        fh.write(torn)
    snap = TrialStore.load(d)  # reading ignores the fragment and changes nothing
    assert len(snap.trials) == 3 and snap.pending is None and snap.torn_tail_bytes == len(torn)
    assert (d / JOURNAL_FILE).read_bytes() == complete + torn

    res = run_into(d, "random", 2, 5)
    ref = run_into(tmp_path / "ref", "random", 2, 5, resume=False)
    assert [t.params for t in res.trials] == [t.params for t in ref.trials]
    assert [t.attempts for t in res.trials] == [1] * 5
    # the fragment is kept aside, the journal's complete lines are kept as they were
    assert (d / f"{JOURNAL_FILE}.torn-1").read_bytes() == torn
    assert (d / JOURNAL_FILE).read_bytes().startswith(complete)
    assert len(journal_lines(d)) == 10


def test_a_torn_end_line_reruns_the_trial(tmp_path: Path) -> None:
    d = tmp_path / "s"

    def dies_in_trial_2(params: dict[str, float]) -> TrialOutcome:
        if len(TrialStore.load(d).trials) == 2:
            raise KeyboardInterrupt
        return smooth_objective(params)

    with pytest.raises(KeyboardInterrupt):
        run_into(d, "random", 3, 4, dies_in_trial_2, resume=False)
    with open(d / JOURNAL_FILE, "ab") as fh:  # ... and its end line was cut short
        fh.write(b'{"event":"end","index":2,"val')
    res = run_into(d, "random", 3, 4)
    ref = run_into(tmp_path / "ref", "random", 3, 4, resume=False)
    assert res.n_rerun == 1 and [t.attempts for t in res.trials] == [1, 1, 2, 1]
    assert [(t.params, t.value) for t in res.trials] == [(t.params, t.value) for t in ref.trials]


def test_a_start_line_the_engine_would_not_have_written_is_refused(tmp_path: Path) -> None:
    d = tmp_path / "s"
    run_into(d, "random", 3, 2, resume=False)
    start = {"event": "start", "index": 2, "params": SPACE.from_unit([0.5] * 3)}
    with open(d / JOURNAL_FILE, "ab") as fh:
        fh.write(chained(d, start) + b'{"event":"end","index":2,"val')
    before = snapshot(d)
    with pytest.raises(OptimizationError, match="trial 2 was interrupted with"):
        run_into(d, "random", 3, 4)
    assert snapshot(d) == before  # torn fragment included: nothing was written


@pytest.mark.parametrize(("damage", "match"), [
    (lambda lines: [lines[0], b"{not json", *lines[1:]], "line 2 is not valid JSON"),
    (lambda lines: [*lines[:-1], b'{"event":"end","index":1'], "line 4 is not valid JSON"),
    (lambda lines: lines[2:], "line 1: trial 1 starts, but trial 0 is the next one"),
    (lambda lines: [lines[0], *lines[2:]], "line 2: trial 1 starts while trial 0 started with other"),
    (lambda lines: [*lines, lines[-1]], "trial 1 ends without having started"),
])
def test_a_damaged_journal_is_a_clear_error_and_is_left_alone(
        tmp_path: Path, damage: Callable[[list[bytes]], list[bytes]], match: str) -> None:
    """On a journal without checksums (as written before them), what the lines say."""
    d = tmp_path / "s"
    run_into(d, "random", 0, 2, resume=False)
    lines = unchained((d / JOURNAL_FILE).read_bytes().splitlines())
    (d / JOURNAL_FILE).write_bytes(b"\n".join(damage(lines)) + b"\n")
    before = snapshot(d)
    with pytest.raises(OptimizationError, match=match) as err:
        TrialStore.open(d, header_for("random", 0), resume=True)
    assert str(d / JOURNAL_FILE) in str(err.value)
    assert snapshot(d) == before


def test_a_store_is_written_by_one_process_at_a_time(tmp_path: Path) -> None:
    with TrialStore.open(tmp_path / "s", header_for("random", 0)):
        with pytest.raises(OptimizationError, match="in use by another process"):
            TrialStore.open(tmp_path / "s", header_for("random", 0), resume=True)
    with TrialStore.open(tmp_path / "s", header_for("random", 0), resume=True) as store:
        assert store.trials == []


def test_a_journal_without_header_is_refused(tmp_path: Path) -> None:
    d = tmp_path / "s"
    d.mkdir()
    (d / JOURNAL_FILE).write_bytes(b"")
    with pytest.raises(OptimizationError, match="no header"):
        TrialStore.open(d, header_for("random", 0), resume=True)
    assert sorted(p.name for p in d.iterdir()) == [JOURNAL_FILE]


def test_thinning_drops_the_records_it_journals_and_a_resume_keeps_the_rest(tmp_path: Path) -> None:
    res = run_into(tmp_path / "s", "random", 0, 5, resume=False)
    keep = res.best.index  # type: ignore[union-attr]
    assert TrialStore.thin(tmp_path / "s", keep={keep}) == [i for i in range(5) if i != keep]
    assert sorted(p.name for p in (tmp_path / "s").glob("trial-*.h5")) == [f"trial-{keep:04d}.h5"]
    assert journal_lines(tmp_path / "s")[-1]["event"] == "thinned"
    loaded = TrialStore.load(tmp_path / "s")
    assert [t.record_file is not None for t in loaded.trials] == [i == keep for i in range(5)]
    # values, terms and parameters stay; thinning again drops nothing
    assert [t.value for t in loaded.trials] == [t.value for t in res.trials]
    assert TrialStore.thin(tmp_path / "s", keep={keep}) == []
    more = run_into(tmp_path / "s", "random", 0, 7)  # resumes past the thinned line
    assert more.n_resumed == 5 and len(more.trials) == 7
    assert more.trials[6].record_file == "trial-0006.h5"


def test_a_store_that_keeps_no_records_journals_every_trial(tmp_path: Path) -> None:
    with TrialStore.open(tmp_path / "s", header_for("random", 0), keep_records="none") as store:
        res = run_optimization(SPACE, smooth_objective, small_engine("random", 0), store, 3)
    assert [t.record_file for t in res.trials] == [None] * 3
    assert not list((tmp_path / "s").glob("trial-*.h5"))
    with pytest.raises(OptimizationError, match="keep_records"):
        TrialStore.open(tmp_path / "t", header_for("random", 0), keep_records="some")


def test_a_thinned_line_naming_an_unfinished_trial_is_refused(tmp_path: Path) -> None:
    run_into(tmp_path / "s", "random", 0, 2, resume=False)
    with (tmp_path / "s" / JOURNAL_FILE).open("ab") as fh:
        fh.write(chained(tmp_path / "s", {"event": "thinned", "index": 5, "dropped": [5]}))
    with pytest.raises(OptimizationError, match="line 5: 'dropped' must list finished trials"):
        TrialStore.load(tmp_path / "s")


def _edit_line(directory: Path, index: int, **changes: object) -> None:
    """Change fields of journal line ``index`` (0-based) by hand, keeping its checksum."""
    lines = (directory / JOURNAL_FILE).read_bytes().splitlines()
    obj = json.loads(lines[index])
    for key, value in changes.items():
        if key == "x_m":
            obj["params"]["x_m"] = value
        else:
            obj[key] = value
    lines[index] = json.dumps(obj).encode()
    (directory / JOURNAL_FILE).write_bytes(b"\n".join(lines) + b"\n")


@pytest.mark.parametrize("edit", ["x_m", "value", "delete", "swap"])
def test_a_hand_edited_or_damaged_journal_is_refused_at_its_line(tmp_path: Path, edit: str) -> None:
    """A point moved by 10 mm, a J made the best, a line deleted, two lines swapped: each is
    found on load, at the line, before anything runs or is returned."""
    d = tmp_path / "s"
    res = run_into(d, "random", 0, 4, resume=False)
    if edit == "x_m":  # trial 1's start line
        _edit_line(d, 2, x_m=float(res.trials[1].params["x_m"]) + 0.010)
        line = 3
    elif edit == "value":  # trial 2's end line: the best J
        _edit_line(d, 5, value=0.0)
        line = 6
    else:
        lines = (d / JOURNAL_FILE).read_bytes().splitlines()
        lines = lines[:3] + lines[4:] if edit == "delete" else [*lines[:3], lines[4], lines[3], *lines[5:]]
        (d / JOURNAL_FILE).write_bytes(b"\n".join(lines) + b"\n")
        line = 4
    before = snapshot(d)
    for attempt in (lambda: TrialStore.load(d), lambda: run_into(d, "random", 0, 6)):
        with pytest.raises(OptimizationError, match=rf"line {line}: its checksum does not match"
                                                    r".*--repair"):
            attempt()
    assert snapshot(d) == before
    # --repair keeps the lines before the damage, sets the rest aside, and the optimization
    # goes on from there, as the same run would have
    done = TrialStore.repair(d)
    assert len(done) == 1 and f"kept lines 1-{line - 1}" in done[0]
    assert (d / f"{JOURNAL_FILE}.damaged-1").read_bytes() == b"\n".join(
        before[JOURNAL_FILE].splitlines()[line - 1:]) + b"\n"
    more = run_into(d, "random", 0, 4)
    ref = run_into(tmp_path / "ref", "random", 0, 4, resume=False)
    assert [(t.params, t.value) for t in more.trials] == [(t.params, t.value) for t in ref.trials]
    assert TrialStore.repair(d) == []


def test_a_deleted_or_changed_record_is_reported_and_repair_drops_it(tmp_path: Path) -> None:
    d = tmp_path / "s"
    run_into(d, "random", 0, 3, resume=False)
    (d / "trial-0001.h5").unlink()
    with pytest.raises(OptimizationError, match=r"trial-0001\.h5: trial 1's record is missing"):
        TrialStore.load(d)
    with (d / "trial-0002.h5").open("r+b") as fh:  # one bit flipped
        fh.seek(-100, 2)
        byte = fh.read(1)
        fh.seek(-100, 2)
        fh.write(bytes([byte[0] ^ 1]))
    done = TrialStore.repair(d)
    assert len(done) == 2 and "missing: dropped" in done[0] and "differs" in done[1]
    snap = TrialStore.load(d)
    assert [t.record_file for t in snap.trials] == ["trial-0000.h5", None, None]
    assert (d / "trial-0002.h5.damaged-1").exists() and len(snap.trials) == 3
