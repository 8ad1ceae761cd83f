"""The command line as scripts use it: one JSON object on stdout, clear errors, exit codes."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

TRIAL_KEYS = {"status", "reason", "seated", "meshed", "engagement_m", "axis_error_m",
              "sim_time_s", "wall_time_s"}


def run_cli(*args: str, env: dict[str, str] | None = None,
            cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "assemblylearn.cli.app", *args],
                          capture_output=True, text=True, env=full_env, cwd=cwd, timeout=600)


@pytest.mark.slow
def test_sim_trial_json_success() -> None:
    res = run_cli("sim", "trial", "--scenario", "paper", "--layout-seed", "1", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert TRIAL_KEYS <= set(out)
    assert out["status"] == "success" and out["seated"] and out["meshed"]
    assert out["sim_time_s"] > 10


@pytest.mark.slow
def test_sim_trial_offset_reports_blocked() -> None:
    res = run_cli("sim", "trial", "--layout-seed", "1", "--taught-offset-mm", "5", "0",
                  "--law", "franka", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["status"] == "failed" and "blocked" in out["reason"]


def test_unknown_scenario_and_bad_toml_are_one_line_errors(tmp_path: Path) -> None:
    res = run_cli("sim", "trial", "--scenario", "nope", "--json")
    assert res.returncode == 2 and res.stdout == ""
    assert "unknown scenario 'nope'" in res.stderr and "Traceback" not in res.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("[scene.gear]\nhole_clearance_m = -0.001\n")
    res = run_cli("sim", "trial", "--scenario", str(bad), "--json")
    assert res.returncode == 2
    assert "bad.toml" in res.stderr and "hole_clearance_m" in res.stderr
    res = run_cli("sim", "trial", "--law", "pid")
    assert res.returncode == 2 and "--law" in res.stderr


@pytest.mark.slow
def test_video_is_rendered_offscreen(tmp_path: Path) -> None:
    video = tmp_path / "trial.mp4"
    res = run_cli("sim", "trial", "--layout-seed", "2", "--video", str(video), "--fps", "4",
                  "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["video_frames"] >= 4 * 15 and video.stat().st_size > 10_000


def test_a_long_replay_plays_faster_so_that_its_video_stays_short() -> None:
    """A 150 s search by touch would be 4500 frames at 30 fps (over ten minutes to render
    under OSMesa): it plays 5× faster, into a 30 s video; a short trial plays at real time."""
    from types import SimpleNamespace

    from assemblylearn.sim.video import MAX_VIDEO_S, playback_speed

    def rec(seconds: float) -> SimpleNamespace:
        return SimpleNamespace(t=np.arange(0.0, seconds, 0.001))

    assert MAX_VIDEO_S == 30.0
    assert playback_speed([rec(20.0), rec(130.0)]) == pytest.approx(5.0, rel=1e-3)
    assert playback_speed([rec(3.0), rec(12.0)]) == 1.0


@pytest.mark.slow
def test_sim_scene_writes_an_mjcf_that_mujoco_loads_and_steps(tmp_path: Path) -> None:
    import mujoco

    out = tmp_path / "cell" / "scene.xml"
    res = run_cli("sim", "scene", "--layout-seed", "3", "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    m = mujoco.MjModel.from_xml_path(str(out))
    assert (m.nbody, m.ngeom, m.nmesh) == (info["nbody"], info["ngeom"], info["nmesh"])
    assert m.nmesh == 5  # the web's four quarters around the hub and the shaft's tip, inline
    d = mujoco.MjData(m)
    for _ in range(200):
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning)
    assert [p.name for p in out.parent.iterdir()] == ["scene.xml"]  # no temporary left


def test_sim_scene_refuses_a_directory_and_a_negative_seed(tmp_path: Path) -> None:
    res = run_cli("sim", "scene", "--out", str(tmp_path), "--json")
    assert res.returncode == 2 and "is a directory" in res.stderr and res.stdout == ""
    res = run_cli("sim", "scene", "--out", str(tmp_path / "s.xml"), "--layout-seed", "-1")
    assert res.returncode == 2 and "--layout-seed" in res.stderr
    assert not (tmp_path / "s.xml").exists()


def test_sim_serve_refuses_what_it_cannot_serve(tmp_path: Path) -> None:
    """Loopback addresses only; an FR3 scenario only (the protocol simulator's arm); nothing
    written on refusal."""
    res = run_cli("sim", "serve", "--hostname", "192.168.1.7", "--truth", str(tmp_path / "t.json"))
    assert res.returncode == 2 and "loopback address only" in res.stderr
    res = run_cli("sim", "serve", "--hostname", "localhost")
    assert res.returncode == 2 and "'localhost'" in res.stderr
    res = run_cli("sim", "serve", "--hostname", "127.0.0.5", "--scenario", "paper",
                  "--truth", str(tmp_path / "a" / "b" / "t.json"))
    assert res.returncode == 2 and "is for a panda" in res.stderr and 'robot = "fr3"' in res.stderr
    res = run_cli("sim", "serve", "--hostname", "127.0.0.5", "--truth", str(tmp_path / "t.txt"))
    assert res.returncode == 2 and "--truth" in res.stderr and ".json" in res.stderr
    res = run_cli("sim", "serve", "--hostname", "127.0.0.5", "--rep", "3")
    assert res.returncode == 2 and "--rep needs --run" in res.stderr
    res = run_cli("sim", "serve", "--hostname", "127.0.0.5", "--for-optimization")
    assert res.returncode == 2 and "--for-optimization needs --run" in res.stderr
    res = run_cli("sim", "serve", "--hostname", "127.0.0.5", "--replace", str(tmp_path))
    assert res.returncode == 2 and "--replace" in res.stderr and "JSON file" in res.stderr
    res = run_cli("sim", "serve", "--truth", str(tmp_path), "--hostname", "127.0.0.5")
    assert res.returncode == 2 and "is a directory" in res.stderr
    res = run_cli("sim", "serve", "--run", str(tmp_path / "run"), "--hostname", "127.0.0.5")
    assert res.returncode == 2 and "--run and --subject go together" in res.stderr
    res = run_cli("sim", "serve", "--run", str(tmp_path / "run"), "--subject", "00",
                  "--hostname", "127.0.0.5")
    assert res.returncode == 2 and "run.json: missing" in res.stderr
    res = run_cli("sim", "serve", "--run", str(tmp_path / "run"), "--subject", "00",
                  "--scenario", "paper-fr3", "--hostname", "127.0.0.5")
    assert res.returncode == 2 and "--scenario or --run/--subject" in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_missing_gl_backend_is_a_clear_message(tmp_path: Path) -> None:
    env = {"MUJOCO_GL": "glfw", "DISPLAY": ""}
    res = run_cli("sim", "trial", "--video", str(tmp_path / "v.mp4"), "--json", env=env)
    assert res.returncode == 2, res.stderr
    assert "offscreen rendering is not available" in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.slow
def test_bench_sim_json_has_the_ratios() -> None:
    res = run_cli("bench", "sim", "--repeats", "1", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("rtf_free", "rtf_contact", "rtf_floor_contact"):
        assert out[key] > 0, key
    # the controller's share is a difference of two timings: with one repeat on a busy
    # machine it can come out slightly negative, so only its presence is checked here
    assert math.isfinite(out["controller_over_physics"])
    assert out["shaped"]["rtf_floor_contact"] > out["shaped"]["rtf_contact"]


def test_demos_import_csv_then_show(tmp_path: Path) -> None:
    csv_path = tmp_path / "rec.csv"
    rows = ["t,x,y,z,qw,qx,qy,qz"] + [f"{i / 250:.4f},0.5,{0.001 * i:.4f},0.2,0,1,0,0"
                                       for i in range(100)]
    csv_path.write_text("\n".join(rows) + "\n")
    out = tmp_path / "subject-A.h5"
    for _ in range(2):
        res = run_cli("demos", "import", "csv", str(csv_path), "--subject", "05", "--subtask",
                      "insert", "--out", str(out), "--json")
        assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["n_demonstrations"] == 2
    res = run_cli("demos", "show", str(out), "--plot", str(tmp_path / "f.png"), "--json")
    assert res.returncode == 0, res.stderr
    shown = json.loads(res.stdout)
    assert shown["n_demonstrations"] == 2 and shown["rate_hz"] == 1000.0
    assert shown["per_subtask"] == {"approach": 0, "insert": 2, "push": 0}
    assert (tmp_path / "f.png").stat().st_size > 10_000


def test_demos_imported_into_a_run_directory_make_it_one_of_their_scenario(tmp_path: Path) -> None:
    csv_path = tmp_path / "rec.csv"
    rows = ["t,x,y,z,qw,qx,qy,qz"] + [f"{i / 250:.4f},0.5,{0.001 * i:.4f},0.2,0,1,0,0"
                                       for i in range(100)]
    csv_path.write_text("\n".join(rows) + "\n")
    out = tmp_path / "run" / "demos" / "alice.h5"
    res = run_cli("demos", "import", "csv", str(csv_path), "--subject", "alice", "--subtask",
                  "insert", "--out", str(out), "--scenario", "relocated", "--json")
    assert res.returncode == 0, res.stderr
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["scenario"] == "relocated" and info["seed"] == 0 and info["search"] is True
    assert info["scenario_digest"].startswith("sha256:") and info["made_by"][0]["command"]
    before = (tmp_path / "run" / "run.json").read_bytes()
    # the same run directory refuses demonstrations of another scenario, before importing
    res = run_cli("demos", "import", "csv", str(csv_path), "--subject", "alice", "--subtask",
                  "insert", "--out", str(out), "--scenario", "paper", "--json")
    assert res.returncode == 2 and "run.json" in res.stderr
    assert (tmp_path / "run" / "run.json").read_bytes() == before
    res = run_cli("demos", "show", str(out), "--json")
    assert json.loads(res.stdout)["n_demonstrations"] == 1


def test_demos_errors_exit_2_with_the_file_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y\n0,1,2\n")
    res = run_cli("demos", "import", "csv", str(bad), "--subject", "05", "--subtask", "insert",
                  "--out", str(tmp_path / "o.h5"), "--json")
    assert res.returncode == 2 and "bad.csv: missing columns" in res.stderr
    assert not (tmp_path / "o.h5").exists()
    res = run_cli("demos", "show", str(tmp_path / "missing.h5"))
    assert res.returncode == 2 and "missing.h5" in res.stderr


@pytest.mark.slow
def test_bench_demos_json() -> None:
    res = run_cli("bench", "demos", "--subjects", "1", "--workers", "1", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["demonstrations"] == 15 and out["demonstrations_per_minute"] > 0


@pytest.mark.parametrize(("args", "message"), [
    (("--budgets", "40,35"), "--budgets: expected three positive trial counts"),
    (("--budgets", "40,0,25"), "--budgets: expected three positive trial counts"),
    (("--optimizers", "bo,gradient"), "--optimizers: expected a comma-separated list"),
    (("--executor", "slurm"), "'slurm' is not one of 'local', 'ray'"),
])
def test_reproduce_refuses_bad_options_before_any_work(tmp_path: Path, args: tuple[str, ...],
                                                       message: str) -> None:
    res = run_cli("reproduce", "--quick", "--out", str(tmp_path / "run"), *args)
    assert res.returncode != 0
    assert message in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "run").exists()


def test_a_semicolon_csv_and_a_very_long_recording_are_named(tmp_path: Path) -> None:
    semi = tmp_path / "semi.csv"
    semi.write_text("t;x;y;z;qw;qx;qy;qz\n0;0.5;0;0.2;0;1;0;0\n0.001;0.5;0;0.2;0;1;0;0\n")
    res = run_cli("demos", "import", "csv", str(semi), "--subject", "05", "--subtask", "insert",
                  "--out", str(tmp_path / "o.h5"))
    assert res.returncode == 2 and "separated by another character than ','" in res.stderr
    long = tmp_path / "long.csv"
    long.write_text("t,x,y,z,qw,qx,qy,qz\n" + "".join(
        f"{i / 20:.2f},0.5,0,0.2,0,1,0,0\n" for i in range(20_001)))
    res = run_cli("demos", "import", "csv", str(long), "--subject", "05", "--subtask", "insert",
                  "--out", str(tmp_path / "o.h5"), "--rate-hz", "20")
    assert res.returncode == 0, res.stderr
    assert "lasts 1000 s, far longer than a subtask's" in res.stderr
