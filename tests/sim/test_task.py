"""Tasks of meshes: peg tasks from meshes the tests make, checked and measured in MuJoCo
(``task check``), and the packaged ones equal to what the generator makes."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh
from typer.testing import CliRunner

from assemblylearn.cli.app import app
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.sim import partgen
from assemblylearn.sim.task_check import TaskCheck, check_task

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", params=[t.name for t in partgen.PEG_TASKS])
def checked(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
            ) -> tuple[partgen.PegTask, TaskCheck, object]:
    task = partgen.peg_task(request.param)
    path = partgen.write_task(task, tmp_path_factory.mktemp(task.name))
    result, cell = check_task(load_scenario(path))
    return task, result, cell


def test_a_peg_task_made_here_passes_its_check_and_measures_its_own_geometry(checked) -> None:
    task, result, _ = checked
    assert result.passed, result.problems
    assert result.warnings == 0
    # the insertion at the mouth reaches its depth and the parts stay apart to 0.1 mm
    assert result.depth_reached_mm >= task.depth_mm - 0.5
    assert result.insertion_penetration_mm <= 0.1
    assert result.max_penetration_mm <= 0.5
    # the clearance is the mesh's, and the hole captures within its clearance and chamfers
    assert result.clearance_mm == pytest.approx(task.clearance_mm, abs=0.01)
    expected = task.clearance_mm + 2 * task.chamfer_mm
    assert abs(result.capture_radius_mm - expected) <= 0.2, result.capture_by_direction_mm
    # the block's top is the mouth's height, and the peg stays on it out to the block's edge
    assert abs(result.top_height_mm) <= 0.5
    half_diagonal = math.hypot(*task.peg_mm) / 2 if task.shape == "rect" else task.peg_mm[0] / 2
    assert 30.0 - 1.0 <= result.fall_radius_mm <= 30.0 + half_diagonal + 1.0
    # each part's collision geometry is named, counted and measured against its mesh
    held, fixed = result.parts
    assert held.method == "hull" and held.pieces == 1
    assert fixed.method.startswith("sectors") and fixed.pieces > 4
    assert max(held.worst_error_mm, fixed.worst_error_mm) <= 0.01


def test_ten_millimetres_off_the_mouth_the_peg_stops_on_the_block(checked) -> None:
    _, _, cell = checked
    for direction in ((1.0, 0.0), (0.0, -1.0)):
        off = cell.descend(0.010, direction)
        assert abs(off.depth_m) <= 0.0005, off  # on the top face, at the mouth's height
        assert off.lateral_m == pytest.approx(0.010, abs=0.001)
    on = cell.descend(0.0)
    assert on.depth_m >= cell.geo.depth_m - 0.0005


def test_the_packaged_tasks_are_what_the_generator_makes() -> None:
    for task in partgen.PEG_TASKS:
        sc = load_scenario(task.name)
        assert sc.parts is not None and sc.insertion is not None
        assert sc.insertion.symmetry == task.symmetry
        made = partgen.task_meshes(task)
        for part, mesh in zip((sc.parts.held, sc.parts.fixed), made, strict=True):
            packaged = trimesh.load(part.path, force="mesh")
            assert len(packaged.vertices) == len(mesh.vertices)
            # the same solid (the OBJ keeps 6 digits of millimetres)
            assert packaged.volume == pytest.approx(mesh.volume, rel=1e-6)
            d = np.linalg.norm(np.sort(packaged.vertices, axis=0) - np.sort(mesh.vertices, axis=0),
                               axis=1)
            assert d.max() <= 1e-5
            assert len(part.mesh_sha256) == 64


def test_task_check_writes_a_cell_that_mujoco_loads_and_says_what_made_it(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["task", "check", "round-peg", "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["passed"] and out["warnings"] == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml"))
    assert model.body("held").id > 0 and model.body("fixed").id > 0
    saved = json.loads((tmp_path / "check.json").read_text())
    assert saved["check"]["capture_radius_mm"] == out["capture_radius_mm"]
    made = saved["made_by"]
    assert made["scenario_digest"].startswith("sha256:")
    held = made["scenario"]["parts"]["held"]
    assert held["mesh"] == "round-peg-held.obj" and len(held["mesh_sha256"]) == 64
    assert "source_dir" not in held  # the machine's folder is not part of the task


def test_a_decomposition_is_made_once_per_mesh_and_made_again_when_the_mesh_changes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from assemblylearn.scenario.part_mesh import load_mesh
    from assemblylearn.sim import parts

    monkeypatch.setenv("ASSEMBLYLEARN_CACHE", str(tmp_path / "cache"))
    task = partgen.peg_task("keyed-peg")
    sc = load_scenario(partgen.write_task(task, tmp_path))
    assert sc.parts is not None
    fixed = sc.parts.fixed
    mesh = load_mesh(fixed, "parts.fixed")
    axis = dict(axis_point=np.array([0.0, 0.0, 0.1]), axis_dir=np.array([0.0, 0.0, -1.0]),
                near_m=0.008)
    first = parts.collision_geometry(fixed, "parts.fixed", mesh, **axis)
    made = sorted((tmp_path / "cache" / "parts").iterdir())
    assert len(made) == 1
    again = parts.collision_geometry(fixed, "parts.fixed", mesh, **axis)
    assert again == first  # read back whole, the time it took included
    other = mesh.copy()
    other.apply_translation([0.0, 0.0, 1e-4])
    parts.collision_geometry(fixed, "parts.fixed", other, **axis)
    assert len(list((tmp_path / "cache" / "parts").iterdir())) == 2


def test_the_gearbox_exported_as_meshes_measures_as_its_primitives(paper, tmp_path: Path) -> None:
    """The gear (its teeth a solid ring) and the shaft exported as meshes from the gearbox's
    primitives: the task check finds the primitives' clearance and capture (0.3 mm and
    3.3 mm, whose scene guides the gear in from 3.2 mm and not from 3.5 mm along a side,
    tests/sim/test_solids.py), and the golden descents stop on the shaft's top."""
    sc = load_scenario(partgen.write_gearbox_task(paper.scene, tmp_path))
    result, cell = check_task(sc)
    assert result.passed, result.problems
    assert result.clearance_mm == pytest.approx(paper.scene.gear.hole_clearance_m * 1e3, abs=0.01)
    assert abs(result.capture_radius_mm - paper.scene.capture_radius_m * 1e3) <= 0.3, \
        result.capture_by_direction_mm
    assert max(result.capture_by_direction_mm) - min(result.capture_by_direction_mm) <= 0.3
    assert abs(result.top_height_mm) <= 0.5
    for off in (0.015, 0.025, 0.035):
        for direction in ((1.0, 0.0), (0.0, -1.0), (-0.6, 0.8)):
            rest = cell.descend(off, direction)
            assert abs(rest.depth_m) <= 0.0005, (off, direction, rest)
    # the disc reaches past the shaft's chamfered top by its tip radius, and no farther
    top_half = (paper.scene.shaft.side_m / 2 - paper.scene.shaft.tip_chamfer_m) * 1e3
    tip = paper.scene.gear.tip_radius_m * 1e3
    assert tip <= result.fall_radius_mm <= tip + top_half + 4.0, result.fall_by_direction_mm


