"""Bad parts for a task of meshes: each refused with exit 2 and one line that names the
file and what is wrong, before anything is simulated (the check cell is never built)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import trimesh
from typer.testing import CliRunner

from assemblylearn.cli.app import app
from assemblylearn.sim import partgen, task_check


@pytest.fixture(autouse=True)
def _nothing_simulated(monkeypatch: pytest.MonkeyPatch) -> None:
    def simulate(*args: object, **kwargs: object) -> None:
        raise AssertionError("a refused task reached the simulation")

    monkeypatch.setattr(task_check.CheckCell, "__init__", simulate)


def _task(folder: Path, **edits: str) -> Path:
    """The round-peg task written into ``folder``, its file's lines ``key = ...`` replaced
    (``section.key`` names the key of a table)."""
    path = partgen.write_task(partgen.peg_task("round-peg"), folder)
    text = path.read_text()
    for dotted, value in edits.items():
        table, key = dotted.split(".")
        head = f"[{table.replace('_', '.')}]\n"
        start = text.index(head) + len(head)
        end = text.find("\n[", start)
        end = len(text) if end < 0 else end
        body = text[start:end]
        line = f"{key} = {value}\n"
        body = (re.sub(rf"^{key} = .*\n", line, body, flags=re.M) if f"\n{key} =" in "\n" + body
                else line + body)
        text = text[:start] + body + text[end:]
    path.write_text(text)
    return path


def refused(task: Path | str, *says: str) -> str:
    res = CliRunner().invoke(app, ["task", "check", str(task)])
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.exit_code == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    for phrase in says:
        assert phrase in lines[0], lines[0]
    return lines[0]


def test_collision_geometry_that_would_close_the_hole_is_refused(tmp_path: Path) -> None:
    task = _task(tmp_path, **{"parts_fixed.decomposition": '"hull"'})
    refused(task, "round-peg-fixed.obj", "close the hole", "clearance")


def test_a_mesh_with_a_missing_face_is_refused(tmp_path: Path) -> None:
    task = _task(tmp_path)
    obj = tmp_path / "meshes" / "round-peg-fixed.obj"
    lines = obj.read_text().splitlines()
    last_face = max(i for i, ln in enumerate(lines) if ln.startswith("f "))
    obj.write_text("\n".join(lines[:last_face] + lines[last_face + 1:]) + "\n")
    refused(task, "round-peg-fixed.obj", "not watertight")


def test_a_mesh_in_millimetres_without_its_scale_is_refused(tmp_path: Path) -> None:
    task = _task(tmp_path, **{"parts_held.scale": "1.0"})
    refused(task, "round-peg-held.obj", "scale = 0.001")


def test_an_axis_that_misses_the_hole_is_refused(tmp_path: Path) -> None:
    task = _task(tmp_path, **{"insertion.mouth_m": "[0.015, 0.0, 0.1]"})
    refused(task, "round-peg-fixed.obj", "misses the hole")


def test_a_held_part_wider_than_the_hole_is_refused(tmp_path: Path) -> None:
    task = _task(tmp_path)
    wide = partgen.peg("round", width_mm=10.4, chamfer_mm=0.5)
    (tmp_path / "meshes" / "round-peg-held.obj").write_text(
        trimesh.exchange.obj.export_obj(wide, include_normals=False, header=None))
    refused(task, "round-peg-held.obj", "wider than the hole")


def test_a_mesh_file_that_is_not_there_or_changed_is_refused(tmp_path: Path) -> None:
    task = _task(tmp_path, **{"parts_held.mesh": '"meshes/nope.obj"'})
    refused(task, "parts.held.mesh", "no such file", "nope.obj")
    task = _task(tmp_path / "b", **{"parts_held.mesh_sha256": '"' + "0" * 64 + '"'})
    refused(task, "parts.held.mesh_sha256", "the mesh changed")


def test_a_task_without_an_insertion_or_with_one_pointing_up_is_refused(tmp_path: Path) -> None:
    task = _task(tmp_path, **{"insertion.axis": "[0.0, 0.0, 1.0]"})
    refused(task, "insertion", "must point down")
    text = _task(tmp_path / "b").read_text()
    (tmp_path / "b" / "round-peg.toml").write_text(text[:text.index("[insertion]")])
    refused(tmp_path / "b" / "round-peg.toml", "[parts] and [insertion]")


def test_a_partner_inside_the_fixed_part_is_refused_in_one_line(tmp_path: Path) -> None:
    task = _task(tmp_path)  # the peg as a partner at the layout's origin: in the block
    task.write_text(task.read_text() + '\n[parts.partner]\nmesh = "meshes/round-peg-held.obj"\n'
                    'scale = 0.001\njoint = "hinge"\n')
    refused(task, "parts.partner", "round-peg-held.obj", "overlaps parts.fixed")


@pytest.mark.slow
def test_coacd_on_the_whole_block_closes_its_hole_and_is_refused(tmp_path: Path) -> None:
    # CoACD's concavity limit is a fraction of the part's size: at its default it leaves
    # pieces about a millimetre into a hole of 0.1 mm clearance
    task = _task(tmp_path, **{"parts_fixed.decomposition": '"coacd"'})
    refused(task, "round-peg-fixed.obj", "coacd", "close the hole")


def test_the_served_cell_takes_a_task_of_meshes_on_an_fr3_only() -> None:
    """A task serves as the gearbox does (tests/robot/test_franka.py), on the protocol
    simulator's arm: a Panda task is refused naming the robot to set."""
    res = CliRunner().invoke(app, ["sim", "serve", "--scenario", "round-peg"])
    assert res.exit_code == 2 and "is for a panda" in res.stderr, res.stderr
    assert 'robot = "fr3"' in res.stderr
