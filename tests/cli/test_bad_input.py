"""Hostile input, one test per class: each ends in one line naming the file, field or
value and what was expected, with exit 2, no traceback, and nothing already saved
changed. Every case fails before any simulation, so the file runs in seconds."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import stat
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from assemblylearn.cli.app import app
from assemblylearn.demos.record import SUBTASKS
from assemblylearn.demos.storage import read_demonstrations, write_demonstrations
from assemblylearn.learning.synthetic import synthetic_set

ROWS = "".join(f"{i * 0.001:.3f},0.5,0.0,0.2,0,1,0,0\n" for i in range(50))
CSV = "t,x,y,z,qw,qx,qy,qz\n" + ROWS
UNWRITABLE = Path("/proc/assemblylearn-test")  # no file can be made there, even by root


def run(*args: str | Path) -> tuple[int, str, str]:
    res = CliRunner().invoke(app, [str(a) for a in args])
    return res.exit_code, res.stdout, res.stderr


def refused(*args: str | Path, says: tuple[str, ...]) -> str:
    """Run; assert exit 2 and one plain error line that holds every phrase of ``says``."""
    code, _, err = run(*args)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert "Traceback" not in err
    assert lines and lines[-1].startswith("error: "), err
    for phrase in says:
        assert phrase in lines[-1], lines[-1]
    return lines[-1]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def demos_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("demos") / "subject-04.h5"
    demos = [d for k, s in enumerate(SUBTASKS)
             for d in synthetic_set(np.random.default_rng(20 + k), n_demos=2, duration_s=1.0,
                                    subtask=s, subject="04")[0]]
    write_demonstrations(path, demos)
    return path


@pytest.fixture()
def csv_file(tmp_path: Path) -> Path:
    path = tmp_path / "rec.csv"
    path.write_text(CSV)
    return path


def import_args(src: Path, out: Path, *extra: str) -> list[str | Path]:
    return ["demos", "import", "csv", src, "--subject", "04", "--subtask", "insert",
            "--out", out, *extra]


# ------------------------------------------------------------------------ CSV and bags
def test_csv_in_utf16_or_with_a_byte_order_mark_reads_like_utf8(tmp_path: Path, csv_file: Path) -> None:
    plain = tmp_path / "plain.h5"
    assert run(*import_args(csv_file, plain))[0] == 0
    for name, encoding in (("u16.csv", "utf-16"), ("bom.csv", "utf-8-sig")):
        src = tmp_path / name
        src.write_text(CSV, encoding=encoding)
        out = tmp_path / f"{name}.h5"
        code, _, err = run(*import_args(src, out))
        assert code == 0, err
        assert np.array_equal(read_demonstrations(out)[0].pos, read_demonstrations(plain)[0].pos)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"t,x\n\xff\xfe\xfa\x00garbage" * 3)
    refused(*import_args(binary, tmp_path / "b.h5"), says=("bin.csv", "not a text file"))


def test_a_csv_path_that_is_a_directory(tmp_path: Path) -> None:
    (tmp_path / "d.csv").mkdir()
    refused(*import_args(tmp_path / "d.csv", tmp_path / "x.h5"), says=("d.csv", "is a directory"))


@pytest.mark.parametrize("rate", ["0", "nan", "inf", "-5", "1e6"])
def test_a_resampling_rate_outside_10_hz_to_10_khz(tmp_path: Path, csv_file: Path, rate: str) -> None:
    refused(*import_args(csv_file, tmp_path / "x.h5", "--rate-hz", rate),
            says=("--rate-hz", "between 10 Hz and 10000 Hz"))


def test_a_subject_id_that_is_not_ascii_digits(tmp_path: Path, csv_file: Path) -> None:
    args = import_args(csv_file, tmp_path / "x.h5")
    args[args.index("04")] = "²"
    refused(*args, says=("--subject", "'²'"))


@pytest.mark.parametrize(("rows", "hint"), [
    ("".join(f"{i}.0,0.5,0,0.2,0,1,0,0\n" for i in range(50)), "look like milliseconds"),
    ("".join(f"{i * 0.001:.3f},500,0,200,0,1,0,0\n" for i in range(50)), "look like millimetres"),
    ("".join(f"{i * 0.001:.3f},1e300,0,0.2,0,1,0,0\n" for i in range(50)), "beyond any arm"),
])
def test_units_that_cannot_be_seconds_and_metres(tmp_path: Path, rows: str, hint: str) -> None:
    src = tmp_path / "odd.csv"
    src.write_text("t,x,y,z,qw,qx,qy,qz\n" + rows)
    refused(*import_args(src, tmp_path / "x.h5"), says=("odd.csv", hint))
    assert not (tmp_path / "x.h5").exists()


def test_a_recording_at_another_rate_is_not_appended(tmp_path: Path, csv_file: Path) -> None:
    out = tmp_path / "subject-04.h5"
    assert run(*import_args(csv_file, out))[0] == 0
    before = digest(out)
    slow = tmp_path / "slow.csv"
    slow.write_text("t,x,y,z,qw,qx,qy,qz\n"
                    + "".join(f"{i * 0.01:.2f},0.5,0,0.2,0,1,0,0\n" for i in range(50)))
    refused(*import_args(slow, out, "--rate-hz", "100"), says=("1000 Hz", "100 Hz", "--rate-hz"))
    assert digest(out) == before


def test_a_bag_of_random_bytes_and_an_empty_bag_folder(tmp_path: Path) -> None:
    bag = tmp_path / "rand.bag"
    bag.write_bytes(np.random.default_rng(0).bytes(4000))
    args = ["demos", "import", "rosbag", bag, "--subject", "04", "--subtask", "insert",
            "--out", tmp_path / "x.h5"]
    refused(*args, says=("rand.bag", "not a readable ROS 1 or ROS 2 bag"))
    (tmp_path / "empty").mkdir()
    args[3] = tmp_path / "empty"
    refused(*args, says=("empty", "no metadata.yaml"))


def test_an_output_that_is_a_directory_or_unwritable(tmp_path: Path, csv_file: Path) -> None:
    refused(*import_args(csv_file, tmp_path), says=("--out", "is a directory"))
    refused(*import_args(csv_file, UNWRITABLE / "x.h5"), says=("--out", "cannot write"))
    refused(*import_args(csv_file, tmp_path / "x.txt"), says=("--out", ".h5"))


# ------------------------------------------------------------------------ learn
def test_learn_never_writes_over_its_demonstrations(tmp_path: Path, demos_file: Path) -> None:
    own = tmp_path / "subject-04.h5"
    shutil.copy(demos_file, own)
    before = digest(own)
    refused("learn", own, "--out", own, says=("--out", "is the input file"))
    refused("learn", own, "--out", tmp_path / "." / "subject-04.h5", says=("is the input file",))
    assert digest(own) == before


@pytest.mark.parametrize(("plot", "says"), [
    ("fig.xyz", ("--plot", ".png, .svg, .pdf")),
    (str(UNWRITABLE / "fig.png"), ("--plot", "cannot write")),
])
def test_a_bad_plot_path_costs_no_skill_file(tmp_path: Path, demos_file: Path, plot: str,
                                             says: tuple[str, ...]) -> None:
    from assemblylearn.learning.learner import learn_skill
    from assemblylearn.skill.nominal import save_nominal_skill

    out = tmp_path / "skill-04.h5"
    save_nominal_skill(learn_skill(demos_file).skill, out)  # an earlier skill
    before = digest(out)
    refused("learn", demos_file, "--out", out, "--plot", plot, says=says)
    assert digest(out) == before


@pytest.mark.parametrize("name", ["a[/]b.h5", "[bold]x.h5"])
def test_paths_are_printed_as_given_not_read_as_markup(tmp_path: Path, name: str) -> None:
    refused("learn", tmp_path / name, "--out", tmp_path / "s.h5", says=(name, "no such"))


def test_demos_show_plot_needs_a_figure_suffix(demos_file: Path, tmp_path: Path) -> None:
    refused("demos", "show", demos_file, "--plot", tmp_path / "scratch",
            says=("--plot", "scratch", ".png"))
    assert not (tmp_path / "scratch.png").exists()


# ------------------------------------------------------------------------ HDF5 fields
@pytest.mark.parametrize(("edit", "says"), [
    (lambda f: f["demo_00000"].attrs.__setitem__("layout_json", "{not json"),
     ("demo_00000", "'layout_json' is not valid JSON")),
    (lambda f: f.attrs.__setitem__("schema_version", "1"), ("schema_version '1'",)),
    (lambda f: f.attrs.__delitem__("subject"), ("root attribute 'subject' missing",)),
    (lambda f: f["demo_00000"].attrs.__setitem__("rate_hz", "fast"),
     ("demo_00000", "'rate_hz' must be a number")),
])
def test_malformed_fields_of_a_demonstrations_file(tmp_path: Path, demos_file: Path, edit,  # type: ignore[no-untyped-def]
                                                   says: tuple[str, ...]) -> None:
    bad = tmp_path / "bad.h5"
    shutil.copy(demos_file, bad)
    with h5py.File(bad, "a") as f:
        edit(f)
    refused("learn", bad, "--out", tmp_path / "s.h5", says=("bad.h5", *says))


def test_positions_stored_as_text(tmp_path: Path, demos_file: Path) -> None:
    bad = tmp_path / "bad.h5"
    shutil.copy(demos_file, bad)
    with h5py.File(bad, "a") as f:
        g = f["demo_00000"]
        n = g["pos"].shape[0]
        del g["pos"]
        g.create_dataset("pos", data=["a"] * n)
    refused("learn", bad, "--out", tmp_path / "s.h5", says=("bad.h5:/demo_00000", "'pos'", "numbers"))


# ------------------------------------------------------------------------ TOML and run.json
@pytest.mark.parametrize(("content", "says"), [
    ("[scene.gear]\nmass_kg = inf\n", ("scene.gear.mass_kg", "finite")),
    ("[scene.gear]\nmass_kg = nan\n", ("scene.gear.mass_kg", "finite")),
    (None, ("not a TOML file",)),
    ("name = 'x'\n", ("not a TOML file",)),  # written as UTF-16
])
def test_scenario_files_that_are_not_valid(tmp_path: Path, content: str | None,
                                           says: tuple[str, ...]) -> None:
    path = tmp_path / "sc.toml"
    if content is None:
        path.write_bytes(np.random.default_rng(1).bytes(300))
    elif "name" in content:
        path.write_text(content, encoding="utf-16")
    else:
        path.write_text(content)
    refused("sim", "trial", "--scenario", path, says=("sc.toml", *says))
    (tmp_path / "dir.toml").mkdir()
    refused("sim", "trial", "--scenario", tmp_path / "dir.toml", says=("dir.toml", "is a directory"))


@pytest.mark.parametrize("seed", ['"zero"', "-1", "1.5", "true"])
def test_a_run_json_with_a_seed_that_is_not_a_seed(tmp_path: Path, seed: str) -> None:
    (tmp_path / "run.json").write_text(f'{{"scenario": "paper", "seed": {seed}}}')
    for cmd in (["optimize", tmp_path, "--subject", "00"], ["execute", tmp_path, "--subject", "00"]):
        refused(*cmd, says=("run.json", "'seed'", "non-negative integer"))


# ------------------------------------------------------------------------ sim trial
@pytest.mark.parametrize(("args", "says"), [
    (["--taught-offset-mm", "nan", "0"], ("--taught-offset-mm", "finite")),
    (["--taught-offset-deg", "inf"], ("--taught-offset-deg", "finite")),
    (["--layout-seed", "-1"], ("--layout-seed", ">= 0")),
    (["--video", str(UNWRITABLE / "x.mp4")], ("--video", "cannot write")),
    (["--video", "trial.avi"], ("--video", ".mp4")),
])
def test_sim_trial_refuses_before_simulating(args: list[str], says: tuple[str, ...]) -> None:
    refused("sim", "trial", *args, says=says)


# ------------------------------------------------------------------------ run directories
def test_run_directories_that_cannot_be_one(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("mine")
    refused("reproduce", "--quick", "--out", afile, says=("--out", "is a file"))
    refused("reproduce", "--quick", "--out", UNWRITABLE / "run", says=("--out", "cannot write"))
    refused("demos", "synth", "--subjects", "1", "--out", afile / "demos", says=("is a file",))
    assert afile.read_text() == "mine"
    refused("demos", "synth", "--subjects", "1", says=("--out is required",))


def _simulated(demos_file: Path, per_subtask: int) -> list:  # type: ignore[type-arg]
    demos = read_demonstrations(demos_file)
    picked = [d for s in SUBTASKS for d in demos if d.subtask == s][: per_subtask * len(SUBTASKS)]
    return [dataclasses.replace(d, subject="00", provenance="simulated-teacher") for d in picked]


def test_demos_synth_never_drops_or_rewrites_what_it_did_not_make(tmp_path: Path, demos_file: Path,
                                                                  csv_file: Path) -> None:
    out = tmp_path / "run" / "demos"
    out.mkdir(parents=True)
    imported = out / "subject-00.h5"
    assert run("demos", "import", "csv", csv_file, "--subject", "00", "--subtask", "insert",
               "--out", imported)[0] == 0
    before = digest(imported)
    refused("demos", "synth", "--subjects", "1", "--per-subtask", "2", "--out", out,
            says=("subject-00.h5", "did not make", "csv:rec.csv"))
    assert digest(imported) == before
    # a file of its own with another number per subtask is kept too
    write_demonstrations(imported, _simulated(demos_file, 2))
    before = digest(imported)
    refused("demos", "synth", "--subjects", "1", "--per-subtask", "3", "--out", out,
            says=("subject-00.h5", "not 3 per subtask"))
    assert digest(imported) == before


# ------------------------------------------------------------------------ outputs and help
def test_outputs_get_the_mode_of_the_users_umask(tmp_path: Path, csv_file: Path) -> None:
    old = os.umask(0o022)
    try:
        out = tmp_path / "x.h5"
        assert run(*import_args(csv_file, out))[0] == 0
    finally:
        os.umask(old)
    # the mode is computed when the storage module is imported: under the usual 022
    mode = stat.S_IMODE(out.stat().st_mode)
    assert mode & 0o044, oct(mode)  # readable by others, not 0600


def test_help_texts_keep_their_brackets() -> None:
    code, out, _ = run("sim", "trial", "--help")
    assert code == 0 and "[mm]" in out and "[deg]" in out
    code, out, _ = run("optimize", "--help")
    assert code == 0 and "[optimization]" in out


def test_json_errors_stay_off_stdout(tmp_path: Path) -> None:
    code, out, _ = run("sim", "trial", "--layout-seed", "-3", "--json")
    assert code == 2 and out == ""
    json.dumps({})  # the module imports json for the JSON cases above


def test_execute_backend_options(tmp_path: Path) -> None:
    refused("execute", tmp_path, "--subject", "00", "--backend", "franka",
            says=("--backend franka needs --robot-ip",))
    code, _, err = run("execute", tmp_path, "--subject", "00", "--backend", "ros")
    assert code == 2 and "'ros' is not one of 'sim', 'franka'" in " ".join(err.split())


def test_help_lists_every_choice() -> None:
    """Choices are enums: --help names them, and they are the library's own."""
    from assemblylearn.cli.common import KeepRecords, OptimizerName
    from assemblylearn.optimization.config import OPTIMIZERS
    from assemblylearn.optimization.journal import KEEP_RECORDS

    assert tuple(OptimizerName) == OPTIMIZERS and set(KeepRecords) == set(KEEP_RECORDS)
    _, out, _ = run("reproduce", "--help")
    flat = " ".join(out.split())
    for choices in ("<local|ray>", "<bo|random|cma|tpe>", "<returned|all|none>"):
        assert choices in flat, out
    _, out, _ = run("execute", "--help")
    assert "<sim|franka>" in " ".join(out.split()) and "<nominal|optimized>" in out


def test_demos_record_refuses_its_output_before_anyone_teaches(demos_file: Path) -> None:
    # the subject file holds subject 04: refused before connecting to any robot
    refused("demos", "record", "--robot-ip", "127.0.0.9", "--subject", "05", "--subtask",
            "insert", "--seconds", "1", "--countdown", "0", "--out", demos_file,
            says=("--out", "subject 04's demonstrations, not 05's"))
