"""A task of meshes in the simulated arm's cell: the Panda holds the user's part at its
TCP under the sensorless impedance law, and the whole pipeline (teacher, learning,
optimization, execution, report) runs on it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from assemblylearn.config import from_mapping
from assemblylearn.evaluation.campaign import CampaignConfig, run_campaign
from assemblylearn.evaluation.execute import search_config
from assemblylearn.optimization.config import OptimizationConfig
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.sim.scripted import run_scripted_trial, scripted_plans
from assemblylearn.sim.simulator import Simulator
from assemblylearn.sim.task_scene import task_cell
from assemblylearn.skill.nominal import NominalSkill, nominal_from_plans
from assemblylearn.skill.skill import Skill, SubtaskParameters, run_skill

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def peg_sim() -> Simulator:
    sc = load_scenario("round-peg")
    return Simulator(sc.sim_config(), sc.layout.nominal())


def test_the_arm_inserts_the_peg_at_the_mouth_and_misses_it_two_and_a_half_millimetres_off(
        peg_sim: Simulator) -> None:
    sc = load_scenario("round-peg")
    summary, records = run_scripted_trial(peg_sim, sc.trial)
    assert summary["status"] == "success", summary["reason"]
    assert summary["seated"] and summary["axis_error_m"] < 0.0005
    assert len(records) == 3
    # the monitors read the measured capture (1.1 mm), not the gear's 3.3 mm
    assert peg_sim.geometry.capture_radius_m == pytest.approx(0.0011, abs=0.0002)
    peg_sim.reset()
    summary, records = run_scripted_trial(peg_sim, sc.trial, taught_dx_m=0.0025)
    assert summary["status"] == "failed" and records[-1].subtask == "insert"
    assert "part rests on the fixed part top" in summary["reason"], summary["reason"]
    assert "gear" not in summary["reason"] and "shaft" not in summary["reason"]


def test_the_controller_believes_the_part_lighter_than_it_is(peg_sim: Simulator) -> None:
    truth = peg_sim.model.body("gear")
    believed = peg_sim.ctrl_model.body("gear")
    sc = load_scenario("round-peg")
    assert sc.parts is not None
    volume = trimesh.load(sc.parts.held.path, force="mesh").volume * 1e-9  # mm³ → m³
    assert volume == pytest.approx(np.pi * 0.005 ** 2 * 0.04, rel=0.02)  # a 10 × 40 mm peg
    assert float(truth.mass[0]) == pytest.approx(7850 * volume, rel=1e-6)
    assert float(believed.mass[0]) == pytest.approx(0.85 * float(truth.mass[0]), rel=1e-6)


def test_the_search_reads_the_parts_measurements_not_the_gears() -> None:
    sc = load_scenario("round-peg-relocated")
    chk = task_cell(sc.sim_config()).check
    search = search_config(sc)
    assert search.enabled
    assert search.capture_radius_m == pytest.approx(chk.capture_radius_mm / 1000, rel=1e-9)
    assert search.capture_radius_m == pytest.approx(0.00117, abs=0.0002)  # not the gear's 3.3
    assert search.fall_radius_m == pytest.approx(chk.fall_radius_mm / 1000, rel=1e-9)
    assert search.defaults.radius_m == search.fall_radius_m  # give up where no top is left
    # a spiral of pitch p passes within p/2 of every point: p <= 2 x capture cannot miss it
    assert search.defaults.pitch_m <= 2 * search.capture_radius_m
    assert search.defaults.psi_sweep_rad == 0.0  # a round peg's turn changes nothing
    stage1 = from_mapping(OptimizationConfig, sc.optimization, source="round-peg-relocated").stage1
    assert stage1.search_pitch_m is not None
    assert stage1.search_pitch_m[1] <= 2 * search.capture_radius_m
    assert search_config(load_scenario("keyed-peg")).defaults.psi_sweep_rad > 0
    gearbox = load_scenario("relocated")
    assert search_config(gearbox) is gearbox.search


@pytest.fixture(scope="module")
def peg_nominal(peg_sim: Simulator) -> NominalSkill:
    """The scripted skill taught from the arm's ready pose (the plans start where the arm
    is: the module's cell may have been left anywhere by the tests before)."""
    peg_sim.reset()
    return nominal_from_plans(scripted_plans(peg_sim, load_scenario("round-peg").trial))


