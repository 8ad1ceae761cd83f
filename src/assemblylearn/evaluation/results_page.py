"""The results page: ``docs/results/README.md`` written from the campaign summaries beside it.

Every ``*-summary.json`` in the folder (the JSON form of ``CampaignSummary``) becomes one
row of its scenario's table: subjects × repetitions, budgets, the HMM, HMM+search and
HMM+BO rates with the summary's Wilson 95 % intervals, the paper's rates beside, the worst
subject, the subjects the optimization made worse, the search time after BO, the wall
time, what made the summary (its ``provenance``) and the figures that share its file
prefix. The page holds nothing but what the summaries hold (no dates, no paths outside
the folder), so anyone regenerates it byte for byte from the data:

    python benchmarks/results.py           # writes docs/results/README.md
    python benchmarks/results.py --check   # exits 1 if the page is not what it would write
    python benchmarks/results.py --add RUN/report --as relocated-140-seed1 [--replace]

``--add`` brings a campaign's report into the folder first (``publish``): its summary as
``NAME-summary.json`` and its figures as ``NAME-FIGURE.png``, the places on the machine that
made it left out (an absolute path in its command line becomes its last component, the
report's path the one relative to the run).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from assemblylearn.errors import RecordError
from assemblylearn.evaluation.results import CampaignSummary

PAGE = "README.md"
SUFFIX = "-summary.json"
# the versions shown per row: physics, numerics and the optimizer's models
SHOWN_VERSIONS = ("mujoco", "numpy", "torch", "botorch")
COMMAND = "python benchmarks/results.py"


@dataclass(frozen=True)
class Entry:
    """One summary file: its name, prefix (the name without ``-summary.json``), contents,
    raw provenance (None where not recorded) and the figures that share its prefix."""

    name: str
    prefix: str
    summary: CampaignSummary
    provenance: Mapping[str, Any] | None
    figures: tuple[str, ...]


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _paper_pct(x: float) -> str:
    text = f"{100 * x:.1f}"
    return (text[:-2] if text.endswith(".0") else text) + " %"


def _rate(rate: float | None, ci: Sequence[float] | None) -> str:
    if rate is None:
        return "—"
    if not ci or len(ci) != 2:
        return _pct(rate)
    return f"{_pct(rate)} [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def _lend_wave(s: CampaignSummary) -> int:
    """The summary's lending wave; in a summary written before it was kept, the one its
    command line gave (``--lend-wave N``), else 0."""
    if s.lend_wave:
        return s.lend_wave
    command = [str(c) for c in (s.provenance or {}).get("command", [])]
    for flag, value in itertools.pairwise(command):
        if flag == "--lend-wave" and value.isdigit():
            return int(value)
    for arg in command:
        if arg.startswith("--lend-wave=") and arg.split("=", 1)[1].isdigit():
            return int(arg.split("=", 1)[1])
    return 0


def _budgets(s: CampaignSummary) -> str:
    text = "+".join(str(b) for b in s.budgets) or "—"
    trials = s.trials_per_subject
    if trials:
        lo, hi = min(trials), max(trials)
        text = f"{text} ({lo})" if lo == hi else f"{text} ({lo}–{hi})"
    wave = _lend_wave(s)
    return f"{text}, lent in waves of {wave}" if wave else text


def _worst(s: CampaignSummary) -> str:
    if not s.per_subject:
        return "—"
    w = s.worst_subject
    return f"{w.subject} ({w.hmm_bo_successes}/{s.reps})"


def _made_worse(s: CampaignSummary) -> str:
    """Subjects whose HMM+BO successes fall below the skill the optimization started from
    (HMM, or with a search the better of HMM and HMM+search), with both counts."""
    worse = set(s.worse_than_nominal)
    lines = [p for p in s.per_subject if p.subject in worse]
    if not lines:
        return "none"
    return ", ".join(f"{p.subject} ({p.before_optimization}/{s.reps} → "
                     f"{p.hmm_bo_successes}/{s.reps})" for p in lines)


def _search_time(s: CampaignSummary) -> str:
    t = s.search_time_s.get("hmm_bo")
    if not t or "median" not in t:
        return "—"
    text = f"median {float(t['median']):.1f} s"
    if "p90" in t:
        text += f", p90 {float(t['p90']):.1f} s"
    return text


def _wall(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 60 else f"{seconds / 60:.1f} min"


def provenance_cell(prov: Mapping[str, Any] | None) -> str:
    """Short commit (``+dirty`` if the tree differed from it), the versions that move a
    figure, the scenario digest's first 12 hex digits and the machine's CPU where it was
    recorded; "not recorded" without one."""
    if not prov:
        return "not recorded"
    commit = prov.get("commit")
    parts = [f"`{str(commit)[:7]}{'+dirty' if prov.get('dirty') else ''}`" if commit
             else "commit unknown" + (" (dirty)" if prov.get("dirty") else "")]
    versions = prov.get("versions")
    if isinstance(versions, Mapping):
        parts += [f"{k} {versions[k]}" for k in SHOWN_VERSIONS if k in versions]
    dig = prov.get("scenario_digest")
    if isinstance(dig, str) and dig:
        parts.append(f"scenario `{dig.removeprefix('sha256:')[:12]}`")
    machine = prov.get("machine")
    if isinstance(machine, Mapping) and machine.get("cpu"):
        parts.append(f"on {machine['cpu']}")
    return ", ".join(parts)


def _figures_cell(e: Entry) -> str:
    if not e.figures:
        return "—"
    return ", ".join(f"[{Path(f).stem[len(e.prefix) + 1:]}]({f})" for f in e.figures)


def load(folder: Path) -> list[Entry]:
    """Every ``*-summary.json`` in ``folder``, sorted by name, each with the ``*.png``
    beside it whose names start with its prefix (a figure goes to the longest such
    prefix, so ``a-seed1-x-`` figures do not also count as ``a-seed1-``'s)."""
    files = sorted(p for p in folder.glob(f"*{SUFFIX}") if p.is_file())
    prefixes = [p.name[: -len(SUFFIX)] for p in files]
    owned: dict[str, list[str]] = {pre: [] for pre in prefixes}
    for png in sorted(p.name for p in folder.glob("*.png") if p.is_file()):
        owners = [pre for pre in prefixes if png.startswith(pre + "-")]
        if owners:
            owned[max(owners, key=len)].append(png)
    out = []
    for path, pre in zip(files, prefixes, strict=True):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise RecordError(f"{path.name}: not a readable JSON summary ({exc})") from None
        summary = CampaignSummary.from_json(data, source=path.name)
        prov = data.get("provenance")
        out.append(Entry(name=path.name, prefix=pre, summary=summary,
                         provenance=prov if isinstance(prov, Mapping) else None,
                         figures=tuple(owned[pre])))
    return out


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _table(entries: Sequence[Entry]) -> list[str]:
    with_search = any(e.summary.hmm_search_success_rate is not None for e in entries)
    with_time = any("hmm_bo" in e.summary.search_time_s for e in entries)
    head = ["summary", "seed", "subjects × reps", "budgets (trials per subject)",
            "HMM [95 % CI]", *(["HMM+search [95 % CI]"] if with_search else []),
            "HMM+BO [95 % CI]", "paper HMM / HMM+BO", "worst subject (HMM+BO)", "made worse",
            *(["search time after BO"] if with_time else []), "wall time", "provenance",
            "figures"]
    lines = [_row(head), _row(["---"] * len(head))]
    for e in sorted(entries, key=lambda e: (e.summary.seed, e.name)):
        s = e.summary
        cells = [f"[{e.prefix}]({e.name})", str(s.seed), f"{s.subjects} × {s.reps}",
                 _budgets(s), _rate(s.hmm_success_rate, s.hmm_success_ci)]
        if with_search:
            cells.append(_rate(s.hmm_search_success_rate, s.hmm_search_success_ci))
        cells += [_rate(s.hmm_bo_success_rate, s.hmm_bo_success_ci),
                  f"{_paper_pct(s.paper_hmm_success_rate)} / "
                  f"{_paper_pct(s.paper_hmm_bo_success_rate)}",
                  _worst(s), _made_worse(s)]
        if with_time:
            cells.append(_search_time(s))
        cells += [_wall(s.wall_time_s), provenance_cell(e.provenance), _figures_cell(e)]
        lines.append(_row(cells))
    return lines


def render(folder: Path) -> str:
    """The page for the summaries in ``folder``: one section per scenario (sorted by
    name), one row per summary (sorted by seed, then file name)."""
    entries = load(Path(folder))
    lines = [
        "# Results", "",
        "Written by `" + COMMAND + "` from the campaign summaries (`*-summary.json`) in "
        "this folder; do not edit it by hand. `" + COMMAND + " --check` fails when it is "
        "not what the summaries give.", "",
        "Rates are successes over all subjects × repetitions, with the summary's Wilson 95 % "
        "interval in brackets; the paper's (a real Panda) beside. Budgets: trials per "
        "optimization stage, their actual totals per subject in parentheses. Worst subject: "
        "the one whose optimized skill (HMM+BO; with a search by touch, it searches too) "
        "succeeded least often, with its successes of its repetitions. Made worse: subjects "
        "whose HMM+BO successes fall below those of the skill the optimization started from "
        "(HMM, or with a search the better of HMM and HMM+search), which the method must "
        "never produce. Search time after BO: per execution of the optimized skill, median "
        "and 90th percentile. Provenance: the commit the campaign ran (`+dirty`: with "
        "uncommitted changes), the versions of MuJoCo, NumPy, PyTorch and BoTorch, the "
        "first 12 hex digits of the resolved scenario's SHA-256 and, where recorded, the "
        "machine's CPU: one commit under one lock regenerates a summary exactly on one "
        "machine, and another CPU may end single trials otherwise.", "",
    ]
    if not entries:
        return "\n".join([*lines, "No summaries.", ""])
    by_scenario: dict[str, list[Entry]] = {}
    for e in entries:
        by_scenario.setdefault(e.summary.scenario, []).append(e)
    for name in sorted(by_scenario):
        group = by_scenario[name]
        lines += [f"## Scenario `{name}`", ""]
        seen: list[tuple[str, str]] = []
        for e in sorted(group, key=lambda e: (e.summary.seed, e.name)):
            pair = (e.summary.uncertainty, e.summary.paper_uncertainty)
            if pair not in seen:
                seen.append(pair)
        for here, paper in seen:
            lines += [f"Uncertainty: {here or 'not recorded'}. The paper's: "
                      f"{paper or 'not recorded'}.", ""]
        lines += [*_table(group), ""]
    return "\n".join(lines)


def _shown(path: Path) -> str:
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return str(path)
    return rel if not rel.startswith("..") else str(path)


FIGURES = ("success_rates.png", "costs_per_trial.png", "search_paths.png",
           "success_vs_trials.png")


def _local(arg: Any) -> Any:
    """A command-line argument with the machine's places left out: an absolute path (or
    an option's ``=`` value that is one) becomes its last component."""
    if not isinstance(arg, str):
        return arg
    key, eq, value = arg.partition("=") if arg.startswith("--") else ("", "", arg)
    return f"{key}{eq}{Path(value).name}" if os.path.isabs(value) else arg


def _without_places(made_by: Any) -> Any:
    if not isinstance(made_by, dict):
        return made_by
    out = dict(made_by)
    if isinstance(out.get("command"), list):
        out["command"] = [_local(a) for a in out["command"]]
    if isinstance(out.get("mixed"), list):
        out["mixed"] = [_without_places(m) for m in out["mixed"]]
    return out


def publish(report: Path, folder: Path, name: str, *, replace: bool = False) -> list[Path]:
    """Copy the campaign report in ``report`` (its ``summary.json`` and figures) into
    ``folder`` under the prefix ``name``; RecordError if the summary does not read or, unless
    ``replace``, if ``NAME-summary.json`` exists. Returns the files written."""
    source = report / "summary.json"
    if not source.is_file():
        raise RecordError(f"{report}: no summary.json (a campaign's report folder holds one)")
    try:
        data = json.loads(source.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise RecordError(f"{source}: not a campaign summary ({exc})") from None
    CampaignSummary.from_json(data, source=str(source))
    target = folder / f"{name}{SUFFIX}"
    if target.exists() and not replace:
        raise RecordError(f"{target}: exists; --replace to put the new result in its place")
    data["provenance"] = _without_places(data.get("provenance"))
    if os.path.isabs(str(data.get("report", ""))):
        data["report"] = "report/README.md"
    written = [target]
    target.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    for fig in FIGURES:
        if (report / fig).is_file():
            written.append(folder / f"{name}-{fig}")
            written[-1].write_bytes((report / fig).read_bytes())
    return written


def main(argv: Sequence[str] | None = None, *, default_folder: Path | None = None) -> int:
    ap = argparse.ArgumentParser(prog="results.py",
                                 description="Write the results page from the campaign "
                                             "summaries beside it.")
    ap.add_argument("--folder", type=Path, default=default_folder or Path("docs/results"),
                    help="the folder of *-summary.json files (default: docs/results)")
    ap.add_argument("--check", action="store_true",
                    help=f"exit 1 if {PAGE} is not what this would write; write nothing")
    ap.add_argument("--add", type=Path, default=None, metavar="REPORT",
                    help="first bring in a campaign's report folder (RUN/report)")
    ap.add_argument("--as", dest="name", default=None, help="the prefix it gets, with --add")
    ap.add_argument("--replace", action="store_true", help="with --add: replace NAME's files")
    args = ap.parse_args(list(sys.argv[1:] if argv is None else argv))
    folder: Path = args.folder
    if not folder.is_dir():
        print(f"{_shown(folder)}: no such folder", file=sys.stderr)
        return 2
    if (args.add is None) != (args.name is None) or (args.add is not None and args.check):
        print("--add REPORT and --as NAME go together, and not with --check", file=sys.stderr)
        return 2
    if args.add is not None:
        try:
            publish(args.add, folder, args.name, replace=args.replace)
        except RecordError as exc:
            print(str(exc), file=sys.stderr)
            return 2
    try:
        text = render(folder)
    except RecordError as exc:
        print(f"{_shown(folder)}: {exc}", file=sys.stderr)
        return 2
    page = folder / PAGE
    if args.check:
        current = page.read_text(encoding="utf-8") if page.is_file() else None
        if current != text:
            state = "missing" if current is None else "out of date"
            print(f"{_shown(page)} is {state}: run {COMMAND} to regenerate it",
                  file=sys.stderr)
            return 1
        return 0
    page.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
