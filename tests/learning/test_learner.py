"""The learner end to end: recomposition, determinism, files, and clear errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from assemblylearn.demos.record import Demonstration
from assemblylearn.demos.storage import write_demonstrations
from assemblylearn.errors import DemonstrationError, LearningError
from assemblylearn.learning.config import LearningConfig
from assemblylearn.learning.learner import learn_skill, learn_subtask, quat_from_euler_series
from assemblylearn.learning.synthetic import synthetic_set
from assemblylearn.seam import rotations
from assemblylearn.seam.plan import DOF_NAMES


def _set(seed: int = 0, *, flaw: str = "pause", duration_s: float = 4.0, subtask: str = "insert",
         subject: str = "07") -> list[Demonstration]:
    demos, _ = synthetic_set(np.random.default_rng(seed), flaw=flaw,  # type: ignore[arg-type]
                             duration_s=duration_s, subtask=subtask, subject=subject)
    return demos


def _copy(d: Demonstration, **changes: object) -> Demonstration:
    fields = {f.name: getattr(d, f.name) for f in dataclasses.fields(d)}
    fields.update(changes)
    return Demonstration(**fields)  # type: ignore[arg-type]


def test_quaternions_from_euler_agree_with_the_rotations_module() -> None:
    rng = np.random.default_rng(0)
    eul = np.column_stack([rng.uniform(-np.pi, np.pi, 50), rng.uniform(-1.4, 1.4, 50),
                           rng.uniform(-np.pi, np.pi, 50)])
    q = quat_from_euler_series(eul)
    for e, qi in zip(eul, q, strict=True):
        ref = rotations.euler_to_quat_wxyz(*e)
        assert min(np.abs(qi - ref).max(), np.abs(qi + ref).max()) < 1e-12


def test_each_dof_comes_from_its_selected_demonstration_and_is_smoothed() -> None:
    demos = _set(1)
    res = learn_subtask(demos)
    n = res.raw.shape[0]
    for j, name in enumerate(DOF_NAMES):
        sel = res.selected[name]
        np.testing.assert_array_equal(res.raw[:, j], res.poses[sel, :, j])
        assert len(res.log_likelihood[name]) == len(demos)
    traj = res.trajectory
    assert traj.n_samples == n and traj.selected == res.selected
    np.testing.assert_allclose(traj.pos_m, res.smoothed_pose[:, :3])
    back = rotations.pose6_from_pos_quat(traj.pos_m, traj.quat_wxyz)[:, 3:]
    diff = np.angle(np.exp(1j * (back - res.smoothed_pose[:, 3:])))
    assert np.abs(diff).max() < 1e-9
    np.testing.assert_allclose(traj.final_pose[:3], res.smoothed_pose[-1, :3])
    sp = traj.setpoint()
    assert sp.n_samples == n and sp.dt_s == pytest.approx(1e-3)


def test_same_input_and_seed_give_the_same_selection_and_spline() -> None:
    demos = _set(2)
    a = learn_subtask(demos, LearningConfig(seed=3))
    b = learn_subtask(_set(2), LearningConfig(seed=3))
    assert a.selected == b.selected
    assert a.log_likelihood == b.log_likelihood
    np.testing.assert_array_equal(a.trajectory.pos_m, b.trajectory.pos_m)
    np.testing.assert_array_equal(a.trajectory.quat_wxyz, b.trajectory.quat_wxyz)
    for name in DOF_NAMES:
        np.testing.assert_array_equal(a.smoothed[name].spline.c, b.smoothed[name].spline.c)


def test_the_ground_truth_is_never_read() -> None:
    demos = _set(3)
    blind = [_copy(d, metadata={}) for d in demos]
    a, b = learn_subtask(demos), learn_subtask(blind)
    assert a.selected == b.selected
    np.testing.assert_array_equal(a.trajectory.pos_m, b.trajectory.pos_m)


def test_fewer_than_two_demonstrations() -> None:
    with pytest.raises(LearningError, match=r"'insert' has 1 demonstration; .* at least 2"):
        learn_subtask(_set(0)[:1])
    with pytest.raises(LearningError, match="no demonstrations"):
        learn_subtask([])


def test_too_short_for_the_sub_intervals() -> None:
    demos = _set(0)
    n = 32 * 16 - 1
    short = _copy(demos[2], t=demos[2].t[:n], pos=demos[2].pos[:n], quat=demos[2].quat[:n])
    with pytest.raises(LearningError, match=r"demonstration 2 .* has 511 samples .* 32 "
                                            r"sub-intervals of at least 16 samples .* need 512"):
        learn_subtask([*demos[:2], short, *demos[3:]])


def test_unequal_rates() -> None:
    demos = _set(0)
    d = demos[1]
    slow = _copy(d, t=d.t[::2], pos=d.pos[::2], quat=d.quat[::2], rate_hz=500.0)
    with pytest.raises(LearningError, match=r"unequal rates, demonstration 1 .* rate_hz = 500, "
                                            r"demonstration 0 .* at 1000"):
        learn_subtask([demos[0], slow, *demos[2:]])


def test_nan_is_refused_by_the_record_and_by_the_learner() -> None:
    demos = _set(0)
    pos = demos[3].pos.copy()
    pos[100, 1] = np.nan
    with pytest.raises(DemonstrationError, match="field 'pos' has NaN or inf at sample 100"):
        _copy(demos[3], pos=pos)
    demos[3].pos[100, 1] = np.nan  # arrays are mutable after the record's own check
    with pytest.raises(LearningError, match=r"demonstration 3 .* NaN or inf in field 'pos' at "
                                            r"sample 100, column 1"):
        learn_subtask(demos)


def test_mixed_subtasks_are_refused() -> None:
    with pytest.raises(LearningError, match="several subtasks"):
        learn_subtask(_set(0)[:3] + _set(1, subtask="push")[:2])


def test_learn_skill_from_a_file_and_a_missing_subtask(tmp_path: Path) -> None:
    path = tmp_path / "subject-07.h5"
    demos = [d for k, s in enumerate(("approach", "insert", "push"))
             for d in _set(10 + k, flaw="none", duration_s=2.0, subtask=s)[:3]]
    write_demonstrations(path, demos)
    learned = learn_skill(path)
    assert learned.subject == "07" and list(learned.skill.subtasks) == ["approach", "insert", "push"]
    rep = learned.report()
    assert set(rep["selected"]["push"]) == set(DOF_NAMES)
    assert all(len(v) == 3 for v in rep["log_likelihood"]["insert"].values())
    assert rep["sources"]["push"][0].endswith("demo_00006")  # indices follow file order
    write_demonstrations(path, [d for d in demos if d.subtask != "push"])
    with pytest.raises(LearningError, match=r"subject-07\.h5: no demonstrations of subtask\(s\) "
                                            r"\['push'\] \(the file holds approach ×3, insert ×3\)"):
        learn_skill(path)
