"""Skill: parameters move the nominal setpoints as documented; running it on the simulator."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from assemblylearn.scenario.layout import Layout
from assemblylearn.seam import rotations
from assemblylearn.seam.record import FailureKind
from assemblylearn.sim.scripted import scripted_plans
from assemblylearn.sim.simulator import Simulator
from assemblylearn.skill.nominal import NominalSkill, nominal_from_plans
from assemblylearn.skill.skill import Skill, SubtaskParameters, run_skill, shifted_setpoint


def _line(n: int = 1001) -> tuple[np.ndarray, np.ndarray]:
    s = np.linspace(0, 1, n)[:, None]
    pos = np.array([0.5, 0.0, 0.2]) + s * np.array([0.0, 0.0, -0.04])
    quat = np.tile(rotations.euler_to_quat_wxyz(math.pi, 0, 0.1), (n, 1))
    return pos, quat


def test_shift_moves_the_final_pose_by_the_offsets() -> None:
    pos, quat = _line()
    p = SubtaskParameters(dx_m=0.002, dy_m=-0.003, dpsi_rad=math.radians(2), dz_final_m=-0.005)
    tr = shifted_setpoint(pos, quat, 1e-3, p)
    assert np.allclose(tr.pos[-1], pos[-1] + [0.002, -0.003, -0.005], atol=1e-12)
    assert np.allclose(tr.pos[0], pos[0] + [0.002, -0.003, 0.0], atol=1e-12)  # dz blends in
    psi = rotations.quat_wxyz_to_euler(tr.quat[-1])[2]
    assert psi == pytest.approx(0.1 + math.radians(2), abs=1e-12)
    assert np.allclose(tr.pos[500, 2], pos[500, 2] - 0.0025, atol=1e-9)  # half way, half of dz


def test_wiggle_is_added_over_the_subtask() -> None:
    pos, quat = _line(8001)
    tr = shifted_setpoint(pos, quat, 1e-3, SubtaskParameters(wiggle_amplitude_rad=0.2))
    psi = rotations.quat_wxyz_to_euler(tr.quat, unwrap=True)[:, 2]
    t = np.arange(8001) * 1e-3
    assert np.allclose(psi, 0.1 + 0.2 * np.sin(t), atol=1e-9)


def _scripted_nominal(sim: Simulator, paper) -> NominalSkill:
    return nominal_from_plans(scripted_plans(sim, paper.trial))


@pytest.mark.slow
def test_skill_runs_on_the_simulator_and_offsets_matter(paper) -> None:
    lay = Layout(x_m=0.51, y_m=0.01, psi_rad=0.02, tooth_phase_rad=0.05)
    sim = Simulator(paper.sim_config(), lay)
    nominal = _scripted_nominal(sim, paper)
    push_k = (2500.0, 2500.0, paper.trial.push_stiffness_z_n_per_m, 500.0, 500.0, 500.0)
    skill = Skill(nominal=nominal, parameters={"push": SubtaskParameters(stiffness=push_k)})
    k = paper.control.stiffness()
    recs = run_skill(skill, sim, default_stiffness=k)
    assert [r.status for r in recs] == ["success"] * 3, recs[-1].reason
    assert recs[-1].truth.final["seated"] and recs[-1].truth.final["meshed"]
    sim.reset()
    off = skill.with_parameters("insert", SubtaskParameters(dx_m=0.006)).with_parameters(
        "push", SubtaskParameters(dx_m=0.006, stiffness=push_k))
    recs = run_skill(off, sim, default_stiffness=k)
    # the monitor's verdict on the insertion is recorded, and the push runs, as on the arm
    assert [r.subtask for r in recs] == ["approach", "insert", "push"]
    assert recs[1].failure_kind is FailureKind.GOAL and "blocked" in recs[1].reason
    assert not recs[-1].truth.final["seated"]


def test_a_pressing_bound_raises_the_setpoint_to_start_less_f_over_k(paper) -> None:
    """``max_pressing_force_n``: nowhere below the robot's start height less f / K_z, the
    final depth raised by what it lacks; a bound the setpoint already keeps changes nothing."""
    scripted = nominal_from_plans(scripted_plans(Simulator(paper.sim_config(), paper.layout.nominal()),
                                                 paper.trial))
    # a learned push's lowest sample need not be its last: a 2 mm dip at 90 % of its path
    push = scripted["push"]
    u = np.linspace(0.0, 1.0, len(push.pos_m))
    dipped = push.pos_m - np.outer(0.002 * np.exp(-((u - 0.9) / 0.03) ** 2), [0.0, 0.0, 1.0])
    nominal = NominalSkill(subject="dipped", subtasks={
        **scripted.subtasks, "push": dataclasses.replace(push, pos_m=dipped)})
    start = nominal["push"].pos_m[0] + np.array([0.0, 0.0, 0.004])  # the gear 4 mm higher
    quat = nominal["push"].quat_wxyz[0]
    k = np.array([2500.0, 2500.0, 1460.0, 500.0, 500.0, 500.0])
    deep = SubtaskParameters(dz_final_m=-0.018, stiffness=tuple(k),  # type: ignore[arg-type]
                             wiggle_amplitude_rad=0.14)

    def plan(p: SubtaskParameters):
        return Skill(nominal=nominal, parameters={"push": p}).plan(
            "push", start_pos=start, start_quat=quat, default_stiffness=k)

    free = plan(deep).setpoint.pos
    bounded = plan(dataclasses.replace(deep, max_pressing_force_n=32.0)).setpoint.pos
    floor = start[2] - 32.0 / 1460.0
    assert free[:, 2].min() < floor - 0.005  # the deep push would press far harder
    assert int(np.argmin(free[:, 2])) < len(free) - 100  # at the dip, not at the end
    assert bounded[:, 2].min() == pytest.approx(floor, abs=1e-9)  # lifted to it, not past
    assert np.allclose(bounded[:, :2], free[:, :2], atol=1e-12)  # x, y as they were
    loose = dataclasses.replace(deep, max_pressing_force_n=200.0)
    assert np.array_equal(plan(loose).setpoint.pos, free)
    # it travels with the skill's parameters; a skill saved without it loads without it
    again = SubtaskParameters.from_dict(loose.to_dict())
    assert again == loose and "max_pressing_force_n" not in deep.to_dict()
    assert SubtaskParameters.from_dict(deep.to_dict()).max_pressing_force_n is None
    with pytest.raises(ValueError, match="max_pressing_force_n"):
        SubtaskParameters(max_pressing_force_n=0.0)
