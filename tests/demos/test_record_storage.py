"""Demonstration records and their per-subject HDF5 files."""

from __future__ import annotations

import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from assemblylearn.demos.record import Demonstration
from assemblylearn.demos.storage import (
    append_demonstrations,
    read_demonstrations,
    write_demonstrations,
)
from assemblylearn.errors import DemonstrationError, RecordError
from assemblylearn.seam import rotations


def make_demo(subject: str = "07", subtask: str = "insert", n: int = 200, seed: int = 0,
              rate_hz: float = 1000.0) -> Demonstration:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    pos = np.cumsum(rng.normal(0, 1e-4, size=(n, 3)), axis=0) + [0.5, 0.0, 0.2]
    quat = rotations.quat_multiply(
        rotations.quat_from_rotvec(np.outer(np.sin(t), [0.0, 0.0, 0.1])),
        rotations.euler_to_quat_wxyz(math.pi, 0, 0))
    return Demonstration(subject=subject, subtask=subtask, t=t, pos=pos, quat=quat,
                         rate_hz=rate_hz, layout={"x_m": 0.5, "y_m": 0.0},
                         provenance="simulated-teacher",
                         metadata={"ground_truth": {"flaw": "pause"}, "redos": 1})


def test_round_trip_is_exact(tmp_path: Path) -> None:
    demos = [make_demo(seed=k, subtask=s) for k, s in enumerate(["approach", "insert", "push"])]
    path = tmp_path / "subject-07.h5"
    write_demonstrations(path, demos)
    back = read_demonstrations(path)
    assert len(back) == 3 and all(a.same_data(b) for a, b in zip(demos, back, strict=True))
    assert [d.subtask for d in read_demonstrations(path, subtask="push")] == ["push"]
    assert np.array_equal(back[1].pose, demos[1].pose)


def test_append_keeps_earlier_demonstrations(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    first = make_demo(seed=1)
    append_demonstrations(path, [first])
    before = path.read_bytes()
    assert append_demonstrations(path, [make_demo(seed=2), make_demo(seed=3)]) == 3
    back = read_demonstrations(path)
    assert back[0].same_data(first) and len(back) == 3
    # a failing append (another subject) leaves the file as it was
    with pytest.raises(RecordError, match="one subject per file"):
        append_demonstrations(path, [make_demo(subject="08")])
    assert len(read_demonstrations(path)) == 3
    assert before != path.read_bytes()
    assert [p.name for p in tmp_path.iterdir()] == ["s.h5"]


def test_unwrapped_euler_pose() -> None:
    d = make_demo()
    assert np.all(np.abs(d.pose[:, 3] - math.pi) < 0.01)  # tool down: φ near +π
    assert np.allclose(d.pose[:, 5], 0.1 * np.sin(d.t), atol=1e-9)


@pytest.mark.parametrize(("mutate", "message"), [
    (lambda a: a["pos"].__setitem__((5, 1), np.nan), r"field 'pos' has NaN or inf at sample 5"),
    (lambda a: a["t"].__setitem__(9, a["t"][8]), r"field 't' must increase strictly; sample 9"),
    (lambda a: a["quat"].__setitem__(3, [1.0, 0.1, 0.0, 0.0]),
     r"field 'quat' is not a unit quaternion at sample 3"),
])
def test_bad_samples_are_named(mutate, message: str) -> None:
    d = make_demo()
    arrays = {"t": d.t.copy(), "pos": d.pos.copy(), "quat": d.quat.copy()}
    mutate(arrays)
    with pytest.raises(DemonstrationError, match=message):
        Demonstration(subject="1", subtask="insert", rate_hz=1000.0, **arrays)


def test_bad_files_are_clear_errors(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    write_demonstrations(path, [make_demo()])
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 7
    with pytest.raises(RecordError, match=r"s\.h5: demonstrations schema_version 7"):
        read_demonstrations(path)
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    with pytest.raises(RecordError, match=r"empty\.h5: empty file"):
        read_demonstrations(empty)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["schema"] = "something.else"
    with pytest.raises(RecordError, match="not a demonstrations file"):
        read_demonstrations(other)
