"""Setpoint trajectories: minimum-jerk moves, derivatives, the ψ wiggle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from assemblylearn.seam import rotations
from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.trajectory import SetpointTrajectory, hold, min_jerk, with_psi_wiggle

DT = 1e-3
DOWN = rotations.euler_to_quat_wxyz(math.pi, 0, 0)


def test_min_jerk_hits_endpoints_at_rest() -> None:
    q1 = rotations.euler_to_quat_wxyz(math.pi, 0.1, 0.3)
    tr = min_jerk(pos0=np.zeros(3), quat0=DOWN, pos1=np.array([0.1, -0.2, 0.05]), quat1=q1,
                  duration_s=2.0, dt_s=DT, hold_s=0.5)
    assert tr.n_samples == 2501
    assert np.allclose(tr.pos[-1], [0.1, -0.2, 0.05])
    assert abs(abs(np.dot(tr.quat[-1], q1)) - 1) < 1e-12
    assert np.allclose(tr.vel[[0, -1]], 0, atol=1e-12) and np.allclose(tr.acc[-1], 0)
    # peak speed of a minimum-jerk move is 1.875 × mean speed
    assert np.max(np.linalg.norm(tr.vel[:, :3], axis=1)) == pytest.approx(
        1.875 * math.sqrt(0.1**2 + 0.2**2 + 0.05**2) / 2.0, rel=1e-3)


def test_analytic_derivatives_match_finite_differences() -> None:
    q1 = rotations.euler_to_quat_wxyz(math.pi, 0.2, -0.4)
    tr = min_jerk(pos0=np.zeros(3), quat0=DOWN, pos1=np.array([0.0, 0.1, -0.1]), quat1=q1,
                  duration_s=1.0, dt_s=DT)
    fd = SetpointTrajectory.from_samples(tr.pos, tr.quat, DT)
    assert np.allclose(fd.vel[5:-5], tr.vel[5:-5], atol=1e-5)
    assert np.allclose(fd.acc[5:-5], tr.acc[5:-5], atol=2e-3)


def test_wiggle_turns_psi_by_alpha_sin_omega_t() -> None:
    base = hold(pos=np.zeros(3), quat=DOWN, duration_s=8.0, dt_s=DT)
    w = with_psi_wiggle(base, amplitude_rad=math.radians(10), omega_rad_s=1.0)
    t = np.arange(w.n_samples) * DT
    psi = rotations.quat_wxyz_to_euler(w.quat, unwrap=True)[:, 2]
    assert np.allclose(psi, math.radians(10) * np.sin(t), atol=1e-9)
    assert np.allclose(w.vel[:, 5], math.radians(10) * np.cos(t), atol=1e-12)
    fd = SetpointTrajectory.from_samples(w.pos, w.quat, DT)
    assert np.allclose(fd.vel[1:-1, 3:], w.vel[1:-1, 3:], atol=1e-6)


def test_bad_setpoints_and_plans_are_refused() -> None:
    tr = hold(pos=np.zeros(3), quat=DOWN, duration_s=0.1, dt_s=DT)
    with pytest.raises(ValueError, match="NaN"):
        SetpointTrajectory(dt_s=DT, pos=tr.pos * np.nan, quat=tr.quat, vel=tr.vel, acc=tr.acc)
    with pytest.raises(ValueError, match="stiffness"):
        SubtaskPlan(subtask="insert", setpoint=tr, stiffness=np.ones(5), goal="engage")
    with pytest.raises(ValueError, match="subtask"):
        SubtaskPlan(subtask="screw", setpoint=tr, stiffness=np.ones(6), goal="engage")
