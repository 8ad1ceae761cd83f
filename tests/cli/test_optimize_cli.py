"""learn → optimize → execute through the command line, and its errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli.test_cli import run_cli


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("run")
    res = run_cli("demos", "synth", "--subjects", "1", "--per-subtask", "3", "--seed", "2",
                  "--out", str(run / "demos"), "--json")
    assert res.returncode == 0, res.stderr
    res = run_cli("learn", str(run / "demos" / "subject-00.h5"), "--out", str(run / "skill-00.h5"),
                  "--json")
    assert res.returncode == 0, res.stderr
    return run


@pytest.mark.slow
def test_optimize_resume_and_execute(run_dir: Path) -> None:
    args = ("optimize", str(run_dir), "--subject", "00", "--budgets", "3,2,2", "--optimizer",
            "random", "--json")
    res = run_cli(*args)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    # the push is skipped when no insertion worked (then it would only push on the shaft top)
    assert out["trials"] == (5 if out["skipped"] else 7)
    assert set(out["best"]) == ({"stage1", "stage2"} if out["skipped"] else
                                {"stage1", "stage2", "push"})
    journal = run_dir / "optimization" / "00" / "stage1" / "trials.jsonl"
    before = journal.read_bytes()
    # a second run without --resume refuses, and leaves the store as it was
    res = run_cli(*args)
    assert res.returncode == 2 and "resume" in res.stderr and "Traceback" not in res.stderr
    assert journal.read_bytes() == before
    res = run_cli(*args, "--resume")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["resumed_trials"] == out["trials"]
    assert journal.read_bytes() == before  # nothing repeated
    for skill in ("nominal", "optimized"):
        res = run_cli("execute", str(run_dir), "--subject", "00", "--skill", skill, "--reps", "2",
                      "--json")
        if skill == "optimized" and out["skipped"]:
            continue
        assert res.returncode == 0, res.stderr
        got = json.loads(res.stdout)
        assert got["reps"] == 2 and 0 <= got["successes"] <= 2
        assert set(got) >= {"successes", "reps", "failure_reasons"}


@pytest.mark.parametrize(("extra", "message"), [
    (("--budgets", "3,0,2"), "budgets"),
    (("--budgets", "3,2"), "--budgets: expected three positive trial counts"),
    (("--optimizer", "sgd"), "'sgd' is not one of 'bo', 'random', 'cma', 'tpe'"),
])
def test_optimize_bad_input_is_one_line(run_dir: Path, extra: tuple[str, ...], message: str) -> None:
    res = run_cli("optimize", str(run_dir), "--subject", "00", *extra, "--json")
    assert res.returncode == 2, res.stderr
    assert message in " ".join(res.stderr.split()) and "Traceback" not in res.stderr


def test_skill_file_missing_a_subtask(run_dir: Path, tmp_path: Path) -> None:
    from assemblylearn.skill.nominal import NominalSkill, load_nominal_skill, save_nominal_skill

    full = load_nominal_skill(run_dir / "skill-00.h5")
    (tmp_path / "demos").mkdir()
    (tmp_path / "run.json").write_text((run_dir / "run.json").read_text())
    save_nominal_skill(NominalSkill(subject="00", subtasks={"approach": full["approach"],
                                                            "insert": full["insert"]}),
                       tmp_path / "skill-00.h5")
    res = run_cli("optimize", str(tmp_path), "--subject", "00", "--json")
    assert res.returncode == 2 and "lacks subtask(s) ['push']" in res.stderr
    res = run_cli("execute", str(tmp_path / "nowhere"), "--subject", "00")
    assert res.returncode == 2 and "run.json: missing" in res.stderr


@pytest.mark.slow
def test_execute_renders_a_repetition_as_it_ran(run_dir: Path, tmp_path: Path) -> None:
    import imageio.v2 as imageio

    video = tmp_path / "rep.mp4"
    res = run_cli("execute", str(run_dir), "--subject", "00", "--skill", "nominal", "--reps", "1",
                  "--video", str(video), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["video"]["rep"] == 0 and out["video"]["path"] == str(video)
    # one frame per 1/30 s of every subtask that ran (each at least 2 s long)
    assert out["video"]["frames"] >= 60
    reader = imageio.get_reader(video)
    try:
        frame = reader.get_data(0)
    finally:
        reader.close()
    assert frame.shape == (480, 640, 3) and frame.std() > 10  # a scene, not a blank image
    bad = run_cli("execute", str(run_dir), "--subject", "00", "--reps", "1", "--video",
                  str(tmp_path / "v.mp4"), "--video-rep", "3")
    assert bad.returncode == 2 and "--video-rep 3" in bad.stderr
    assert not (tmp_path / "v.mp4").exists()


@pytest.mark.slow
def test_a_twins_optimized_skill_is_each_stages_first_trial(run_dir: Path, tmp_path: Path) -> None:
    """optimize --prior-from TWIN: every stage runs the twin's optimized skill first, its
    nominal point second; a twin of another task is refused in one line."""
    import shutil

    from assemblylearn.optimization.store import TrialStore
    from assemblylearn.skill.nominal import load_nominal_skill
    from assemblylearn.skill.optimized import save_optimized_parameters
    from assemblylearn.skill.skill import SubtaskParameters

    twin, real = tmp_path / "twin", tmp_path / "real"
    for d in (twin, real):
        d.mkdir()
        for name in ("run.json", "skill-00.h5"):
            shutil.copy(run_dir / name, d / name)
    # what an optimization on the twin returned (offsets from the learned skill)
    ins = SubtaskParameters(dx_m=0.0004, dy_m=-0.0003, dpsi_rad=0.004, dz_final_m=-0.003,
                            stiffness=(2000.0, 2100.0, 2200.0, 600.0, 700.0, 800.0))
    push = SubtaskParameters(dz_final_m=-0.006, wiggle_amplitude_rad=0.2,
                             stiffness=(2000.0, 2100.0, 1200.0, 600.0, 700.0, 800.0))
    save_optimized_parameters(twin / "skill-00.h5", {"insert": ins, "push": push},
                              {"optimizer": "bo"})
    budgets = ("--budgets", "2,2,3", "--optimizer", "random", "--json")
    res = run_cli("optimize", str(real), "--subject", "00", "--prior-from", str(twin), *budgets)
    assert res.returncode == 0, res.stderr
    nominal = load_nominal_skill(real / "skill-00.h5")
    xf = nominal["insert"].final_pose
    s1 = TrialStore.load(real / "optimization" / "00" / "stage1")
    first, second = (t.params for t in s1.trials[:2])
    assert first == pytest.approx({"x_m": xf[0] + 0.0004, "y_m": xf[1] - 0.0003,
                                   "psi_rad": xf[5] + 0.004})
    assert second == pytest.approx({"x_m": xf[0], "y_m": xf[1], "psi_rad": xf[5]})
    assert s1.header.nominal_trial == 1
    s2 = TrialStore.load(real / "optimization" / "00" / "stage2")
    assert s2.header.nominal_trial == 1
    assert s2.trials[0].params["z_m"] == pytest.approx(xf[2] - 0.003)
    assert [s2.trials[0].params[k] for k in ("k_x_n_per_m", "k_psi_nm_per_rad")] == \
        pytest.approx([2000.0, 800.0])
    out = json.loads(res.stdout)
    if not out["skipped"]:
        p = TrialStore.load(real / "optimization" / "00" / "push").trials[0].params
        assert p["z_m"] == pytest.approx(nominal["push"].final_pose[2] - 0.006)
        assert p["alpha_rad"] >= 0.2 - 1e-12  # in the box: the paper's α from 8°
    # resumed without the twin: refused, saying that the stage ran a prior's point first
    res = run_cli("optimize", str(real), "--subject", "00", "--resume", *budgets)
    assert res.returncode != 0 and "ran a prior's point first" in res.stderr, res.stderr
    assert "Traceback" not in res.stderr
    assert TrialStore.load(real / "optimization" / "00" / "stage1").header.nominal_trial == 1
    other = tmp_path / "other"
    other.mkdir()
    info = json.loads((twin / "run.json").read_text())
    info["scenario_resolved"]["scene"] = {**info["scenario_resolved"]["scene"], "edited": 1}
    (other / "run.json").write_text(json.dumps(info))
    res = run_cli("optimize", str(real), "--subject", "00", "--prior-from", str(other),
                  "--resume", *budgets)
    assert res.returncode == 2 and "a run of another task" in res.stderr and "scene" in res.stderr
    assert "Traceback" not in res.stderr
