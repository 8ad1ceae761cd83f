"""A task with a partner part (``[parts.partner]``): the gearbox exported with its pin
teeth, its shaft on a bearing and the installed gear as the partner on its hinge, checked
against the primitive scene it was exported from (real physics, short runs)."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from assemblylearn.errors import ConfigError
from assemblylearn.scenario.layout import Layout
from assemblylearn.scenario.loader import Scenario, load_scenario
from assemblylearn.sim import partgen
from assemblylearn.sim.scripted import run_scripted_trial
from assemblylearn.sim.simulator import Simulator
from assemblylearn.sim.task_cell import task_geometry
from assemblylearn.sim.task_check import check_task


@pytest.fixture(scope="module")
def toothed_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("toothed")
    return partgen.write_gearbox_task(load_scenario("paper").scene, folder, teeth=True)


@pytest.fixture(scope="module")
def toothed(toothed_file: Path) -> Scenario:
    return load_scenario(toothed_file)


def test_the_toothed_gearbox_checks_as_its_primitives(paper: Scenario, toothed: Scenario
                                                      ) -> None:
    """Its parts decompose exactly (each pin its own hull), the check goes to depth in mesh
    and measures the primitives' capture, and the golden descents stop on the shaft top."""
    result, cell = check_task(toothed)
    assert result.passed, result.problems
    parts = {p.name: p for p in result.parts}
    assert set(parts) == {"parts.held", "parts.fixed", "parts.partner"}
    n = paper.scene.gear.n_teeth
    assert parts["parts.partner"].pieces == n + 1  # the web and one hull per pin
    assert parts["parts.held"].pieces >= n + 4  # the pins and the web cut round its hole
    assert max(p.worst_error_mm for p in result.parts) < 1e-3
    assert abs(result.capture_radius_mm - paper.scene.capture_radius_m * 1e3) <= 0.3
    assert result.depth_reached_mm == pytest.approx(paper.scene.shaft.length_m * 1e3, abs=0.5)
    for off in (0.015, 0.025, 0.035):
        rest = cell.descend(off, (1.0, 0.0))
        assert abs(rest.depth_m) <= 0.0005, (off, rest)


@pytest.mark.parametrize("phase_deg", [5.0, -5.5])
def test_the_partner_blocks_out_of_phase_and_the_wiggle_meshes_as_on_the_primitives(
        paper: Scenario, toothed: Scenario, phase_deg: float) -> None:
    """Scripted assemblies at a tooth phase near half a pitch (6°): with the push's wiggle
    the gear meshes and seats, without it the partner's teeth stop it 15 mm above the
    seat, in the primitive scene and in the scene of meshes alike."""
    layout = Layout(x_m=0.5, y_m=0.0, psi_rad=0.0, tooth_phase_rad=math.radians(phase_deg))
    for sc in (paper, toothed):
        for amplitude, seated in ((10.0, True), (0.0, False)):
            sim = Simulator(sc.sim_config(), layout)
            assert sim.has_partner
            cfg = dataclasses.replace(sc.trial, wiggle_amplitude_deg=amplitude)
            summary, records = run_scripted_trial(sim, cfg)
            assert summary["seated"] is seated and summary["meshed"] is seated, (sc.name, summary)
            if not seated:
                assert re.search(r"blocked by the (installed gear|partner part)'s teeth: "
                                 r"1[45]\.\d mm above the seat", summary["reason"]), summary
    # the shaft turns on its bearing under the wiggle (the gear on it is turned into
    # mesh), and the simulator reads its angle
    sim = Simulator(toothed.sim_config(), layout)
    _, records = run_scripted_trial(sim, toothed.trial)
    final = records[-1].truth.final if records[-1].truth else {}
    assert abs(float(final["shaft_angle_rad"])) > 1e-4, final


def test_a_partner_out_of_mesh_or_inside_the_fixed_part_is_refused_before_any_simulation(
        toothed: Scenario, tmp_path: Path) -> None:
    task = toothed.task_config()
    assert task is not None and task.parts.partner is not None
    partner = task.parts.partner
    half = dataclasses.replace(partner, rpy_deg=(0.0, 0.0, partner.rpy_deg[2] + 6.0))
    with pytest.raises(ConfigError, match=r"parts\.partner \(.*gearbox-partner\.obj\): "
                                          r"parts\.held, .* overlaps it .* not in mesh"):
        task_geometry(dataclasses.replace(task, parts=dataclasses.replace(task.parts,
                                                                          partner=half)))
    inside = dataclasses.replace(partner, pos_m=(0.0, 0.0, partner.pos_m[2]))
    with pytest.raises(ConfigError, match=r"parts\.partner \(.*\): overlaps parts\.fixed"):
        task_geometry(dataclasses.replace(task, parts=dataclasses.replace(task.parts,
                                                                          partner=inside)))
    with pytest.raises(ConfigError, match="period_deg must be in"):
        dataclasses.replace(partner, period_deg=200.0)


@pytest.mark.slow
def test_a_quick_reproduction_of_the_toothed_gearbox_gives_the_primitives_rates(
        toothed_file: Path, tmp_path: Path) -> None:
    """``reproduce --quick`` on the gearbox of meshes and on its primitives, seed 0.

    The optimized skills succeed as often (each within the other's Wilson interval). The
    learned skills are taught in each scene and so differ: with three demonstrations per
    subtask the HMM picks per DoF one of three recordings, and recordings a fraction of a
    millimetre apart flip its pick (seed 0: HMM 1/9 on the primitives, 6/9 on the meshes).
    So the cells are compared on the same learned skills: each run's, executed in both
    scenes at the same layouts, succeeds as often within the Wilson interval (seed 0: the
    primitives' skills 1/9 and 2/9, the meshes' 5/9 and 6/9)."""
    from assemblylearn.evaluation.campaign import CampaignConfig, run_campaign
    from assemblylearn.evaluation.execute import execute_skill, search_config
    from assemblylearn.evaluation.report import wilson_interval
    from assemblylearn.skill.nominal import load_nominal_skill
    from assemblylearn.skill.skill import Skill

    runs = {"paper": "paper", "meshes": str(toothed_file)}
    out = {name: run_campaign(CampaignConfig.quick(scenario=sc, seed=0), tmp_path / name,
                              workers=2).to_json() for name, sc in runs.items()}
    lo, hi = out["paper"]["hmm_bo_success_ci"]
    assert lo <= out["meshes"]["hmm_bo_success_rate"] <= hi, out["meshes"]["hmm_bo_success_rate"]
    scenarios = {name: load_scenario(sc) for name, sc in runs.items()}
    for taught in runs:
        ok = {}
        for cell, sc in scenarios.items():
            ok[cell] = sum(execute_skill(
                sc, Skill(nominal=load_nominal_skill(tmp_path / taught / f"skill-{s:02d}.h5"),
                          search=search_config(sc)), seed=0, subject=s, reps=3).successes
                for s in range(3))
        lo, hi = wilson_interval(ok["paper"], 9)
        assert lo <= ok["meshes"] / 9 <= hi, (taught, ok)
