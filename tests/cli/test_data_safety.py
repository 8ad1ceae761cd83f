"""A tool that never loses or mixes a user's data: options that must be honoured, outputs
replaced whole, resumed optimizations that extend, workers that die with their parent."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from assemblylearn.cli.app import app
from assemblylearn.demos.record import SUBTASKS
from assemblylearn.demos.storage import write_demonstrations
from assemblylearn.errors import AssemblyLearnError
from assemblylearn.learning.learner import learn_skill
from assemblylearn.learning.synthetic import synthetic_set
from assemblylearn.optimization import StoreHeader, TrialOutcome, TrialStore, make_engine
from assemblylearn.optimization.loop import run_optimization
from assemblylearn.skill.nominal import save_nominal_skill
from tests.optimization.helpers import SPACE, smooth_value


def run(*args: str | Path) -> tuple[int, str, str]:
    res = CliRunner().invoke(app, [str(a) for a in args])
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run directory with run.json and a learned skill-00.h5."""
    root = tmp_path_factory.mktemp("run")
    (root / "run.json").write_text('{"scenario": "paper", "seed": 0}')
    demos = [d for k, s in enumerate(SUBTASKS)
             for d in synthetic_set(np.random.default_rng(40 + k), n_demos=3, duration_s=1.0,
                                    subtask=s, subject="00")[0]]
    write_demonstrations(root / "demos" / "subject-00.h5", demos)
    save_nominal_skill(learn_skill(root / "demos" / "subject-00.h5").skill, root / "skill-00.h5")
    return root


class Captured(AssemblyLearnError):
    pass


def capture(monkeypatch: pytest.MonkeyPatch, module: str, name: str) -> dict[str, Any]:
    """Replace ``module.name`` by a stub that keeps its keyword arguments and stops."""
    seen: dict[str, Any] = {}

    def stub(*args: Any, **kwargs: Any) -> Any:
        seen.update(kwargs)
        seen["args"] = args
        raise Captured("captured")

    monkeypatch.setattr(f"{module}.{name}", stub)
    return seen


