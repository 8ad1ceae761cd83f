"""Closed-loop behaviour of the sensorless impedance control on the simulated Panda."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import Scenario
from assemblylearn.seam.plan import SubtaskPlan
from assemblylearn.seam.record import FailureKind
from assemblylearn.seam.rotations import quat_from_rotvec, quat_multiply
from assemblylearn.seam.trajectory import hold, min_jerk
from assemblylearn.sim.scripted import run_scripted_trial
from assemblylearn.sim.simulator import Simulator

STEP_M = 0.01
OVERSHOOT_TOL = 0.005  # of the step
SETTLING_TOL = 0.20  # relative to theory
STATIC_TOL = 0.05
FIDELITY_TOL_EXACT = 0.10
FIDELITY_TOL_MISMATCH = 0.20
PENETRATION_MAX_M = 1e-4


def _sim(sc: Scenario, *, mismatch: bool, inertia: str = "arm",
         layout: Layout | None = None) -> Simulator:
    cfg = sc.sim_config()
    cfg = dataclasses.replace(
        cfg, mismatch=dataclasses.replace(cfg.mismatch, enabled=mismatch),
        control=dataclasses.replace(cfg.control, desired_inertia=inertia))
    return Simulator(cfg, layout or sc.layout.nominal())


def _hold(sim: Simulator, pos: np.ndarray, quat: np.ndarray, seconds: float,
          stiffness: np.ndarray) -> SubtaskPlan:
    return SubtaskPlan(subtask="approach", goal="reach", stiffness=stiffness,
                       setpoint=hold(pos=pos, quat=quat, duration_s=seconds, dt_s=sim.dt_s))


def _settling_time(t: np.ndarray, z: np.ndarray, final: float, band: float = 0.02) -> float:
    outside = np.nonzero(np.abs(z - final) > band * abs(final))[0]
    return float(t[outside[-1] + 1]) if outside.size else 0.0


@pytest.mark.slow
def test_step_response_matches_second_order_theory(paper) -> None:
    sim = _sim(paper, mismatch=False, inertia="diagonal")
    p0, q0 = sim.tcp_pose()
    k = paper.control.stiffness()
    rec = sim.run_subtask(_hold(sim, p0 + np.array([0.0, 0.0, STEP_M]), q0, 1.0, k))
    z = rec.x_pos[:, 2] - p0[2]
    m_z = paper.control.mass_translational_kg[2]
    omega = math.sqrt(k[2] / m_z)
    theory = STEP_M * (1 - (1 + omega * rec.t) * np.exp(-omega * rec.t))  # critical damping
    assert z.max() <= STEP_M * (1 + OVERSHOOT_TOL)
    ts, ts_theory = _settling_time(rec.t, z, STEP_M), _settling_time(rec.t, theory, STEP_M)
    assert abs(ts - ts_theory) <= SETTLING_TOL * ts_theory, (ts, ts_theory)
    assert np.max(np.abs(z - theory)) < 0.05 * STEP_M
    # the other axes stay put: the diagonal desired inertia decouples them
    assert np.max(np.abs(rec.x_pos[:, :2] - p0[:2])) < 1e-4


@pytest.mark.slow
def test_step_response_with_the_arms_own_inertia_does_not_overshoot(paper) -> None:
    sim = _sim(paper, mismatch=False, inertia="arm")
    p0, q0 = sim.tcp_pose()
    rec = sim.run_subtask(_hold(sim, p0 + np.array([0.0, 0.0, STEP_M]), q0, 1.0, paper.control.stiffness()))
    z = rec.x_pos[:, 2] - p0[2]
    assert z.max() <= STEP_M * (1 + OVERSHOOT_TOL)
    assert abs(z[-1] - STEP_M) < 1e-4


@pytest.mark.slow
@pytest.mark.parametrize("law", ["shaped", "franka"])
def test_static_force_gives_force_over_stiffness(paper, law: str) -> None:
    sim = _sim(paper, mismatch=False)
    p0, q0 = sim.tcp_pose()
    k = paper.control.stiffness()
    sim.data.xfrc_applied[sim.model.body("gear").id, 2] = 10.0  # 10 N up, on the gear
    plan = dataclasses.replace(_hold(sim, p0, q0, 1.5, k), law=law)
    rec = sim.run_subtask(plan)
    dz = rec.x_pos[-200:, 2].mean() - p0[2]
    assert dz == pytest.approx(10.0 / k[2], rel=STATIC_TOL)
    assert rec.f_hat[-1, 2] == pytest.approx(-10.0, rel=STATIC_TOL)  # f̂ = K (x_d − x)


def _true_vertical_push_on_gear(sim: Simulator) -> tuple[float, float]:
    """(Upward contact force on the gear [N], deepest penetration [m]) read from MuJoCo."""
    m, d = sim.model, sim.data
    gear = m.body("gear").id
    total, deepest = 0.0, 0.0
    f = np.zeros(6)
    for i, c in enumerate(d.contact[: d.ncon]):
        mujoco.mj_contactForce(m, d, i, f)
        world = c.frame.reshape(3, 3).T @ f[:3]  # force on geom2, world frame
        if m.geom_bodyid[c.geom1] == gear:
            total -= world[2]
        elif m.geom_bodyid[c.geom2] == gear:
            total += world[2]
        deepest = min(deepest, c.dist)
    return total, -deepest


@pytest.mark.slow
@pytest.mark.parametrize(("mismatch", "tol"), [(False, FIDELITY_TOL_EXACT),
                                              (True, FIDELITY_TOL_MISMATCH)])
def test_sensorless_force_estimate_in_a_static_press(paper, mismatch: bool, tol: float) -> None:
    lay = Layout(x_m=0.5, y_m=0.0, tooth_phase_rad=0.0)
    sim = _sim(paper, mismatch=mismatch, layout=lay)
    summary, records = run_scripted_trial(sim, dataclasses.replace(paper.trial,
                                                                   wiggle_amplitude_deg=0.0))
    assert summary["status"] == "success", summary["reason"]
    f_hat_z = float(np.mean(records[-1].f_hat[-300:, 2]))
    f_true, penetration = _true_vertical_push_on_gear(sim)
    # f̂ is the wrench the robot applies (down), the contact pushes the gear up
    rel = abs(-f_hat_z - f_true) / f_true
    print(f"mismatch={mismatch}: f_hat_z={f_hat_z:.2f} N, contact={f_true:.2f} N, "
          f"error={100 * rel:.1f} %, penetration={1e3 * penetration:.3f} mm")
    assert f_true == pytest.approx(paper.trial.push_force_n, rel=0.25)
    assert rel <= tol
    assert penetration < PENETRATION_MAX_M


@pytest.mark.slow
def test_scripted_trial_succeeds_across_the_layout_box(paper) -> None:
    from tests.conftest import corner_layouts

    for lay in corner_layouts(paper):
        sim = Simulator(paper.sim_config(), lay)
        summary, _ = run_scripted_trial(sim, paper.trial)
        assert summary["status"] == "success", (lay, summary["reason"])
        assert summary["seated"] and summary["meshed"]
        assert summary["axis_error_m"] < paper.monitors.axis_tolerance_m


@pytest.mark.slow
def test_taught_location_5mm_off_is_blocked(paper) -> None:
    sim = Simulator(paper.sim_config(), paper.sample_layout(3))
    summary, records = run_scripted_trial(sim, paper.trial, taught_dx_m=0.005)
    assert summary["status"] == "failed"
    assert summary["failed_subtask"] == "insert"
    assert "blocked" in summary["reason"] and "shaft top" in summary["reason"]
    assert not summary["seated"]
    assert len(records) == 2  # the push is not attempted after a failed insertion


@pytest.mark.slow
def test_gear_40mm_off_comes_down_on_the_shaft_top(paper) -> None:
    """A 60 mm gear held 40 mm off the shaft has its tooth ring over the shaft's top."""
    sim = Simulator(paper.sim_config(), paper.sample_layout(3))
    summary, records = run_scripted_trial(sim, paper.trial, taught_dx_m=-0.04)
    assert summary["status"] == "failed" and summary["failed_subtask"] == "insert"
    assert abs(summary["engagement_m"]) < 0.0005  # its bottom face at the top's height
    assert "rests on the shaft top" in summary["reason"]
    assert records[-1].truth.final["touches_shaft_top"]


