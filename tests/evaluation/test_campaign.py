"""The campaign: Wilson intervals, a quick campaign end to end, resume after a kill."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from assemblylearn.evaluation.campaign import CampaignConfig, run_campaign
from assemblylearn.evaluation.report import cost_audit, success_vs_trials, wilson_interval
from assemblylearn.evaluation.results import SubjectResult, SuccessCurve
from assemblylearn.seam.plan import SUBTASKS
from assemblylearn.seam.record import FailureKind


def test_wilson_interval_golden_values() -> None:
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(3.8415 / 13.8415, abs=1e-4)  # z²/(n + z²)
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(10 / 13.8415, abs=1e-4)
    for n in range(1, 200):  # the interval always holds the rate itself (bars need it)
        for k in (0, n):
            lo, hi = wilson_interval(k, n)
            assert lo <= k / n <= hi
    lo, hi = wilson_interval(19, 150)
    assert (lo, hi) == pytest.approx((0.0826, 0.1894), abs=5e-4)
    with pytest.raises(ValueError, match="subjects"):
        CampaignConfig(subjects=0)


def test_cost_audit_counts_what_the_cost_could_not_see() -> None:
    base = {"subject": "00", "reps": 1, "hmm_successes": 0, "hmm_bo_successes": 0, "trials": 1}
    results = [SubjectResult.from_json(
        {**base, "stage_statuses": {"stage1": ["success", "failed", "failed", "success"]},
         "stage_penalized": {"stage1": [False, False, True, True]}}),
        SubjectResult.from_json({**base, "stage_statuses": {"stage1": ["failed"]},
                                 "stage_penalized": {"stage1": [False]}}),
        # a subject from before the audit: no statuses
        SubjectResult.from_json({**base, "stage_penalized": {}})]
    assert cost_audit(results) == {"stage1": {"success": 1, "false_success": 2,
                                              "false_failure": 1, "failure": 1}}


def test_abandoned_attempts_of_every_optimizer_reach_the_summary() -> None:
    def subject(sid: str, bo: int, rnd: int) -> SubjectResult:
        curve = {"trials": [0, 4], "successes": [1, 2], "reps": 2, "trials_run": 4}
        return SubjectResult.from_json({
            "subject": sid, "reps": 2, "hmm_successes": 1, "hmm_bo_successes": 2, "trials": 4,
            "abandoned_trials": {"stage1": bo},
            "curves": {"bo": {**curve, "optimizer": "bo", "abandoned_trials": bo},
                       "random": {**curve, "optimizer": "random", "abandoned_trials": rnd}}})

    results = [subject("00", 1, 0), subject("01", 2, 3)]
    curves = success_vs_trials(results)
    assert (curves["bo"].abandoned_trials, curves["random"].abandoned_trials) == (3, 3)
    # and a curve written before they were counted reads as none
    old = SuccessCurve.from_json({"optimizer": "bo", "trials": [0], "successes": [1], "reps": 2,
                                  "trials_run": 0})
    assert old.abandoned_trials == 0


@pytest.mark.slow
def test_quick_campaign_reports_both_methods(tmp_path: Path) -> None:
    cfg = CampaignConfig.quick(subjects=2)
    res = run_campaign(cfg, tmp_path / "run", workers=2).to_json()
    for key in ("hmm_success_rate", "hmm_bo_success_rate"):
        rate, (lo, hi) = res[key], res[key.replace("rate", "ci")]
        assert 0.0 <= lo <= rate <= hi <= 1.0
    assert (res["repetitions"] == 6 and res["trials_per_subject"] == [30, 30]) or \
        all(t <= 30 for t in res["trials_per_subject"])
    report = tmp_path / "run" / "report"
    assert json.loads((report / "summary.json").read_text())["subjects"] == 2
    assert (report / "success_rates.png").stat().st_size > 5_000
    text = (report / "README.md").read_text()
    assert "Wilson" in text and "re-placed ±3 mm / ±1.5° after teaching" in text and "±3 cm" in text
    # what the optimization cost in robot time, beside the paper's half hour
    assert len(res["robot_minutes_per_subject"]) == 2
    assert all(0.5 < m < 60 for m in res["robot_minutes_per_subject"])
    assert "Robot time spent optimizing" in text and "about 30 min per subject" in text
    audit = res["cost_audit"]
    assert set(audit) >= {"stage1", "stage2"}
    assert sum(audit["stage1"].values()) == sum(min(t, 16) for t in res["trials_per_subject"])
    # failures counted by subtask and kind, the words of each beside it in the report
    kinds = {k.value for k in FailureKind}
    for method in ("hmm", "hmm_bo"):
        for key in res[f"{method}_failure_reasons"]:
            subtask, kind = key.split(": ", 1)
            assert subtask in SUBTASKS and kind in kinds, key
            assert res["failure_examples"][f"{method}/{key}"] and f"- {key}: " in text


@pytest.mark.slow
def test_killed_campaign_resumes_without_recomputing_finished_subjects(tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = [sys.executable, "-m", "assemblylearn.cli.app", "reproduce", "--quick", "--workers",
            "1", "--out", str(out), "--json"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while not (out / "subjects" / "00.json").exists():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    first = json.loads((out / "subjects" / "00.json").read_text())
    res = run_campaign(CampaignConfig.quick(), out, workers=1).to_json()
    assert "00" not in res["recomputed_subjects"]
    assert res["per_subject"][0]["hmm_bo_successes"] == first["hmm_bo_successes"]
    assert res["subjects"] == 3


@pytest.mark.slow
def test_local_and_ray_executors_give_identical_results(tmp_path: Path) -> None:
    import ray

    cfg = CampaignConfig.quick(subjects=2, reps=2, budgets=(6, 4, 4))
    local = run_campaign(cfg, tmp_path / "local", workers=2, executor="local").to_json()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = run_campaign(cfg, tmp_path / "ray", workers=2, executor="ray").to_json()
    finally:
        ray.shutdown()
    volatile = {"wall_time_s", "step_wall_s", "report", "recomputed_subjects"}
    assert {k: v for k, v in local.items() if k not in volatile} == \
        {k: v for k, v in remote.items() if k not in volatile}


@pytest.mark.slow
def test_optimizers_give_success_versus_trials_curves(tmp_path: Path) -> None:
    cfg = CampaignConfig.quick(subjects=1, reps=2, budgets=(6, 4, 4), optimizers=("bo", "random"))
    res = run_campaign(cfg, tmp_path / "run", workers=1).to_json()
    curves = res["success_vs_trials"]
    assert set(curves) == {"bo", "random"}
    for c in curves.values():
        assert c["trials"] == [0, 2, 4, 6, 7, 9, 10, 11, 13, 14]
        assert c["success_rate"][0] == res["hmm_success_rate"]  # k = 0: the nominal skill
        assert all(lo <= r <= hi for r, (lo, hi) in zip(c["success_rate"], c["ci"], strict=True))
        # and the robot minutes those trials took: 0 at the start, growing by at least a
        # trial's return (5.8 s) per trial
        m = c["robot_minutes"]
        assert m[0] == 0.0 and len(m) == len(c["trials"])
        steps = itertools.pairwise(zip(c["trials"], m, strict=True))
        assert all(b - a >= (kb - ka) * 5.8 / 60 - 1e-3 for (ka, a), (kb, b) in steps)
    # the last point of the campaign's own optimizer is its HMM+BO column
    assert curves["bo"]["success_rate"][-1] == res["hmm_bo_success_rate"]
    assert (tmp_path / "run" / "optimization-random" / "00" / "stage1" / "trials.jsonl").exists()
    assert (tmp_path / "run" / "report" / "success_vs_trials.png").stat().st_size > 5_000
    text = (tmp_path / "run" / "report" / "README.md").read_text()
    assert "k=14" in text and "attempts abandoned |" in text and "bo: robot minutes" in text
    # the results depend on the budgets: the same directory refuses other ones
    from assemblylearn.errors import RecordError

    with pytest.raises(RecordError, match=r"run\.json.*another run.*budgets"):
        run_campaign(CampaignConfig.quick(subjects=1, reps=2, budgets=(6, 4, 5)),
                     tmp_path / "run", workers=1)


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_a_scenario_edited_between_two_runs_on_one_folder_is_refused_by_field(tmp_path: Path) -> None:
    """The run directory holds the scenario's digest: a second ``reproduce`` under edited
    values is refused, naming the field, and changes nothing; ``--rerun-changed`` sets the
    first run aside and runs again."""
    scenario = tmp_path / "cell.toml"
    scenario.write_text('base = "paper"\n[protocol]\njitter_xy_m = 0.0002\n')
    out = tmp_path / "run"
    args = [sys.executable, "-m", "assemblylearn.cli.app", "reproduce", "--quick", "--scenario",
            str(scenario), "--subjects", "1", "--reps", "1", "--budgets", "2,1,1", "--workers",
            "1", "--out", str(out)]
    first = subprocess.run([*args, "--videos"], capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stderr
    assert "HMM+BO" in first.stdout and "made by: commit" in first.stdout
    # the report shows the worst subject's repetition per method, as it ran
    videos = json.loads((out / "report" / "summary.json").read_text())["videos"]
    assert [v["method"] for v in videos] == ["HMM", "HMM+BO"]
    for v in videos:
        assert (out / "report" / v["file"]).stat().st_size > 10_000 and v["same_as_campaign"]
        assert f"]({v['file']})" in (out / "report" / "README.md").read_text()
    summary = json.loads((out / "report" / "summary.json").read_text())
    assert summary["provenance"]["scenario_digest"] == json.loads(
        (out / "run.json").read_text())["scenario_digest"]
    assert summary["report"] == "report/README.md"
    before = _tree(out)
    scenario.write_text('base = "paper"\n[protocol]\njitter_xy_m = 0.0004\n')
    again = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "Traceback" not in again.stderr
    assert "protocol.jitter_xy_m: 0.0002 → 0.0004" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    assert _tree(out) == before
    rerun = subprocess.run([*args, "--rerun-changed"], capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert _tree(out / "superseded-1") == before
    assert json.loads((out / "run.json").read_text())["scenario_resolved"]["protocol"][
        "jitter_xy_m"] == 0.0004


@pytest.mark.slow
def test_sigint_stops_a_campaign_at_once_keeps_what_finished_and_resumes_to_the_same(
        tmp_path: Path) -> None:
    cfg = CampaignConfig.quick(subjects=3, reps=1, budgets=(3, 2, 2))
    ref = run_campaign(cfg, tmp_path / "ref", workers=2).to_json()
    out = tmp_path / "run"
    args = [sys.executable, "-m", "assemblylearn.cli.app", "reproduce", "--quick", "--subjects",
            "3", "--reps", "1", "--budgets", "3,2,2", "--workers", "2", "--out", str(out), "--json"]
    # a session of its own: the SIGINT goes to its whole process group, as a terminal's
    # Ctrl-C does (the pool's workers get it too)
    # SIGINT as a terminal's Ctrl-C delivers it, even where this test runs with it ignored
    # (a background job inherits SIG_IGN, and Python then keeps it)
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 600
    while not list(out.glob("subjects/*.json")):  # until the first subject has finished
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    t0 = time.monotonic()
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:  # nothing of it outlives the test
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    # the workers stopped, the report of what finished written (figures included): 2 s on
    # an idle machine, up to 8 s on a loaded one
    assert time.monotonic() - t0 < 10.0 and proc.returncode == 130
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("subjects")]
    assert len(lines) == 1 and "run the same command again" in lines[0], err
    assert "Traceback" not in err
    finished = len(list((out / "subjects").glob("*.json")))
    assert finished < 3 and f"interrupted: {finished} of 3" in lines[0]
    assert json.loads((out / "report" / "summary.json").read_text())["subjects"] == finished
    again = subprocess.run(args, capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stderr
    volatile = {"wall_time_s", "step_wall_s", "report", "recomputed_subjects", "provenance"}
    got = json.loads(again.stdout)
    assert {k: v for k, v in got.items() if k not in volatile} == \
        {k: v for k, v in ref.items() if k not in volatile}


@pytest.mark.slow
def test_thinning_the_trial_records_changes_no_result(tmp_path: Path) -> None:
    """Keeping only the returned trials' full records (the default) against keeping all:
    the same campaign result, and far less on disk."""
    cfg = CampaignConfig.quick(subjects=1, reps=2, budgets=(4, 3, 3))
    thin = run_campaign(cfg, tmp_path / "thin", workers=1).to_json()
    full = run_campaign(CampaignConfig.quick(subjects=1, reps=2, budgets=(4, 3, 3),
                                             keep_records="all"), tmp_path / "all",
                        workers=1).to_json()
    volatile = {"wall_time_s", "step_wall_s", "report", "recomputed_subjects", "provenance"}
    assert {k: v for k, v in thin.items() if k not in volatile} == \
        {k: v for k, v in full.items() if k not in volatile}

    def records(root: Path) -> list[Path]:
        return sorted((root / "optimization").rglob("trial-*.h5"))

    kept, every = records(tmp_path / "thin"), records(tmp_path / "all")
    assert len(every) == sum(thin["trials_per_subject"]) and 0 < len(kept) <= 3
    assert sum(p.stat().st_size for p in kept) < sum(p.stat().st_size for p in every) / 2