@pytest.mark.parametrize(("dx_mm", "dy_mm", "falls"), [(8.0, -5.0, 0), (-20.0, 12.0, 1)])
def test_the_search_finds_a_peg_hole_the_robot_was_not_told_of(
        peg_sim: Simulator, peg_nominal: NominalSkill, dx_mm: float, dy_mm: float,
        falls: int) -> None:
    """Taught at the hole, run as if the block stood off it: the peg lands on the block,
    spirals at the measured pitch and speed, and (20 mm off) slides off the block's edge
    once and searches again from where it fell; then it seats."""
    sc = load_scenario("round-peg-relocated")
    peg_sim.reset()
    p = SubtaskParameters(dx_m=dx_mm / 1000, dy_m=dy_mm / 1000)
    skill = Skill(nominal=peg_nominal, parameters={"approach": p, "insert": p, "push": p},
                  search=search_config(sc))
    records = run_skill(skill, peg_sim, default_stiffness=sc.control.stiffness())
    assert [r.succeeded for r in records] == [True, True, True], records[-1].reason
    info = records[1].summary["search"]
    assert isinstance(info, dict)
    assert info["contact"] == "shaft top" and info["engaged"] and info["falls"] == falls


def test_a_round_peg_is_optimized_without_turning_it(tmp_path: Path,
                                                     peg_nominal: NominalSkill) -> None:
    """A round part's turn changes nothing: the insertion's stages tune x, y (and z, K),
    never ψ, and the returned insertion keeps the learned ψ."""
    from assemblylearn.evaluation.optimize_skill import optimize_subject
    from assemblylearn.optimization.store import TrialStore

    sc = load_scenario("round-peg")
    cfg = from_mapping(OptimizationConfig, {**sc.optimization, "optimizer": "random"},
                       source="round-peg").with_budgets(2, 2, 2)
    opt = optimize_subject(sc, peg_nominal, seed=0, subject=0, cfg=cfg, directory=tmp_path)
    for stage in ("stage1", "stage2"):
        names = [p.name for p in TrialStore.load(tmp_path / stage).header.space.parameters]
        assert "psi_rad" not in names and {"x_m", "y_m"} <= set(names), names
    assert opt.parameters["insert"].dpsi_rad == 0.0
    keyed = load_scenario("keyed-peg")
    assert keyed.insertion is not None and "psi" in keyed.insertion.tuned


@pytest.mark.parametrize("seed", [0, 1])
def test_a_quick_reproduction_on_the_round_peg_reports_both_methods(tmp_path: Path,
                                                                    seed: int) -> None:
    """``reproduce --quick --scenario round-peg``: the teacher, learning, optimization and
    execution on a task of meshes, HMM and HMM+BO reported, the optimization no worse than
    the learned skill (on seeds 0 and 1: HMM 0/9 and 0/9, HMM+BO 3/9 and 9/9; the peg's
    1.17 mm capture against the ±3 mm the parts are re-placed by)."""
    cfg = CampaignConfig.quick(scenario="round-peg", seed=seed)
    res = run_campaign(cfg, tmp_path / "run", workers=2).to_json()
    for key in ("hmm_success_rate", "hmm_bo_success_rate"):
        rate, (lo, hi) = res[key], res[key.replace("rate", "ci")]
        assert 0.0 <= lo <= rate <= hi <= 1.0
    assert res["hmm_bo_success_rate"] >= res["hmm_success_rate"]
    assert len(res["trials_per_subject"]) == 3
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    held = info["scenario_resolved"]["parts"]["held"]
    assert held["mesh"] == "round-peg-held.obj" and len(held["mesh_sha256"]) == 64
    # the report speaks of the task's parts
    for examples in res["failure_examples"].values():
        for text in examples:
            assert "gear" not in text and "shaft" not in text, text