@pytest.mark.slow
def test_blocked_push_triggers_the_safety_stop(paper) -> None:
    sim = Simulator(paper.sim_config(), paper.sample_layout(3))
    p, q = sim.shaft_top_pose(height_m=0.0, dx_m=0.006)
    # sit on the shaft top, then command 30 mm into it: 2500 N/m × 30 mm = 75 N > 40 N
    from assemblylearn.seam.trajectory import min_jerk

    p0, q0 = sim.tcp_pose()
    k = paper.control.stiffness()
    sim.run_subtask(SubtaskPlan(subtask="approach", goal="reach", stiffness=k,
                                setpoint=min_jerk(pos0=p0, quat0=q0, pos1=p, quat1=q,
                                                  duration_s=3.0, dt_s=sim.dt_s)))
    rec = sim.run_subtask(SubtaskPlan(subtask="insert", goal="engage", stiffness=k,
                                      engagement_m=0.01,
                                      setpoint=min_jerk(pos0=p, quat0=q, pos1=p - [0, 0, 0.03],
                                                        quat1=q, duration_s=2.0,
                                                        dt_s=sim.dt_s)))
    assert rec.status == "failed"
    assert rec.reason.startswith("safety stop: estimated force")
    assert rec.failure_kind is FailureKind.SAFETY_STOP  # the loop's code, not the text
    assert rec.failure_time_s is not None and rec.t[-1] == pytest.approx(rec.failure_time_s)
    assert np.linalg.norm(rec.f_hat[-1, :3]) > paper.monitors.safety_force_n