def test_the_held_parts_payload_is_its_solids_mass_properties_in_the_tcp_frame() -> None:
    """The real arm's payload of a task (``part_mesh.held_payload``): the packaged round peg,
    10 mm by 40 mm with 0.5 mm chamfers, turned to hang from the TCP along the tool's −z,
    against its mesh's volume and a solid cylinder's numbers (the mesh's polygonal section
    and its chamfers take 1.3 % of the cylinder's volume)."""
    from assemblylearn.scenario.part_mesh import held_payload

    sc = load_scenario("round-peg")
    assert sc.parts is not None
    held = sc.parts.held
    r, length = 0.005, 0.040
    mass = held.density_kg_m3 * math.pi * r * r * length
    load = held_payload(held)
    volume = trimesh.load(held.path, force="mesh").volume * held.scale ** 3
    assert load.mass_kg == pytest.approx(held.density_kg_m3 * volume, rel=1e-9)
    assert load.mass_kg == pytest.approx(mass, rel=0.02)
    np.testing.assert_allclose(load.com_m, [0.0, 0.0, -length / 2], atol=2e-4)
    inertia = np.array(load.inertia_kg_m2)
    m = load.mass_kg
    np.testing.assert_allclose(np.diag(inertia), [m * (3 * r * r + length ** 2) / 12] * 2
                               + [m * r * r / 2], rtol=0.02)
    assert np.abs(inertia - np.diag(np.diag(inertia))).max() <= 1e-3 * inertia.max()
    # a stated mass scales it, leaving its centre where it was
    stated = held_payload(dataclasses.replace(held, mass_kg=0.05))
    assert stated.mass_kg == 0.05 and stated.com_m == pytest.approx(load.com_m)
    assert np.array(stated.inertia_kg_m2) == pytest.approx(inertia * 0.05 / m)
