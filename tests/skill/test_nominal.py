"""NominalSkill HDF5 storage: exact round trips, atomic writes, clear errors; setpoints."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from assemblylearn.errors import RecordError
from assemblylearn.seam import rotations
from assemblylearn.seam.plan import DOF_NAMES
from assemblylearn.skill.nominal import (
    NominalSkill,
    NominalTrajectory,
    load_nominal_skill,
    save_nominal_skill,
)


def _traj(subtask: str, n: int = 200, seed: int = 0) -> NominalTrajectory:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    pos = np.array([0.5, 0.0, 0.4]) + np.outer(s, [0.02, -0.01, -0.05])
    quat = np.array([rotations.euler_to_quat_wxyz(np.pi, 0.0, 0.1 * si) for si in s])
    return NominalTrajectory(
        subtask=subtask, rate_hz=1000.0, t_s=t, pos_m=pos, quat_wxyz=quat,
        selected={d: int(rng.integers(5)) for d in DOF_NAMES},
        log_likelihood={d: tuple(rng.normal(-50, 5, 5).tolist()) for d in DOF_NAMES},
        sources=tuple(f"subject-03.h5:/demo_{i:05d}" for i in range(5)),
        details={"selection": "hmm", "smoothing": {"x": {"lam_s3": 1e-7}}})


def _skill() -> NominalSkill:
    return NominalSkill(subject="03", subtasks={s: _traj(s, seed=k) for k, s in
                                                enumerate(("push", "approach", "insert"))},
                        provenance={"demonstrations": "subject-03.h5", "learning": {"n_bins": 8}})


def test_round_trip_is_exact(tmp_path: Path) -> None:
    skill = _skill()
    path = tmp_path / "run" / "skill-03.h5"
    save_nominal_skill(skill, path)
    back = load_nominal_skill(path)
    assert back.subject == "03" and back.provenance == skill.provenance
    assert list(back.subtasks) == ["approach", "insert", "push"]  # SUBTASKS order
    for s, a in skill.subtasks.items():
        b = back[s]
        for name in ("t_s", "pos_m", "quat_wxyz"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert (b.rate_hz, b.selected, b.log_likelihood, b.sources, b.details) == (
            a.rate_hz, a.selected, a.log_likelihood, a.sources, a.details)
    assert [p.name for p in path.parent.iterdir()] == ["skill-03.h5"]


def test_final_pose_and_setpoint() -> None:
    traj = _traj("insert")
    np.testing.assert_allclose(traj.final_pos_m, [0.52, -0.01, 0.35])
    np.testing.assert_allclose(traj.final_pose[3:], [np.pi, 0.0, 0.1], atol=1e-12)
    sp = traj.setpoint()
    assert sp.n_samples == traj.n_samples and sp.dt_s == pytest.approx(1e-3)
    np.testing.assert_allclose(sp.pos, traj.pos_m)
    # central differences of s = (1 − cos(π t / T)) / 2: ṡ = π / (2T) sin(π t / T)
    t_end = traj.t_s[-1]
    sdot = np.pi / (2 * t_end) * np.sin(np.pi * traj.t_s / t_end)
    np.testing.assert_allclose(sp.vel[1:-1, :3], np.outer(sdot, [0.02, -0.01, -0.05])[1:-1],
                               atol=1e-4)
    np.testing.assert_allclose(_skill().final_pose("push"), _skill()["push"].final_pose)
    with pytest.raises(KeyError, match="no subtask 'insert'"):
        NominalSkill(subject="03", subtasks={"push": _traj("push")})["insert"]


def test_overwrite_keeps_the_old_file_if_writing_fails(tmp_path: Path) -> None:
    path = tmp_path / "skill-03.h5"
    save_nominal_skill(_skill(), path)
    bad = NominalSkill(subject="03", subtasks={"push": _traj("push")},
                       provenance={"not json": object()})
    with pytest.raises(TypeError):
        save_nominal_skill(bad, path)
    assert list(load_nominal_skill(path).subtasks) == ["approach", "insert", "push"]
    assert [p.name for p in tmp_path.iterdir()] == ["skill-03.h5"]


def test_wrong_schema_version_not_hdf5_and_missing_are_clear_errors(tmp_path: Path) -> None:
    path = tmp_path / "skill-03.h5"
    save_nominal_skill(_skill(), path)
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(RecordError, match=r"skill-03\.h5: nominal skill schema_version 99"):
        load_nominal_skill(path)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["schema"] = "assemblylearn.Demonstrations"
    with pytest.raises(RecordError, match=r"other\.h5: not a nominal skill .*Demonstrations"):
        load_nominal_skill(other)
    junk = tmp_path / "junk.h5"
    junk.write_text("hello")
    with pytest.raises(RecordError, match=r"junk\.h5: not an HDF5 file"):
        load_nominal_skill(junk)
    with pytest.raises(RecordError, match="no such nominal skill file"):
        load_nominal_skill(tmp_path / "missing.h5")


def test_damaged_group_is_a_record_error(tmp_path: Path) -> None:
    path = tmp_path / "skill-03.h5"
    save_nominal_skill(_skill(), path)
    with h5py.File(path, "a") as f:
        del f["nominal/insert/pos_m"]
    with pytest.raises(RecordError, match=r"/nominal/insert: missing field"):
        load_nominal_skill(path)


def test_invalid_trajectories_are_refused() -> None:
    good = _traj("insert")
    with pytest.raises(ValueError, match="not unit quaternions"):
        NominalTrajectory(subtask="insert", rate_hz=1000.0, t_s=good.t_s, pos_m=good.pos_m,
                          quat_wxyz=2 * good.quat_wxyz, selected=good.selected,
                          log_likelihood=good.log_likelihood)
    with pytest.raises(ValueError, match="shapes"):
        NominalTrajectory(subtask="insert", rate_hz=1000.0, t_s=good.t_s, pos_m=good.pos_m[:-1],
                          quat_wxyz=good.quat_wxyz, selected=good.selected,
                          log_likelihood=good.log_likelihood)
    with pytest.raises(ValueError, match="DoFs"):
        NominalTrajectory(subtask="insert", rate_hz=1000.0, t_s=good.t_s, pos_m=good.pos_m,
                          quat_wxyz=good.quat_wxyz, selected={"x": 0},
                          log_likelihood=good.log_likelihood)
    with pytest.raises(ValueError, match="holds the trajectory of 'insert'"):
        NominalSkill(subject="03", subtasks={"push": good})


def test_skill_does_not_import_learning() -> None:
    import ast

    import assemblylearn.skill.nominal as mod

    tree = ast.parse(Path(mod.__file__).read_text())
    imported = [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    imported += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert not [m for m in imported if m.startswith("assemblylearn.learning")]
