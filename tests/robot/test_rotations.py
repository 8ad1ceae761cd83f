"""Pose conventions: wxyz quaternions, extrinsic x-y-z Euler angles, rotation-vector errors."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from assemblylearn.seam import rotations as r

angles = st.floats(-math.pi + 1e-3, math.pi - 1e-3)
pitches = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3)


def test_golden_quaternions() -> None:
    assert np.allclose(r.euler_to_quat_wxyz(math.pi, 0, 0), [0, 1, 0, 0])
    assert np.allclose(r.euler_to_quat_wxyz(0, 0, math.pi / 2),
                       [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    # the tool pointing down, turned 30° about world z: psi is that turn
    q = r.quat_multiply(r.euler_to_quat_wxyz(0, 0, math.radians(30)),
                        r.euler_to_quat_wxyz(math.pi, 0, 0))
    phi, theta, psi = r.quat_wxyz_to_euler(q)
    assert abs(abs(phi) - math.pi) < 1e-12 and abs(theta) < 1e-12
    assert abs(psi - math.radians(30)) < 1e-12


@settings(max_examples=200, deadline=None)
@given(angles, pitches, angles)
def test_euler_matrix_quaternion_round_trips(phi, theta, psi) -> None:
    m = r.euler_to_matrix(phi, theta, psi)
    assert np.allclose(r.matrix_to_euler(m), [phi, theta, psi], atol=1e-9)
    q = r.matrix_to_quat_wxyz(m)
    assert abs(np.linalg.norm(q) - 1) < 1e-12 and q[0] >= 0
    assert np.allclose(r.quat_wxyz_to_matrix(q), m, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1.5, 1.5), min_size=3, max_size=3), angles, pitches, angles)
def test_rotvec_error_inverts_quat_from_rotvec(v, phi, theta, psi) -> None:
    ref = r.euler_to_quat_wxyz(phi, theta, psi)
    q = r.quat_multiply(r.quat_from_rotvec(np.array(v)), ref)
    assert np.allclose(r.rotvec_error(q, ref), v, atol=1e-9)


def test_unwrap_keeps_phi_continuous_through_pi() -> None:
    t = np.linspace(0, 1, 100)
    quats = np.array([r.euler_to_quat_wxyz(math.pi + 0.1 * math.sin(6 * ti), 0.0, 0.0)
                      for ti in t])
    eul = r.quat_wxyz_to_euler(quats, unwrap=True)
    assert np.max(np.abs(np.diff(eul[:, 0]))) < 0.1
