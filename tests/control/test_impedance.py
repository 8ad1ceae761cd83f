"""Impedance laws: damping rule, force estimate, and the compiled step against the reference."""

from __future__ import annotations

import numpy as np
import pytest

from assemblylearn.config import from_mapping
from assemblylearn.control.impedance import (
    damping_matrix,
    damping_rule,
    force_estimate,
    franka_law,
    gain_matrix,
    shaped_law,
)
from assemblylearn.control.kernel import control_step
from assemblylearn.errors import ConfigError
from assemblylearn.scenario.control import ImpedanceConfig
from assemblylearn.seam import rotations


def test_damping_rule_is_critical_elementwise() -> None:
    m = np.array([2.0, 3.0, 4.0, 0.1, 0.2, 0.3])
    k = np.array([2500.0, 1000.0, 4000.0, 500.0, 800.0, 5000.0])
    d = damping_rule(m, k, 1.0)
    assert np.allclose(d, 2 * np.sqrt(m * k))
    assert np.allclose(damping_matrix(m, k), np.diag(d))


def test_damping_matrix_damps_every_mode_critically() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6))
    m = a @ a.T + 6 * np.eye(6)
    k = np.array([2500.0, 2500.0, 2500.0, 500.0, 500.0, 500.0])
    d = damping_matrix(m, k, 1.0)
    # state matrix of M ẍ + D ẋ + K x = 0: critical damping ⇒ no oscillatory eigenvalues
    minv = np.linalg.inv(m)
    a_sys = np.block([[np.zeros((6, 6)), np.eye(6)], [-minv @ np.diag(k), -minv @ d]])
    eig = np.linalg.eigvals(a_sys)
    assert np.max(np.abs(eig.imag) / np.abs(eig)) < 1e-3


def test_force_estimate_is_stiffness_times_setpoint_minus_pose() -> None:
    k = np.array([1000.0, 2000, 3000, 10, 20, 30])
    err = np.array([0.001, -0.002, 0.003, 0.1, 0.0, -0.1])  # x − x_d
    assert np.allclose(force_estimate(k, err), [-1, 4, -9, -1, 0, 3])


def _random_case(rng: np.random.Generator, n: int = 5):
    jac = rng.normal(size=(6, 7))
    b = rng.normal(size=(7, 7))
    b = b @ b.T + 7 * np.eye(7)
    jbinv = np.linalg.solve(b, jac.T).T
    jdot = 0.1 * rng.normal(size=(6, 7))
    dq = rng.normal(size=7)
    q = rng.normal(size=7)
    bias = rng.normal(size=7)
    i = 2
    sp_pos = rng.normal(size=(n, 3))
    sp_quat = rotations.quat_from_rotvec(0.3 * rng.normal(size=(n, 3)))
    sp_vel = rng.normal(size=(n, 6))
    sp_acc = rng.normal(size=(n, 6))
    xpos = sp_pos[i] + 0.01 * rng.normal(size=3)
    quat = rotations.quat_multiply(rotations.quat_from_rotvec(0.05 * rng.normal(size=3)),
                                   sp_quat[i])
    xmat = rotations.quat_wxyz_to_matrix(quat).ravel()
    k = rng.uniform(500, 4000, size=6)
    mass = np.diag(rng.uniform(1, 5, size=6))
    d = damping_matrix(mass, k)
    return dict(jac=jac, jbinv=jbinv, jdot=jdot, dq=dq, q=q, bias=bias, i=i, sp_pos=sp_pos,
                sp_quat=sp_quat, sp_vel=sp_vel, sp_acc=sp_acc, xpos=xpos, quat=quat,
                xmat=xmat, k=k, mass=mass, d=d)


@pytest.mark.parametrize("shaped", [True, False])
def test_compiled_step_equals_reference_laws(shaped: bool) -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        c = _random_case(rng)
        i = c["i"]
        kn, dn, q_post = 10.0, 2.0, np.zeros(7)
        err = np.concatenate([c["xpos"] - c["sp_pos"][i],
                              rotations.rotvec_error(c["quat"], c["sp_quat"][i])])
        derr = c["jac"] @ c["dq"] - c["sp_vel"][i]
        err12 = np.concatenate([err, derr])
        tau_post = kn * (q_post - c["q"]) - dn * c["dq"]
        if shaped:
            gains = gain_matrix(c["k"], c["d"], c["mass"])
            ref = shaped_law(c["jac"], c["jbinv"], c["bias"], c["jdot"] @ c["dq"], err12,
                             c["sp_acc"][i], gains, tau_post)
        else:
            gains = gain_matrix(c["k"], c["d"])
            ref = franka_law(c["jac"], c["jbinv"], c["bias"], err12, gains, tau_post)
        n = c["sp_pos"].shape[0]
        tau = np.zeros(7)
        log_x = np.zeros((n, 7))
        qpos_all = np.concatenate([c["q"], [0.1, 0.2]])
        logs = (np.zeros((n, 7)), np.zeros((n, 9)), np.zeros((n, 7)))
        control_step(i, shaped, np.vstack([c["jac"], c["jdot"]]), c["jbinv"], c["bias"], c["q"],
                     c["dq"], c["xpos"], c["xmat"], c["sp_pos"],
                     np.ascontiguousarray(rotations.quat_conjugate(c["sp_quat"])),
                     c["sp_vel"], c["sp_acc"], gains, q_post, kn, dn, tau, log_x, qpos_all,
                     *logs)
        assert np.allclose(tau, ref, rtol=1e-10, atol=1e-10)
        assert np.allclose(log_x[i, :3], c["xpos"]) and np.allclose(logs[0][i], tau)
        assert np.allclose(logs[1][i], qpos_all)


def test_shaped_law_realises_the_desired_closed_loop() -> None:
    """With B, J known: J q̈ + J̇q̇ from the law's τ gives ẍ = ẍ_d + M⁻¹(−K Δx − D Δẋ)."""
    rng = np.random.default_rng(11)
    c = _random_case(rng)
    bmat = rng.normal(size=(7, 7))
    bmat = bmat @ bmat.T + 7 * np.eye(7)
    jbinv = np.linalg.solve(bmat, c["jac"].T).T
    err12 = rng.normal(size=12) * 0.01
    gains = gain_matrix(c["k"], c["d"], c["mass"])
    acc_d = rng.normal(size=6)
    djdq = c["jdot"] @ c["dq"]
    bias = rng.normal(size=7)
    tau = shaped_law(c["jac"], jbinv, bias, djdq, err12, acc_d, gains, rng.normal(size=7))
    qdd = np.linalg.solve(bmat, tau - bias)  # free space: B q̈ + bias = τ
    xdd = c["jac"] @ qdd + djdq
    assert np.allclose(xdd, acc_d - gains @ err12, atol=1e-9)


def test_impedance_config_rejects_bad_values() -> None:
    with pytest.raises(ConfigError, match=r"control\.law"):
        from_mapping(ImpedanceConfig, {"law": "pid"}, source="x.toml", prefix="control")
    with pytest.raises(ConfigError, match="stiffness_translational_n_per_m"):
        from_mapping(ImpedanceConfig, {"stiffness_translational_n_per_m": -1.0},
                     source="x.toml", prefix="control")