@pytest.mark.slow
def test_torque_saturation_is_a_safety_stop(paper) -> None:
    """A seated gear cannot tilt: commanding 5° of tilt about y holds the 12 N·m wrist
    joint 6 at its limit until the 50 ms reflex stops the robot."""
    from assemblylearn.seam import rotations

    sim = Simulator(paper.sim_config(), Layout(x_m=0.5, y_m=0.0, tooth_phase_rad=0.0))
    summary, _ = run_scripted_trial(sim, dataclasses.replace(paper.trial,
                                                             wiggle_amplitude_deg=0.0))
    assert summary["seated"]
    p, q = sim.tcp_pose()
    tilted = rotations.quat_multiply(rotations.euler_to_quat_wxyz(0, math.radians(5), 0), q)
    rec = sim.run_subtask(_hold(sim, p, tilted, 0.5, paper.control.stiffness()))
    assert rec.status == "failed"
    assert "joint 6 torque saturated" in rec.reason and "50 ms" in rec.reason
    assert rec.failure_kind is FailureKind.SAFETY_STOP


def test_diverging_physics_is_a_failed_trial_not_an_exception(paper) -> None:
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    p, q = sim.tcp_pose()
    sim.data.qvel[:7] = 40.0  # a state no real arm reaches: the integration blows up
    rec = sim.run_subtask(_hold(sim, p, q, 0.2, paper.control.stiffness()))
    assert rec.status == "failed"
    assert rec.reason.startswith("instability")
    assert rec.failure_kind in (FailureKind.INSTABILITY, FailureKind.SIMULATION)


def test_nan_state_is_instability(paper) -> None:
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    p, q = sim.tcp_pose()
    sim.data.qpos[3] = float("nan")
    rec = sim.run_subtask(_hold(sim, p, q, 0.1, paper.control.stiffness()))
    assert rec.status == "failed" and rec.reason.startswith("instability")
    assert rec.failure_kind is FailureKind.SIMULATION  # no real arm's state is NaN


@pytest.mark.slow
def test_compiled_loop_is_bit_identical_to_the_bindings_loop(paper) -> None:
    """The C calls made from compiled code are the same functions on the same memory."""
    from assemblylearn.sim.scripted import scripted_plans

    lay = paper.sample_layout(4)
    results = []
    for compiled in (True, False):
        sim = Simulator(paper.sim_config(), lay)
        sim.compiled_loop = compiled
        plans = scripted_plans(sim, paper.trial)
        recs = [sim.run_subtask(p) for p in plans[:2]]
        results.append((recs, sim.snapshot()))
    (fast, fast_state), (ref, ref_state) = results
    for a, b in zip(fast, ref, strict=True):
        assert a.status == b.status
        assert np.array_equal(a.tau, b.tau) and np.array_equal(a.x_pos, b.x_pos)
    assert np.array_equal(fast_state, ref_state)


