"""``assemblylearn learn`` and ``bench learn``: one JSON object on stdout, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from assemblylearn.cli.learn_cmd import register
from assemblylearn.demos.record import SUBTASKS
from assemblylearn.demos.storage import write_demonstrations
from assemblylearn.learning.synthetic import synthetic_set
from assemblylearn.seam.plan import DOF_NAMES
from assemblylearn.skill.nominal import load_nominal_skill


@pytest.fixture(scope="module")
def cli() -> typer.Typer:
    app = typer.Typer()
    bench = typer.Typer()
    app.add_typer(bench, name="bench")
    register(app, bench)
    return app


@pytest.fixture(scope="module")
def demos_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("demos") / "subject-04.h5"
    demos = [d for k, s in enumerate(SUBTASKS)
             for d in synthetic_set(np.random.default_rng(20 + k), flaw="offset", n_demos=4,
                                    duration_s=2.0, subtask=s, subject="04")[0]]
    write_demonstrations(path, demos)
    return path


def _run(cli: typer.Typer, *args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(cli, list(args))
    return res.exit_code, res.stdout, res.stderr


def test_learn_json_writes_a_loadable_skill(cli: typer.Typer, demos_file: Path,
                                            tmp_path: Path) -> None:
    out = tmp_path / "run" / "skill-04.h5"
    code, stdout, stderr = _run(cli, "learn", str(demos_file), "--out", str(out), "--json")
    assert code == 0, stderr
    result = json.loads(stdout)  # exactly one JSON object
    assert set(result["selected"]) == set(SUBTASKS)
    for sub in SUBTASKS:
        assert set(result["selected"][sub]) == set(DOF_NAMES)
        assert all(0 <= i < 4 for i in result["selected"][sub].values())
        assert all(len(v) == 4 for v in result["log_likelihood"][sub].values())
    assert result["selection"] == "hmm" and result["out"] == str(out)
    skill = load_nominal_skill(out)
    assert skill.subject == "04" and list(skill.subtasks) == list(SUBTASKS)
    assert skill["insert"].selected == result["selected"]["insert"]


def test_selection_config_and_plot(cli: typer.Typer, demos_file: Path, tmp_path: Path) -> None:
    cfg = tmp_path / "learn.toml"
    cfg.write_text("[learning]\nseed = 5\nspline_rule = 'cutoff'\n")
    png = tmp_path / "fig.png"
    code, stdout, stderr = _run(cli, "learn", str(demos_file), "--out", str(tmp_path / "s.h5"),
                                "--selection", "hmm+consistency", "--config", str(cfg),
                                "--plot", str(png), "--json")
    assert code == 0, stderr
    result = json.loads(stdout)
    assert result["selection"] == "hmm+consistency" and result["plot"] == str(png)
    assert result["smoothing"]["push"]["z"]["rule"] == "cutoff"
    assert png.stat().st_size > 20_000


def test_human_output_is_a_table(cli: typer.Typer, demos_file: Path, tmp_path: Path) -> None:
    code, stdout, _ = _run(cli, "learn", str(demos_file), "--out", str(tmp_path / "s.h5"))
    assert code == 0 and "log-likelihood" in stdout and "theta" in stdout


@pytest.mark.parametrize(("args", "match"), [
    (["--selection", "best"], "--selection must be one of"),
    (["--config", "MISSING.toml"], "no such config file"),
])
def test_bad_options_are_one_line_errors(cli: typer.Typer, demos_file: Path, tmp_path: Path,
                                         args: list[str], match: str) -> None:
    args = [a.replace("MISSING", str(tmp_path / "missing")) for a in args]
    code, stdout, stderr = _run(cli, "learn", str(demos_file), "--out", str(tmp_path / "s.h5"),
                                *args, "--json")
    assert code == 2 and stdout == ""
    assert stderr.startswith("error:") and match in stderr and len(stderr.splitlines()) == 1


def test_bad_inputs_are_one_line_errors(cli: typer.Typer, tmp_path: Path) -> None:
    bad_cfg = tmp_path / "bad.toml"
    bad_cfg.write_text("[learning]\nn_bins = 8\nbins = 3\n")
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    partial = tmp_path / "partial.h5"
    demos, _ = synthetic_set(np.random.default_rng(0), duration_s=2.0, subtask="insert",
                             n_demos=3)
    write_demonstrations(partial, demos)
    for args, match in (
        ([str(tmp_path / "none.h5")], "no such demonstrations file"),
        ([str(junk)], "not an HDF5 file"),
        ([str(partial)], "no demonstrations of subtask(s) ['approach', 'push']"),
        ([str(partial), "--config", str(bad_cfg)], "unknown key 'bins'"),
    ):
        code, stdout, stderr = _run(cli, "learn", *args, "--out", str(tmp_path / "s.h5"))
        assert code == 2 and stdout == "", stderr
        assert stderr.startswith("error:") and len(stderr.strip().splitlines()) == 1, stderr
        assert match in stderr, stderr
    assert not (tmp_path / "s.h5").exists()


def test_bench_learn_json(cli: typer.Typer) -> None:
    code, stdout, stderr = _run(cli, "bench", "learn", "--repeats", "1", "--json")
    assert code == 0, stderr
    res = json.loads(stdout)
    assert res["seconds"] > 0 and res["n_demos"] == 5 and res["duration_s"] == 10.0
