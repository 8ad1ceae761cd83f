"""The arm's control tick: compiled against the NumPy laws, on the same inputs, one core.

``FrankaBackend`` has one millisecond per tick for reading libfranka's state and model,
computing the law and writing the command. This benchmark times the part that is the
project's own: from the lists libfranka's bindings hand over (``O_T_EE``, the zero
Jacobian, the mass matrix, the Coriolis vector, q, q̇) to the torque command, once through
the compiled tick (copies into arrays allocated beforehand, then ``franka_tick``) and once
through ``numpy_tick`` (``control.impedance``'s NumPy laws, what the loop ran before), side
by side in one run. The inputs are a Panda's model along a short free motion, computed with
MuJoCo and laid out column-major as libfranka sends them; no robot is needed.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import mujoco
import numpy as np

from assemblylearn.control.impedance import damping_matrix, gain_matrix
from assemblylearn.franka.kernel import franka_tick, numpy_tick
from assemblylearn.scenario.control import ImpedanceConfig
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.seam import rotations
from assemblylearn.seam.trajectory import min_jerk


def _libfranka_states(ticks: int) -> list[tuple[list[float], ...]]:
    """(O_T_EE, zero Jacobian, mass, Coriolis, q, q̇) per tick as Python lists, column-major,
    of the simulator's arm moving its joints slowly (the law's cost does not depend on the
    values, but they are a real arm's)."""
    from assemblylearn.sim.simulator import Simulator

    sc = load_scenario("paper")
    sim = Simulator(sc.sim_config(), sc.layout.nominal())
    m, d = sim.ctrl_model, sim.ctrl_data
    site = sim._ctcp
    q0 = d.qpos[:7].copy()
    out: list[tuple[list[float], ...]] = []
    jp, jr, mass = np.zeros((3, m.nv)), np.zeros((3, m.nv)), np.zeros((m.nv, m.nv))
    for i in range(ticks):
        d.qpos[:7] = q0 + 0.05 * np.sin(np.arange(7) + i * 1e-3)
        d.qvel[:7] = 0.05 * np.cos(np.arange(7) + i * 1e-3)
        mujoco.mj_forward(m, d)
        mujoco.mj_jacSite(m, d, jp, jr, site)
        mujoco.mj_fullM(m, d, mass)
        tee = np.eye(4)
        tee[:3, :3] = d.site_xmat[site].reshape(3, 3)
        tee[:3, 3] = d.site_xpos[site]
        jac = np.vstack([jp[:, :7], jr[:, :7]])
        out.append((tee.T.ravel().tolist(), jac.T.ravel().tolist(),
                    mass[:7, :7].T.ravel().tolist(), d.qfrc_bias[:7].tolist(),
                    d.qpos[:7].tolist(), d.qvel[:7].tolist()))
    return out


def run_franka_tick_benchmark(*, ticks: int = 2000, repeats: int = 5) -> dict[str, Any]:
    """Median time per tick [µs] of the compiled and the NumPy tick over ``repeats`` passes
    through ``ticks`` states, and their ratio."""
    if ticks < 10 or repeats < 1:
        raise ValueError(f"ticks must be >= 10 and repeats >= 1, got {ticks}, {repeats}")
    states = _libfranka_states(ticks)
    p0 = np.asarray(states[0][0]).reshape(4, 4).T
    sp = min_jerk(pos0=p0[:3, 3], quat0=rotations.matrix_to_quat_wxyz(p0[:3, :3]),
                  pos1=p0[:3, 3] + 0.01, quat1=rotations.matrix_to_quat_wxyz(p0[:3, :3]),
                  duration_s=ticks * 1e-3, dt_s=1e-3)
    n = sp.n_samples
    ctl = ImpedanceConfig()
    stiff = ctl.stiffness()
    mass6 = ctl.mass()
    gains = np.ascontiguousarray(gain_matrix(stiff, damping_matrix(mass6, stiff), mass6))
    sp_pos, sp_vel, sp_acc = (np.ascontiguousarray(a) for a in (sp.pos, sp.vel, sp.acc))
    sp_qinv = np.ascontiguousarray(rotations.quat_conjugate(sp.quat))
    q_post = np.asarray(states[0][4])
    stop = np.array([np.inf, -np.inf, float(n)])

    def compiled() -> float:
        o_t_ee, jac_cm, mass_cm = np.zeros(16), np.zeros(42), np.zeros(49)
        cor, q, dq, tau = (np.zeros(7) for _ in range(4))
        jj, jbinv, chol = np.zeros((12, 7)), np.zeros((6, 7)), np.zeros((7, 7))
        jac_prev = np.asarray(states[0][1]).reshape(7, 6).T.copy()
        xpos, xmat = np.zeros(3), np.zeros(9)
        log_x, log_tau, log_q, log_dq = (np.zeros((n, 7)) for _ in range(4))
        t0 = time.perf_counter()
        for k, s in enumerate(states):
            o_t_ee[:], jac_cm[:], mass_cm[:], cor[:], q[:], dq[:] = s
            franka_tick(min(k, n - 1), k, 1e-3, True, o_t_ee, jac_cm, mass_cm, cor, q, dq, jj,
                        jac_prev, jbinv, chol, xpos, xmat, sp_pos, sp_qinv, sp_vel, sp_acc,
                        gains, q_post, 10.0, 2.0, tau, log_x, log_tau, log_q, log_dq, stiff, 1e9,
                        stop)
            tau.tolist()
        return (time.perf_counter() - t0) / len(states)

    def reference() -> float:
        jac_prev = np.asarray(states[0][1]).reshape(7, 6).T.copy()
        t0 = time.perf_counter()
        for k, s in enumerate(states):
            tau, _, _, jac_prev = numpy_tick(min(k, n - 1), 1e-3, True, s[0], s[1], s[2],
                                             np.asarray(s[3]), np.asarray(s[4]),
                                             np.asarray(s[5]), jac_prev, sp_pos, sp.quat,
                                             sp_vel, sp_acc, gains, q_post, 10.0, 2.0)
            tau.tolist()
        return (time.perf_counter() - t0) / len(states)

    compiled()  # compile / load from cache
    reference()
    fast, slow = [], []
    for _ in range(repeats):  # interleaved: both see the same machine load
        fast.append(compiled())
        slow.append(reference())
    c_us, r_us = 1e6 * statistics.median(fast), 1e6 * statistics.median(slow)
    return {"compiled_tick_us": c_us, "numpy_tick_us": r_us, "speedup": r_us / c_us,
            "budget_us": 1000.0, "ticks": ticks, "repeats": repeats}
