"""``assemblylearn learn`` and ``assemblylearn bench learn``.

``learn F.h5 --out RUN/skill-ID.h5 [--plot F.png] [--selection hmm|hmm+consistency]
[--config LEARN.toml] [--json]`` learns one subject's nominal skill from its
demonstrations file and writes it; with ``--json`` it prints one JSON object: per subtask
and DoF the selected demonstration (0-based, in file order) and every demonstration's
log-likelihood, how smoothing went, and where the skill was written.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from assemblylearn.cli.common import (
    FIGURE_SUFFIXES,
    JsonOpt,
    check_output,
    err_console,
    guarded,
    out_console,
)
from assemblylearn.errors import AssemblyLearnError


def _write_json(result: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(result, sort_keys=True) + "\n")


def learn(
    demos: Annotated[Path, typer.Argument(help="A subject's demonstrations file (HDF5).")],
    out: Annotated[Path, typer.Option(help="Where to write the nominal skill, e.g. RUN/skill-ID.h5.")],
    plot: Annotated[Path | None, typer.Option(help="Also draw the paper's Fig. 3 to this PNG.")] = None,
    selection: Annotated[str | None, typer.Option(
        help="Selection rule: hmm (the paper's) or hmm+consistency; default: the config's.")] = None,
    config: Annotated[Path | None, typer.Option(
        help="Learning settings (TOML, keys at the top or under [learning]).")] = None,
    force: Annotated[bool, typer.Option(
        help="Replace an --out skill that holds optimized parameters.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Learn a subject's nominal skill: per DoF the most consistent demonstration, smoothed."""
    from assemblylearn.learning.config import SELECTIONS, LearningConfig, load_learning_config
    from assemblylearn.learning.learner import learn_skill
    from assemblylearn.skill.nominal import save_nominal_skill
    from assemblylearn.skill.optimized import has_optimized_parameters

    # the outputs are checked before anything is written: a bad --plot must not cost
    # the skill file, and no output may be the demonstrations themselves
    check_output(out, "--out", inputs=[demos] + ([config] if config else []),
                 suffixes=(".h5", ".hdf5"), kind="assemblylearn.NominalSkill")
    if out.exists() and not force and has_optimized_parameters(out):
        raise AssemblyLearnError(f"--out {out}: holds optimized parameters, which a new nominal "
                                 "skill would drop; choose another name, or --force to replace "
                                 "the skill and its optimization")
    if plot is not None:
        check_output(plot, "--plot", inputs=[demos, out], suffixes=FIGURE_SUFFIXES)
    cfg = LearningConfig() if config is None else load_learning_config(config)
    if selection is not None:
        if selection not in SELECTIONS:
            raise AssemblyLearnError(f"--selection must be one of {list(SELECTIONS)}, "
                                     f"got {selection!r}")
        cfg = dataclasses.replace(cfg, selection=selection)
    with err_console.status(f"learning from {escape(str(demos))}"):
        learning = learn_skill(demos, cfg)
    save_nominal_skill(learning.skill, out)
    result = learning.report()
    result["out"] = str(out)
    if plot is not None:
        from assemblylearn.learning.plot import plot_learning

        with err_console.status(f"drawing {escape(str(plot))}"):
            result["plot"] = str(plot_learning(learning, plot))
    for sub, dofs in result["smoothing"].items():
        for dof, s in dofs.items():
            if not s["acceleration_reduced"]:
                err_console.print(f"warning: {sub} {dof}: smoothing did not lower the peak acceleration "
                           f"({s['peak_acc_smooth']:.3g} vs {s['peak_acc_raw']:.3g})")
    if as_json:
        _write_json(result)
        return
    table = Table(title=escape(f"learn: subject {result['subject']} ({result['selection']}) → {out}"))
    table.add_column("subtask")
    table.add_column("DoF")
    table.add_column("selected", justify="right")
    table.add_column("log-likelihood per demonstration [nats]")
    for sub, sel in result["selected"].items():
        for dof, idx in sel.items():
            lls = result["log_likelihood"][sub][dof]
            table.add_row(sub, dof, str(idx), "  ".join(f"{v:.1f}" for v in lls))
    out_console.print(table)
    err_console.print(f"learned in {result['seconds']:.2f} s")


def bench_learn(
    repeats: Annotated[int, typer.Option(min=1, help="Timed runs; the median is reported.")] = 5,
    as_json: JsonOpt = False,
) -> None:
    """Learning speed: 5 demonstrations × 6 DoF × 10 s at 1 kHz (target < 0.5 s, one core)."""
    from assemblylearn.bench.learn import run_learn_benchmark

    with err_console.status("benchmarking learning"):
        res = run_learn_benchmark(repeats=repeats)
    if as_json:
        _write_json(res)
        return
    table = Table(title=f"bench learn (median of {repeats}, one core)")
    table.add_column("key")
    table.add_column("value", justify="right")
    for k, v in res.items():
        table.add_row(k, f"{v:.4g}" if isinstance(v, float) else str(v))
    out_console.print(table)


def register(app: typer.Typer, bench_app: typer.Typer) -> None:
    """Add ``learn`` to ``app`` and ``learn`` to ``bench_app``."""
    app.command("learn")(guarded(learn))
    bench_app.command("learn")(guarded(bench_learn))
