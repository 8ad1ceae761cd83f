"""Provenance: what made an artefact, and a run directory that refuses other inputs."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from assemblylearn.errors import RecordError
from assemblylearn.evaluation.rundir import RunDir, run_scenario
from assemblylearn.provenance import (
    PACKAGES,
    SIMD_FLAGS,
    describe,
    digest,
    provenance,
    resolved_scenario,
    scenario_changes,
    scenario_digest,
    source_commit,
)
from assemblylearn.scenario.loader import load_scenario


def test_the_digest_is_of_the_resolved_values_not_of_the_name_or_the_file() -> None:
    paper = load_scenario("paper")
    assert scenario_digest(paper) == scenario_digest(load_scenario("paper"))
    assert scenario_digest(paper) != scenario_digest(load_scenario("relocated"))
    stiffer = dataclasses.replace(paper, control=dataclasses.replace(
        paper.control, stiffness_translational_n_per_m=3000.0))
    assert scenario_digest(stiffer) != scenario_digest(paper)
    assert digest({"a": 1, "b": [1.5, 2]}) == digest({"b": [1.5, 2], "a": 1})
    assert scenario_changes(resolved_scenario(paper), resolved_scenario(stiffer)) == [
        "control.stiffness_translational_n_per_m: 2500.0 → 3000.0"]


def test_provenance_names_the_commit_the_versions_and_the_command() -> None:
    prov = provenance(load_scenario("paper"), argv=["/opt/venv/bin/assemblylearn", "reproduce"])
    assert set(prov["versions"]) >= {"python", "assemblylearn", *PACKAGES}
    assert prov["versions"]["mujoco"].startswith("4.")
    assert prov["command"] == ["assemblylearn", "reproduce"]
    assert prov["scenario_digest"] == scenario_digest(load_scenario("paper"))
    commit, _ = source_commit()
    assert prov["commit"] == commit and (commit is None or len(commit) == 40)
    line = describe(prov)
    assert "mujoco 4." in line and "scenario sha256:" in line
    assert describe(None) == "provenance not recorded"
    # the machine: the physics' rounding, and so single trials, differ between CPUs
    mach = prov["machine"]
    assert set(mach) == {"system", "cpu", "simd"} and mach["cpu"]
    assert set(mach["simd"]) <= set(SIMD_FLAGS)
    assert line.endswith(f"on {mach['cpu']}")


def test_a_report_names_every_machine_that_made_part_of_its_run(tmp_path: Path) -> None:
    from assemblylearn.evaluation.report import run_provenance

    rd = RunDir(tmp_path / "run")
    rd.write_info({"scenario": "paper", "seed": 0}, scenario=load_scenario("paper"))
    assert "mixed" not in run_provenance(rd, "paper")
    info = json.loads(rd.info_path.read_text())
    elsewhere = {**info["made_by"][0], "machine": {"system": "Linux x86_64",
                                                   "cpu": "another CPU", "simd": []}}
    info["made_by"].append(elsewhere)
    rd.info_path.write_text(json.dumps(info))
    mixed = run_provenance(rd, "paper")["mixed"]
    assert [m["machine"]["cpu"] for m in mixed] == ["another CPU"]
    assert describe(mixed[0]).endswith("on another CPU")


def test_a_run_made_under_other_scenario_values_is_refused_by_field(tmp_path: Path) -> None:
    base = tmp_path / "mine.toml"
    base.write_text('base = "paper"\n[control]\nstiffness_translational_n_per_m = 2500.0\n')
    rd = RunDir(tmp_path / "run")
    rd.write_info({"scenario": str(base), "seed": 0, "search": False},
                  scenario=load_scenario(base))
    info = json.loads(rd.info_path.read_text())
    assert info["scenario_digest"] == scenario_digest(load_scenario(base))
    assert info["made_by"][0]["versions"]["mujoco"].startswith("4.")
    run_scenario(rd)  # unchanged: accepted
    base.write_text('base = "paper"\n[control]\nstiffness_translational_n_per_m = 3000.0\n')
    before = rd.info_path.read_bytes()
    with pytest.raises(RecordError, match=r"control\.stiffness_translational_n_per_m: 2500\.0 → 3000\.0"):
        run_scenario(rd)
    with pytest.raises(RecordError, match="--rerun-changed"):
        rd.write_info({"scenario": str(base), "seed": 0, "search": False},
                      scenario=load_scenario(base))
    assert rd.info_path.read_bytes() == before
    (rd.root / "skill-00.h5").write_bytes(b"old")
    kept = rd.set_aside()
    assert kept == rd.root / "superseded-1"
    assert (kept / "skill-00.h5").read_bytes() == b"old" and (kept / "run.json").exists()
    assert sorted(p.name for p in rd.root.iterdir()) == ["superseded-1"]
