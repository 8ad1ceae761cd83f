"""Execution at the protocol's layouts, and the run directory."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from assemblylearn.errors import RecordError
from assemblylearn.evaluation.execute import execute_skill
from assemblylearn.evaluation.results import ExecutionResult, add_failure_examples
from assemblylearn.evaluation.rundir import RunDir, run_of_demos_dir
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.seam.cell import Verdict
from assemblylearn.seam.record import FailureKind, TrialRecord
from assemblylearn.sim.simulator import Simulator
from assemblylearn.skill.skill import Skill, SubtaskParameters
from tests.skill.test_skill import _scripted_nominal


def test_execution_layouts_follow_the_protocol(paper) -> None:
    taught = paper.teaching_layout(3, 2)
    reps = [paper.execution_layout(3, 2, r) for r in range(200)]
    dx = np.array([la.x_m - taught.x_m for la in reps])
    dpsi = np.degrees([la.psi_rad - taught.psi_rad for la in reps])
    # one placement error per subject (within ±3 mm, ±1.5°) plus small per-repetition jitter
    assert abs(dx.mean()) <= 0.003 + 1e-4 and abs(dpsi.mean()) <= 1.5 + 0.02
    assert dx.std() == pytest.approx(0.0002, rel=0.2)
    assert dpsi.std() == pytest.approx(0.1, rel=0.2)
    phases = np.array([la.tooth_phase_rad for la in reps])
    assert phases.std() == pytest.approx(paper.scene.gear.pitch_angle_rad / math.sqrt(12), rel=0.2)
    assert paper.execution_layout(3, 2, 5) == paper.execution_layout(3, 2, 5)
    relocated = load_scenario("relocated")
    assert relocated.teaching_layout(3, 2) == relocated.layout.nominal()
    far = relocated.execution_layout(3, 2, 0)
    assert math.hypot(far.x_m - 0.5, far.y_m) > 0.003  # executed away from where it was taught


def test_a_failure_is_keyed_by_its_subtask_and_kind_with_its_words_beside() -> None:
    rec = _stub_record("push", reason="safety stop: estimated force 41.0 N above 40 N",
                       kind=FailureKind.SAFETY_STOP)
    v = Verdict.failed(rec)
    assert (v.success, v.key) == (False, "push: safety stop")
    assert v.text == "push: safety stop: estimated force 41.0 N above 40 N"
    told = Verdict.failed(_stub_record("push"), kind=FailureKind.GOAL,
                          reason="the operator saw it not assembled")
    assert told.key == "push: goal" and told.text.endswith("the operator saw it not assembled")
    assert Verdict(success=True).key == Verdict(success=True).text == ""
    # a few words per key, which differ before their numbers; the first ones kept
    ex = add_failure_examples({}, {"insert: goal": [
        "insert: blocked: gear rests on the shaft top, 5.4 mm off",
        "insert: blocked: gear rests on the shaft top, 6.1 mm off",
        "insert: off the shaft: 9.0 mm", "insert: stuck on the shaft: 3 mm", "insert: x 1"]})
    assert ex["insert: goal"] == ["insert: blocked: gear rests on the shaft top, 5.4 mm off",
                                  "insert: off the shaft: 9.0 mm",
                                  "insert: stuck on the shaft: 3 mm"]


def _stub_record(subtask: str, *, reason: str = "", kind: FailureKind | None = None
                 ) -> TrialRecord:
    z = np.zeros((1, 3))
    return TrialRecord(subtask=subtask, t=np.zeros(1), x_pos=z, x_quat=np.ones((1, 4)),
                       xd_pos=z, xd_quat=np.ones((1, 4)), f_hat=np.zeros((1, 6)),
                       tau=np.zeros((1, 7)), q=np.zeros((1, 7)), dq=np.zeros((1, 7)),
                       status="failed" if kind else "success", reason=reason,
                       failure_kind=kind)


def test_run_dir_info_guards_against_another_run(tmp_path: Path) -> None:
    rd = run_of_demos_dir(tmp_path / "run" / "demos")
    assert rd.root == tmp_path / "run"
    with pytest.raises(RecordError, match=r"run\.json: missing"):
        rd.read_info()
    rd.write_info({"scenario": "paper", "seed": 1})
    rd.write_info({"scenario": "paper", "seed": 1, "subjects": 3})
    with pytest.raises(RecordError, match="belongs to another run"):
        rd.write_info({"scenario": "paper", "seed": 2})
    assert RunDir(tmp_path / "run").read_info()["seed"] == 1


@pytest.mark.slow
def test_execute_skill_counts_successes_and_saves_records(paper, tmp_path: Path) -> None:
    sim = Simulator(paper.sim_config(), paper.teaching_layout(0, 0))
    nominal = _scripted_nominal(sim, paper)
    push_k = (2500.0, 2500.0, paper.trial.push_stiffness_z_n_per_m, 500.0, 500.0, 500.0)
    good = Skill(nominal=nominal, parameters={"push": SubtaskParameters(stiffness=push_k)})
    res = execute_skill(paper, good, seed=0, subject=0, reps=2, out_dir=tmp_path)
    assert res.reps == 2 and res.successes + sum(res.failure_reasons.values()) == 2
    assert len(list(tmp_path.glob("rep-00-*.h5"))) >= 2
    # 8 mm off: the insertion rests on the shaft's top, which only the simulator's monitor
    # sees; the push runs as on the arm, 8 mm off too, and the reason is the first failure
    bad = good.with_parameters("insert", SubtaskParameters(dx_m=0.008)).with_parameters(
        "push", SubtaskParameters(dx_m=0.008, stiffness=push_k))
    res = execute_skill(paper, bad, seed=0, subject=0, reps=2)
    assert res.successes == 0
    # counted by where and how it failed, the words beside
    assert res.failure_reasons == {"insert: goal": 2}
    assert [o.failure for o in res.repetitions] == ["insert: goal"] * 2
    assert res.failure_examples["insert: goal"][0].startswith(
        "insert: blocked: gear rests on the shaft top")
    # only the insertion off: the push moves from the shaft's top to its own setpoint,
    # over the shaft, and assembles, as a real arm would
    half = good.with_parameters("insert", SubtaskParameters(dx_m=0.008))
    assert execute_skill(paper, half, seed=0, subject=0, reps=1).successes == 1
    assert ExecutionResult.from_json(json.loads(json.dumps(res.to_json()))) == res
