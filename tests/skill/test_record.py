"""TrialRecord HDF5 storage: exact round trips, atomic writes, clear errors."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from assemblylearn.errors import RecordError
from assemblylearn.seam.record import (
    FailureKind,
    SimTruth,
    TrialRecord,
    load_trial_record,
    save_trial_record,
)


def _record(n: int = 50, failed: bool = False) -> TrialRecord:
    rng = np.random.default_rng(0)
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return TrialRecord(
        subtask="insert", t=np.arange(n) * 1e-3, x_pos=rng.normal(size=(n, 3)), x_quat=quat,
        xd_pos=rng.normal(size=(n, 3)), xd_quat=quat[::-1].copy(), f_hat=rng.normal(size=(n, 6)),
        tau=rng.normal(size=(n, 7)), q=rng.normal(size=(n, 7)), dq=rng.normal(size=(n, 7)),
        truth=SimTruth(q_scene=rng.normal(size=(n, 2)), engagement_m=rng.normal(size=n),
                       axis_error_m=rng.random(n), phase_error_rad=rng.normal(size=n),
                       final={"seated": False, "axis_error_m": 0.0123, "meshed": False}),
        status="failed" if failed else "success",
        reason="safety stop: estimated force 41.0 N above 40 N at t=0.049 s" if failed else "",
        failure_time_s=0.049 if failed else None,
        failure_kind=FailureKind.SAFETY_STOP if failed else None,
        summary={"backend": "sim"}, wall_time_s=0.5)


@pytest.mark.parametrize("failed", [False, True])
def test_round_trip_is_exact(tmp_path: Path, failed: bool) -> None:
    rec = _record(failed=failed)
    path = tmp_path / "trials" / "0001.h5"
    save_trial_record(rec, path)
    back = load_trial_record(path)
    for name in ("t", "x_pos", "x_quat", "xd_pos", "xd_quat", "f_hat", "tau", "q", "dq"):
        assert np.array_equal(getattr(back, name), getattr(rec, name)), name
    assert back.truth is not None and rec.truth is not None
    for name in ("q_scene", "engagement_m", "axis_error_m", "phase_error_rad"):
        assert np.array_equal(getattr(back.truth, name), getattr(rec.truth, name)), name
    assert back.truth.final == rec.truth.final
    assert (back.status, back.reason, back.failure_time_s) == (rec.status, rec.reason,
                                                               rec.failure_time_s)
    assert back.summary == rec.summary and back.failure_kind == rec.failure_kind
    # a real robot's record has no truth, and reads back without one
    robot = dataclasses.replace(rec, truth=None)
    save_trial_record(robot, tmp_path / "robot.h5")
    assert load_trial_record(tmp_path / "robot.h5").truth is None
    assert list(tmp_path.glob("trials/*.tmp")) == []


def test_overwrite_keeps_the_old_file_if_writing_fails(tmp_path: Path) -> None:
    path = tmp_path / "r.h5"
    save_trial_record(_record(), path)
    bad = _record()
    bad.summary = {"not json": object()}  # json.dumps raises inside the write
    with pytest.raises(TypeError):
        save_trial_record(bad, path)
    assert load_trial_record(path).status == "success"
    assert [p.name for p in tmp_path.iterdir()] == ["r.h5"]


def test_other_schema_version_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "r.h5"
    save_trial_record(_record(), path)
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(RecordError, match=r"r\.h5.*schema_version 99"):
        load_trial_record(path)


def test_not_hdf5_and_missing_files_are_clear_errors(tmp_path: Path) -> None:
    junk = tmp_path / "junk.h5"
    junk.write_text("hello")
    with pytest.raises(RecordError, match=r"junk\.h5: not an HDF5 file"):
        load_trial_record(junk)
    with pytest.raises(RecordError, match="no such trial record"):
        load_trial_record(tmp_path / "missing.h5")
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w"):
        pass
    with pytest.raises(RecordError, match="not a trial record"):
        load_trial_record(empty)


def test_a_record_written_before_the_truth_was_separate_still_reads(tmp_path: Path) -> None:
    rec = _record()
    path = tmp_path / "v1.h5"
    save_trial_record(rec, path)
    with h5py.File(path, "a") as f:  # schema 1: the truth top-level, its final values the summary
        f.attrs["schema_version"] = 1
        assert rec.truth is not None
        f.attrs["summary_json"] = json.dumps(rec.truth.final)
        for name in ("q_scene", "engagement_m", "axis_error_m", "phase_error_rad"):
            f.create_dataset(name, data=f["truth"][name][()])
        del f["truth"]
    back = load_trial_record(path)
    assert back.truth is not None and back.truth.final == rec.truth.final
    assert np.array_equal(back.truth.engagement_m, rec.truth.engagement_m)


def test_a_failed_record_written_before_kinds_reads_its_kind_from_its_words(tmp_path: Path
                                                                           ) -> None:
    path = tmp_path / "r.h5"
    save_trial_record(_record(failed=True), path)
    with h5py.File(path, "a") as f:
        f.attrs["failure_kind"] = ""
    assert load_trial_record(path).failure_kind is FailureKind.SAFETY_STOP


def test_an_unknown_failure_kind_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "r.h5"
    save_trial_record(_record(failed=True), path)
    with h5py.File(path, "a") as f:
        f.attrs["failure_kind"] = "gremlins"
    with pytest.raises(RecordError, match="failure_kind 'gremlins'"):
        load_trial_record(path)