def test_controller_model_matches_mujoco_forward(paper) -> None:
    """What the loop computes piecemeal (J, J B⁻¹, bias) equals a full mj_forward."""
    sim = Simulator(paper.sim_config(), paper.sample_layout(1))
    mc, dc = sim.ctrl_model, sim.ctrl_data
    rng = np.random.default_rng(0)
    dc.qpos[:] = sim.data.qpos[:7] + 0.05 * rng.normal(size=7)
    dc.qvel[:] = rng.normal(size=7)
    for f in (mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_crb, mujoco.mj_factorM,
              mujoco.mj_comVel):
        f(mc, dc)
    bias = np.zeros(7)
    mujoco.mj_rne(mc, dc, 0, bias)
    full = mujoco.MjData(mc)
    full.qpos[:], full.qvel[:] = dc.qpos, dc.qvel
    mujoco.mj_forward(mc, full)
    assert np.allclose(bias, full.qfrc_bias, atol=1e-12)
    m_full = np.zeros((7, 7))
    mujoco.mj_fullM(mc, full, m_full)
    jac = np.zeros((6, 7))
    mujoco.mj_jacSite(mc, dc, jac[:3], jac[3:], sim.ctrl_model.site("tcp").id)
    jbinv = np.zeros((6, 7))
    mujoco.mj_solveM(mc, dc, jbinv, jac)
    assert np.allclose(jbinv, np.linalg.solve(m_full, jac.T).T, atol=1e-10)


@pytest.mark.slow
@pytest.mark.parametrize("tooth_model", ["pin", "prism"])
def test_meshed_gears_turn_together_without_jamming(paper, tooth_model: str) -> None:
    """Turned by one and a half pitches and back, a meshed gear drives the installed one."""
    sc = paper.with_tooth_model(tooth_model)
    sim = Simulator(sc.sim_config(), sc.sample_layout(0))
    summary, _ = run_scripted_trial(sim, sc.trial)
    assert summary["seated"] and summary["meshed"], summary["reason"]
    hinge = sim.model.joint("installed_hinge").qposadr[0]
    bearing = sim.model.joint("bearing").qposadr[0]
    q_hinge0, q_bearing0 = sim.data.qpos[hinge], sim.data.qpos[bearing]
    p, q = sim.tcp_pose()
    turn = 1.5 * sc.scene.gear.pitch_angle_rad
    turned = quat_multiply(quat_from_rotvec(np.array([0.0, 0.0, turn])), q)
    for q0, q1 in ((q, turned), (turned, q)):
        plan = SubtaskPlan(subtask="push", goal="reach", stiffness=sc.control.stiffness(),
                           setpoint=min_jerk(pos0=p, quat0=q0, pos1=p, quat1=q1,
                                             duration_s=2.0, dt_s=sim.dt_s, hold_s=0.5))
        rec = sim.run_subtask(plan)
        assert rec.succeeded, rec.reason  # no reflex, no instability
        if q1 is turned:
            shaft = sim.data.qpos[bearing] - q_bearing0
            driven = sim.data.qpos[hinge] - q_hinge0
            # the shaft turns with the gear (less the hand's compliance), the installed
            # gear the other way by as much (equal gears), less the backlash
            assert shaft > 0.8 * turn, (shaft, turn)
            assert driven == pytest.approx(-shaft, abs=math.radians(1.5)), (driven, shaft)
    assert rec.truth is not None
    assert rec.truth.final["seated"] and rec.truth.final["meshed"]  # back in mesh
    assert all(w.number == 0 for w in sim.data.warning)


def test_the_simulators_moves_between_trials_go_there_and_back(paper) -> None:
    """The Backend's slow moves on the simulator, as on the arm: a Cartesian move to a pose
    5 cm away under the default impedance, then a joint move back to where it started."""
    sim = Simulator(paper.sim_config(), paper.layout.nominal())
    sim.connect()
    start = sim.read_state()
    goal = start.tcp_pos + np.array([0.03, -0.02, 0.02])
    sim.move_to_pose(goal, start.tcp_quat, duration_s=1.5)
    moved = sim.read_state()
    # the impedance leaves a static error against the arm's unmodelled joint friction
    assert np.linalg.norm(moved.tcp_pos - goal) < 2e-3
    sim.move_to_joints(start.q, duration_s=1.5)
    back = sim.read_state()
    assert np.max(np.abs(back.q - start.q)) < math.radians(0.5)
    assert np.linalg.norm(back.tcp_pos - start.tcp_pos) < 3e-3
    assert np.max(np.abs(back.dq)) < 0.05  # settled
    sim.recover()
    sim.close()
