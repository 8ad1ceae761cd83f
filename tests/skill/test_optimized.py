"""Optimized parameters stored beside the nominal skill."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from assemblylearn.errors import RecordError
from assemblylearn.seam.plan import DOF_NAMES
from assemblylearn.skill.nominal import (
    NominalSkill,
    NominalTrajectory,
    load_nominal_skill,
    save_nominal_skill,
)
from assemblylearn.skill.optimized import load_optimized_parameters, save_optimized_parameters
from assemblylearn.skill.skill import SubtaskParameters


def _skill() -> NominalSkill:
    t = np.arange(10) * 1e-3
    traj = NominalTrajectory(subtask="insert", rate_hz=1000.0, t_s=t,
                             pos_m=np.zeros((10, 3)), quat_wxyz=np.tile([0, 1.0, 0, 0], (10, 1)),
                             selected=dict.fromkeys(DOF_NAMES, 1),
                             log_likelihood={d: (-1.0, -2.0) for d in DOF_NAMES})
    return NominalSkill(subject="03", subtasks={"insert": traj})


def test_round_trip_keeps_the_nominal_skill(tmp_path: Path) -> None:
    path = tmp_path / "skill-03.h5"
    save_nominal_skill(_skill(), path)
    with pytest.raises(RecordError, match="no optimized skill yet"):
        load_optimized_parameters(path)
    params = {"insert": SubtaskParameters(dx_m=0.001, dpsi_rad=-0.01, dz_final_m=-0.004,
                                          stiffness=(1000.0, 2000, 3000, 500, 600, 700)),
              "push": SubtaskParameters(wiggle_amplitude_rad=0.2)}
    save_optimized_parameters(path, params, {"optimizer": "bo", "trials": 140})
    assert load_optimized_parameters(path) == params
    back = load_nominal_skill(path)
    assert np.array_equal(back["insert"].pos_m, _skill()["insert"].pos_m)
    save_optimized_parameters(path, {"insert": SubtaskParameters()}, {})  # replaced, not added
    assert load_optimized_parameters(path) == {"insert": SubtaskParameters()}
    with h5py.File(path) as f:
        assert set(f) == {"nominal", "optimized"}
    assert [p.name for p in tmp_path.iterdir()] == ["skill-03.h5"]