def test_optimize_config_file_settings_are_honoured_and_merged_with_the_scenarios(
        run_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg_file = tmp_path / "opt.toml"
    cfg_file.write_text(textwrap.dedent("""
        [optimization]
        optimizer = "random"
        seed = 7
        [optimization.stage1]
        budget = 12
    """))
    seen = capture(monkeypatch, "assemblylearn.evaluation.optimize_skill", "optimize_subject")
    code, _, err = run("optimize", run_dir, "--subject", "00", "--config", cfg_file)
    assert code == 2 and "captured" in err
    cfg = seen["cfg"]
    assert (cfg.optimizer, cfg.seed, cfg.stage1.budget) == ("random", 7, 12)
    # the scenario's push ranges stay: the file does not name them
    assert cfg.push.k_z_n_per_m == (1000.0, 1500.0) and cfg.push.alpha_deg == (8.0, 15.0)
    # options given on the command line replace both
    run("optimize", run_dir, "--subject", "00", "--config", cfg_file, "--optimizer", "bo",
        "--budgets", "5,4,3")
    assert (seen["cfg"].optimizer, seen["cfg"].seed, seen["cfg"].budgets) == ("bo", 7, (5, 4, 3))


def test_reproduce_quick_honours_subjects_and_reps_and_has_its_own_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen = capture(monkeypatch, "assemblylearn.evaluation.campaign", "run_campaign")
    monkeypatch.chdir(tmp_path)
    run("reproduce", "--quick", "--subjects", "5", "--reps", "2")
    cfg, out = seen["args"]
    assert (cfg.subjects, cfg.reps, cfg.budgets) == (5, 2, (16, 8, 6))
    assert out == Path("runs/paper-quick")
    run("reproduce", "--quick")
    assert (seen["args"][0].subjects, seen["args"][0].reps) == (3, 3)
    run("reproduce", "--scenario", "relocated")
    assert seen["args"][1] == Path("runs/relocated") and seen["args"][0].subjects == 15


def _outcome(params: dict[str, float]) -> TrialOutcome:
    return TrialOutcome(value=smooth_value(SPACE, params))


def test_a_smaller_budget_returns_what_that_budget_would_have_run(tmp_path: Path) -> None:
    header = StoreHeader(optimizer="random", seed=1, space=SPACE, config_hash="x")
    with TrialStore.open(tmp_path / "s", header) as store:
        full = run_optimization(SPACE, _outcome, make_engine("random", SPACE, seed=1), store, 8)
    with TrialStore.open(tmp_path / "s", header, resume=True) as store:
        part = run_optimization(SPACE, _outcome, make_engine("random", SPACE, seed=1), store, 3)
    assert part.trials == full.trials[:3]
    assert part.best is not None and part.best.index < 3
    with TrialStore.open(tmp_path / "s", header, resume=True) as store:
        more = run_optimization(SPACE, _outcome, make_engine("random", SPACE, seed=1), store, 10)
    assert more.trials[:8] == full.trials and len(more.trials) == 10 and more.n_resumed == 8


def test_a_stage_whose_start_changed_starts_again_and_keeps_its_old_trials(tmp_path: Path) -> None:
    from assemblylearn.optimization.store import supersede

    old = StoreHeader(optimizer="random", seed=1, space=SPACE, config_hash="centre A")
    with TrialStore.open(tmp_path / "stage2", old) as store:
        run_optimization(SPACE, _outcome, make_engine("random", SPACE, seed=1), store, 3)
    kept: dict[str, str] = {}
    supersede(tmp_path / "stage2", old, kept)  # the same run: left alone
    assert kept == {} and (tmp_path / "stage2").exists()
    new = StoreHeader(optimizer="random", seed=1, space=SPACE, config_hash="centre B")
    supersede(tmp_path / "stage2", new, kept)
    assert kept == {"stage2": str(tmp_path / "stage2.superseded-1")}
    assert len(TrialStore.load(tmp_path / "stage2.superseded-1").trials) == 3
    assert not (tmp_path / "stage2").exists()


@pytest.mark.slow
def test_execute_replaces_the_records_of_an_earlier_execution_whole(run_dir: Path) -> None:
    for reps in ("2", "1"):
        code, _, err = run("execute", run_dir, "--subject", "00", "--reps", reps, "--json")
        assert code == 0, err
    out = run_dir / "execution" / "00" / "nominal"
    names = {p.name[:6] for p in out.glob("rep-*.h5")}  # a failed subtask ends the repetition
    assert names == {"rep-00"}
    assert (out / "summary.json").exists()
    assert not (run_dir / "execution" / "00" / "nominal.json").exists()  # the campaign's


WORKER_SCRIPT = """
import os, sys, time
from concurrent.futures import ProcessPoolExecutor
from assemblylearn.workers import die_with_parent

def work():
    print(os.getpid(), flush=True)
    time.sleep(120)

if __name__ == "__main__":
    with ProcessPoolExecutor(1, initializer=die_with_parent) as pool:
        pool.submit(work)
        time.sleep(120)
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_end_when_their_parent_is_killed(tmp_path: Path) -> None:
    script = tmp_path / "pool.py"
    script.write_text(WORKER_SCRIPT)
    with subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                          cwd=Path(__file__).resolve().parents[2]) as parent:
        assert parent.stdout is not None
        worker = int(parent.stdout.readline())
        assert _alive(worker)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(worker)


def _digest(path: Path) -> bytes:
    import hashlib

    return hashlib.sha256(path.read_bytes()).digest()


def test_learn_never_writes_over_demonstrations_or_an_optimized_skill(run_dir: Path,
                                                                      tmp_path: Path) -> None:
    from assemblylearn.skill.optimized import save_optimized_parameters
    from assemblylearn.skill.skill import SubtaskParameters

    # another subject's demonstrations, in a folder with a space and a non-ASCII letter
    folder = tmp_path / "dír with space"
    src = folder / "subject-00.h5"
    victim = folder / "subject-01.h5"
    folder.mkdir()
    src.write_bytes((run_dir / "demos" / "subject-00.h5").read_bytes())
    victim.write_bytes(src.read_bytes())
    before = _digest(victim)
    code, _, err = run("learn", src, "--out", victim)
    assert code == 2 and "already holds demonstrations" in err and str(victim) in err
    assert _digest(victim) == before
    # a skill whose optimized parameters a new nominal skill would drop
    skill = tmp_path / "skill-00.h5"
    skill.write_bytes((run_dir / "skill-00.h5").read_bytes())
    save_optimized_parameters(skill, {"insert": SubtaskParameters(dx_m=0.001)}, {"optimizer": "bo"})
    before = _digest(skill)
    code, _, err = run("learn", src, "--out", skill)
    assert code == 2 and "optimized parameters" in err and "--force" in err
    assert _digest(skill) == before
    code, _, err = run("learn", src, "--out", skill, "--force")
    assert code == 0, err
    code, _, err = run("learn", src, "--out", tmp_path / "skill.txt")
    assert code == 2 and "ending in .h5" in err


def test_sim_scene_never_writes_over_another_kind_of_file(run_dir: Path, tmp_path: Path) -> None:
    victim = tmp_path / "victim.h5"
    victim.write_bytes((run_dir / "demos" / "subject-00.h5").read_bytes())
    before = _digest(victim)
    code, _, err = run("sim", "scene", "--out", victim)
    assert code == 2 and "ending in .xml" in err and _digest(victim) == before
    notes = tmp_path / "notes.xml"
    notes.write_text("<notes>mine</notes>\n")
    code, _, err = run("sim", "scene", "--out", notes)
    assert code == 2 and "a file this tool did not write" in err
    assert notes.read_text() == "<notes>mine</notes>\n"
    code, _, err = run("sim", "scene", "--out", tmp_path / "scene.xml", "--json")
    assert code == 0, err
    code, _, err = run("sim", "scene", "--out", tmp_path / "scene.xml", "--json")  # its own kind
    assert code == 0, err


def test_demos_import_never_appends_to_another_kind_of_file(run_dir: Path, tmp_path: Path) -> None:
    csv_path = tmp_path / "rec.csv"
    csv_path.write_text("t,x,y,z,qw,qx,qy,qz\n" + "".join(
        f"{i / 250:.4f},0.5,0.0,0.2,0,1,0,0\n" for i in range(100)))
    skill = tmp_path / "skill-00.h5"
    skill.write_bytes((run_dir / "skill-00.h5").read_bytes())
    before = _digest(skill)
    code, _, err = run("demos", "import", "csv", csv_path, "--subject", "00", "--subtask",
                       "insert", "--out", skill)
    assert code == 2 and "already holds a skill" in err and _digest(skill) == before


def test_damaged_demonstrations_in_a_run_are_reported_never_made_anew(run_dir: Path,
                                                                      tmp_path: Path) -> None:
    """Imported demonstrations cut short: reproduce names the file and changes nothing,
    instead of putting the simulated teacher's in their place."""
    run_root = tmp_path / "run"
    demos = run_root / "demos" / "subject-00.h5"
    demos.parent.mkdir(parents=True)
    whole = (run_dir / "demos" / "subject-00.h5").read_bytes()
    demos.write_bytes(whole[:-1000])
    before = _digest(demos)
    code, _, err = run("reproduce", "--quick", "--subjects", "1", "--workers", "1",
                       "--out", run_root, "--json")
    assert code == 2 and str(demos) in err and "Traceback" not in err
    assert _digest(demos) == before
    assert not (run_root / "skill-00.h5").exists()


_VOLATILE = {"wall_time_s", "step_wall_s", "report", "recomputed_subjects", "provenance"}


@pytest.mark.slow
def test_a_full_disk_is_one_line_and_the_run_resumes_to_the_same_result(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import errno

    import assemblylearn.optimization.store as store_module
    from assemblylearn.evaluation.campaign import CampaignConfig, run_campaign

    cfg = CampaignConfig.quick(subjects=1, reps=1, budgets=(3, 2, 2))
    ref = run_campaign(cfg, tmp_path / "ref", workers=1).to_json()
    real, calls = store_module.save_trial_record, [0]

    def fills_the_disk(record: Any, path: Path) -> None:
        calls[0] += 1
        if calls[0] == 4:  # stage 1's last trial: its record does not fit
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path) + ".tmp")
        real(record, path)

    monkeypatch.setattr(store_module, "save_trial_record", fills_the_disk)
    args = ("reproduce", "--quick", "--subjects", "1", "--reps", "1", "--budgets", "3,2,2",
            "--workers", "1", "--out", tmp_path / "run", "--json")
    code, _, err = run(*args)
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("subjects")]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert "the disk is full" in lines[0] and str(tmp_path / "run" / "optimization") in lines[0]
    monkeypatch.setattr(store_module, "save_trial_record", real)
    code, out, err = run(*args)
    assert code == 0, err
    got = json.loads(out)
    assert {k: v for k, v in got.items() if k not in _VOLATILE} == \
        {k: v for k, v in ref.items() if k not in _VOLATILE}


def test_a_figure_on_a_full_disk_is_a_full_disk_not_a_crash(tmp_path: Path) -> None:
    """Matplotlib's PNG writer reports a full disk as an AttributeError; a figure that did
    not fit is an OSError naming it, and leaves no half-written file."""
    import errno

    from assemblylearn.figures import pyplot, save_figure

    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("mounting a small tmpfs needs root (CI runs as root)")
    try:
        plt = pyplot()
        fig, ax = plt.subplots(figsize=(12, 9))
        ax.imshow(np.random.default_rng(0).random((400, 400)))
        with pytest.raises(OSError) as exc:
            save_figure(fig, mnt / "big.png", dpi=200)
        assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(mnt / "big.png")
        assert list(mnt.iterdir()) == []
    finally:
        subprocess.run(["umount", str(mnt)], check=False)
