"""The Panda model: forward kinematics against the DH table, Jacobian against finite differences."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from assemblylearn.robot.ik import solve_tcp_ik
from assemblylearn.robot.kinematics import flange_transform
from assemblylearn.robot.panda import (
    LINK_INERTIALS,
    Q_MAX_RAD,
    Q_MIN_RAD,
    Q_READY_RAD,
    PandaConfig,
    panda_model_xml,
)
from assemblylearn.seam import rotations

FK_TOL_M = 1e-6


@pytest.fixture(scope="module")
def arm() -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_string(panda_model_xml(PandaConfig()))
    return m, mujoco.MjData(m)


def _flange_mj(arm: tuple[mujoco.MjModel, mujoco.MjData], q: np.ndarray) -> np.ndarray:
    m, d = arm
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    t = np.eye(4)
    hid = m.body("hand").id
    # the hand is the flange turned by -45° about z: undo it to compare with the flange
    t[:3, :3] = d.xmat[hid].reshape(3, 3) @ rotations.rot_z(math.pi / 4)
    t[:3, 3] = d.xpos[hid]
    return t


@pytest.mark.parametrize(("q", "flange", "tol_m"), [
    (np.zeros(7), (0.088, 0.0, 0.926), FK_TOL_M),  # exact sums of the DH lengths
    (Q_READY_RAD, (0.3069, 0.0, 0.5903), 5e-5),  # published to 0.1 mm
])
def test_flange_position_golden(arm, q, flange, tol_m) -> None:
    assert np.allclose(flange_transform(q)[:3, 3], flange, atol=tol_m)
    assert np.allclose(_flange_mj(arm, q)[:3, 3], flange_transform(q)[:3, 3], atol=FK_TOL_M)


def test_mujoco_model_matches_dh_everywhere(arm) -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(Q_MIN_RAD, Q_MAX_RAD)
        assert np.allclose(_flange_mj(arm, q), flange_transform(q), atol=1e-12)


def test_tcp_jacobian_matches_finite_differences(arm) -> None:
    m, d = arm
    sid = m.site("tcp").id
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(Q_MIN_RAD + 0.2, Q_MAX_RAD - 0.2)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jp, jr = np.zeros((3, 7)), np.zeros((3, 7))
        mujoco.mj_jacSite(m, d, jp, jr, sid)
        p0 = d.site_xpos[sid].copy()
        r0 = d.site_xmat[sid].reshape(3, 3).copy()
        h = 1e-7
        for j in range(7):
            d.qpos[:] = q
            d.qpos[j] += h
            mujoco.mj_kinematics(m, d)
            dp = (d.site_xpos[sid] - p0) / h
            dr = rotations.rotvec_error(rotations.matrix_to_quat_wxyz(
                d.site_xmat[sid].reshape(3, 3)), rotations.matrix_to_quat_wxyz(r0)) / h
            assert np.allclose(dp, jp[:, j], atol=1e-6)
            assert np.allclose(dr, jr[:, j], atol=1e-6)


def test_published_masses_and_limits(arm) -> None:
    m, _ = arm
    links = [m.body(f"link{i}").id for i in range(1, 8)]
    assert np.allclose(m.body_mass[links], [li[0] for li in LINK_INERTIALS])
    assert np.allclose(m.actuator_ctrlrange[:, 1], [87, 87, 87, 87, 12, 12, 12])
    assert all(m.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT)


def test_ik_reaches_a_pose_over_the_gearbox(arm) -> None:
    m, _d = arm
    target = np.array([0.5, 0.02, 0.2])
    quat = rotations.euler_to_quat_wxyz(math.pi, 0.0, 0.1)
    res = solve_tcp_ik(m, target, quat)
    assert res.converged and res.within_limits
    assert res.position_error_m < 1e-5
