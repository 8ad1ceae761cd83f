"""The campaign's report: success rates with Wilson intervals beside the paper's, figures."""

from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter
from typing import Any

import numpy as np

from assemblylearn.evaluation.results import (
    PAPER_HMM_BO_SUCCESS,
    PAPER_HMM_SUCCESS,
    PAPER_ROBOT_MINUTES,
    PAPER_UNCERTAINTY,
    CampaignSummary,
    CurveSummary,
    ExecutionResult,
    SubjectLine,
    SubjectResult,
    add_failure_examples,
)
from assemblylearn.evaluation.rundir import RunDir
from assemblylearn.evaluation.videos import worst_subject_videos
from assemblylearn.figures import pyplot, save_figure
from assemblylearn.provenance import canonical_json, describe, provenance
from assemblylearn.scenario.loader import load_scenario
from assemblylearn.scenario.scene import GearboxConfig

Z95 = 1.959963984540054  # two-sided 95 % normal quantile


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (written here: three lines of algebra)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # the interval holds p itself; rounding can put an end a hair inside it at p = 0 or 1
    return (max(0.0, min(centre - half, p)), min(1.0, max(centre + half, p)))


def summarize(cfg: Any, results: list[SubjectResult], *, wall_time_s: float) -> CampaignSummary:
    n = sum(r.reps for r in results)
    hmm = sum(r.hmm_successes for r in results)
    bo = sum(r.hmm_bo_successes for r in results)
    fail_hmm: Counter[str] = Counter()
    fail_bo: Counter[str] = Counter()
    fail_search: Counter[str] = Counter()
    for r in results:
        fail_hmm.update(r.hmm_failure_reasons)
        fail_bo.update(r.hmm_bo_failure_reasons)
        fail_search.update(r.hmm_search_failure_reasons)
    searched = [r for r in results if r.hmm_search_successes is not None]
    hs = sum(r.hmm_search_successes or 0 for r in searched)
    n_s = sum(r.reps for r in searched)
    return CampaignSummary(
        scenario=cfg.scenario, subjects=len(results), reps=cfg.reps, repetitions=n,
        seed=cfg.seed, optimizer=cfg.optimizer, budgets=list(cfg.stage_budgets),
        uncertainty=load_scenario(cfg.scenario).uncertainty(),
        hmm_success_rate=hmm / n if n else 0.0, hmm_success_ci=list(wilson_interval(hmm, n)),
        hmm_bo_success_rate=bo / n if n else 0.0, hmm_bo_success_ci=list(wilson_interval(bo, n)),
        paper_hmm_success_rate=PAPER_HMM_SUCCESS, paper_hmm_bo_success_rate=PAPER_HMM_BO_SUCCESS,
        paper_uncertainty=PAPER_UNCERTAINTY,
        trials_per_subject=[r.trials for r in results],
        hmm_failure_reasons=dict(fail_hmm), hmm_bo_failure_reasons=dict(fail_bo),
        per_subject=[SubjectLine(subject=r.subject, hmm_successes=r.hmm_successes,
                                 hmm_bo_successes=r.hmm_bo_successes, trials=r.trials,
                                 skipped=r.skipped, hmm_search_successes=r.hmm_search_successes)
                     for r in results],
        hmm_search_success_rate=hs / n_s if searched else None,
        hmm_search_success_ci=list(wilson_interval(hs, n_s)) if searched else None,
        hmm_search_failure_reasons=dict(fail_search), search_time_s=search_times(results),
        sim_time_s=sum(r.sim_time_s for r in results), wall_time_s=wall_time_s,
        step_wall_s=_step_totals(results),
        recomputed_subjects=[r.subject for r in results if r.recomputed],
        success_vs_trials=success_vs_trials(results), cost_audit=cost_audit(results),
        abandoned_trials=sum(sum(r.abandoned_trials.values()) for r in results),
        failure_examples=_examples(results),
        robot_minutes_per_subject=[round(r.robot_time_s / 60, 2) for r in results],
        lend_wave=cfg.lend_wave)


def _examples(results: list[SubjectResult]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for r in results:
        add_failure_examples(out, r.failure_examples)
    return out


def robot_time_lines(summary: CampaignSummary) -> list[str]:
    """The robot time the optimizations took, per subject, beside the paper's."""
    minutes = [m for m in summary.robot_minutes_per_subject if m > 0]
    if not minutes:
        return []
    return [f"Robot time spent optimizing (trials and an arm's returns to their start): "
            f"median {float(np.median(minutes)):.1f} min per subject, {min(minutes):.1f}–"
            f"{max(minutes):.1f} min; the paper: about {PAPER_ROBOT_MINUTES} min per subject.", ""]


def failure_lines(counts: dict[str, int], examples: dict[str, list[str]], method: str) -> str:
    """``method``'s failures by key, most frequent first, each with the words of a few of
    its own beside it (``examples`` keyed ``METHOD/SUBTASK: KIND``)."""
    if not counts:
        return " none"
    rows = []
    for key, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])):
        said = "; ".join(f"“{t}”" for t in examples.get(f"{method}/{key}", []))
        rows.append(f"- {key}: {n}" + (f" (e.g. {said})" if said else ""))
    return "\n" + "\n".join(rows)


def search_times(results: list[SubjectResult]) -> dict[str, dict[str, float]]:
    """Per method that searched, the search time per execution: median, 90th percentile."""
    out: dict[str, dict[str, float]] = {}
    for method in ("hmm_search", "hmm_bo"):
        t = [v for r in results for v in r.search_time_s.get(method, [])]
        if t:
            out[method] = {"median": float(np.median(t)), "p90": float(np.percentile(t, 90)),
                           "executions": float(len(t))}
    return out


def cost_audit(results: list[SubjectResult]) -> dict[str, dict[str, int]]:
    """Per stage, how the cost's verdict (penalised or not) compares with the simulator's
    (the trial's status), over all subjects' trials. The optimization never reads the
    status; this is the report's check on what a sensorless cost can see: a
    ``false_success`` is a trial the robot took for a success while the gear was, say,
    beside the shaft."""
    out: dict[str, dict[str, int]] = {}
    for r in results:
        for stage, statuses in r.stage_statuses.items():
            c = out.setdefault(stage, {"success": 0, "false_success": 0, "false_failure": 0,
                                       "failure": 0})
            for status, pen in zip(statuses, r.stage_penalized[stage], strict=True):
                ok = status == "success"
                key = ("false_failure" if ok else "failure") if pen else \
                    ("success" if ok else "false_success")
                c[key] += 1
    return out


def _step_totals(results: list[SubjectResult]) -> dict[str, float]:
    """Wall time per step summed over subjects (processes in parallel: more than the wall)."""
    total: Counter[str] = Counter()
    for r in results:
        total.update(r.step_wall_s)
    return dict(total)


def success_vs_trials(results: list[SubjectResult]) -> dict[str, CurveSummary]:
    """Per optimizer, the success rate (and Wilson interval) over all subjects after each
    number of trials spent (``evaluation.curve``); empty without ``--optimizers``."""
    out: dict[str, CurveSummary] = {}
    names: list[str] = []
    for r in results:
        names += [n for n in r.curves if n not in names]
    for name in names:
        curves = [r.curves[name] for r in results if name in r.curves]
        trials = curves[0].trials
        if any(c.trials != trials for c in curves):
            raise ValueError(f"curves of {name!r} were measured at different trial counts")
        n = sum(c.reps for c in curves)
        ok = [sum(c.successes[i] for c in curves) for i in range(len(trials))]
        known = all(len(c.robot_minutes) == len(trials) for c in curves)
        minutes = [round(float(np.mean([c.robot_minutes[i] for c in curves])), 2)
                   for i in range(len(trials))] if known else []
        out[name] = CurveSummary(trials=trials, successes=ok, repetitions=n,
                                 success_rate=[k / n for k in ok],
                                 ci=[list(wilson_interval(k, n)) for k in ok],
                                 abandoned_trials=sum(c.abandoned_trials for c in curves),
                                 robot_minutes=minutes)
    return out


def _figures(rd: RunDir, summary: CampaignSummary, results: list[SubjectResult]) -> list[str]:
    plt = pyplot()

    out = rd.report()
    out.mkdir(parents=True, exist_ok=True)
    names = []
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    labels = ["HMM", "HMM+BO"]
    rates = [summary.hmm_success_rate, summary.hmm_bo_success_rate]
    cis = [summary.hmm_success_ci, summary.hmm_bo_success_ci]
    paper = [summary.paper_hmm_success_rate, summary.paper_hmm_bo_success_rate]
    if summary.hmm_search_success_rate is not None and summary.hmm_search_success_ci:
        labels = ["HMM", "HMM+search", "HMM+search+BO"]
        rates.insert(1, summary.hmm_search_success_rate)
        cis.insert(1, summary.hmm_search_success_ci)
        paper.insert(1, math.nan)
    err = np.array([[r - c[0] for r, c in zip(rates, cis, strict=True)],
                    [c[1] - r for r, c in zip(rates, cis, strict=True)]])
    x = np.arange(len(labels))
    ax.bar(x - 0.18, rates, 0.36, yerr=err, capsize=4, label="this simulation (Wilson 95 %)")
    ax.bar(x + 0.18, paper, 0.36, label="paper (real robot)", color="0.7")
    ax.set_xticks(x, labels)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.legend(fontsize=7)
    ax.set_title(f"{summary.scenario}: {summary.subjects} subjects × {summary.reps} reps")
    save_figure(fig, out / "success_rates.png", dpi=110)
    names.append("success_rates.png")
    stages = ("stage1", "stage2", "push")
    fig, axes = plt.subplots(1, 3, figsize=(15, 3.6))
    for ax, st in zip(axes, stages, strict=True):
        runs = [np.asarray(r.stage_values[st], dtype=float) for r in results
                if r.stage_values.get(st)]
        for i, v in enumerate(runs):  # every trial of every subject, faint
            ax.plot(np.arange(1, v.size + 1), v, ".", ms=2.5, alpha=0.35, color="0.35",
                    label="trials (all subjects)" if i == 0 else None)
        n = max((v.size for v in runs), default=0)
        if n:
            best = np.full((len(runs), n), np.nan)
            for i, v in enumerate(runs):
                best[i, : v.size] = np.maximum.accumulate(v)
            k = np.arange(1, n + 1)
            ax.fill_between(k, np.nanpercentile(best, 25, axis=0),
                            np.nanpercentile(best, 75, axis=0), alpha=0.25, color="tab:blue")
            ax.plot(k, np.nanmedian(best, axis=0), color="tab:blue", lw=1.6,
                    label="best so far: median, IQR")
        ax.set_title(st)
        ax.set_xlabel("trial")
        ax.set_ylabel("J")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    save_figure(fig, out / "costs_per_trial.png", dpi=100)
    names.append("costs_per_trial.png")
    if summary.success_vs_trials:
        timed = all(c.robot_minutes for c in summary.success_vs_trials.values())
        fig, axes = plt.subplots(1, 2 if timed else 1, figsize=(12.4 if timed else 6.4, 4.0),
                                 squeeze=False)
        ax = axes[0][0]
        for name, c in summary.success_vs_trials.items():
            lo = [ci[0] for ci in c.ci]
            hi = [ci[1] for ci in c.ci]
            ax.plot(c.trials, c.success_rate, "o-", ms=3.5, label=name)
            ax.fill_between(c.trials, lo, hi, alpha=0.15)
            if timed:
                axes[0][1].plot(c.robot_minutes, c.success_rate, "o-", ms=3.5, label=name)
                axes[0][1].fill_between(c.robot_minutes, lo, hi, alpha=0.15)
        if timed:
            side = axes[0][1]
            side.axhline(summary.paper_hmm_bo_success_rate, color="0.4", lw=0.8, ls="--",
                         label="paper HMM+BO (about 30 min)")
            side.set_xlabel("robot minutes spent (mean per subject; trials and returns)")
            side.set_ylim(0, 1.02)
            side.grid(alpha=0.3)
            side.legend(fontsize=7)
            side.set_title("success versus robot time")
        bounds = np.cumsum(summary.budgets)[:-1]
        for b in bounds:
            ax.axvline(b, color="0.6", lw=0.8, ls=":")
        ax.axhline(summary.paper_hmm_bo_success_rate, color="0.4", lw=0.8, ls="--",
                   label="paper HMM+BO")
        ax.set_xlabel("trials spent (stage 1 | stage 2 | push)")
        ax.set_ylabel("success rate of the skill held then")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title("success versus trials spent (Wilson 95 % bands)")
        save_figure(fig, out / "success_vs_trials.png", dpi=110)
        names.append("success_vs_trials.png")
    if search_paths_figure(rd, results, out / "search_paths.png"):
        names.append("search_paths.png")
    names += sorted(p.name for p in out.glob("fig3-subject-*.png"))
    return names


def search_paths_figure(rd: RunDir, results: list[SubjectResult], path: Any, *,
                        subjects: int = 4, reps: int = 2) -> bool:
    """The HMM+search executions' paths in x–y, relative to the shaft's true axis (the
    layout, which only the simulation knows), over the shaft's outline and the region
    where the gear can rest on its top: a few repetitions of the first subjects. False
    if no execution searched."""
    plt = pyplot()
    gear = GearboxConfig()
    half = gear.shaft.side_m / 2
    fig, ax = plt.subplots(figsize=(5.2, 5.2))
    drawn = 0
    for r in results[:subjects]:
        f = rd.execution(r.subject) / "nominal-search.json"
        if not f.exists():
            continue
        ex = ExecutionResult.from_json(json.loads(f.read_text()), source=str(f))
        for rep in ex.repetitions[:reps]:
            spirals = [np.asarray(p, dtype=float) for p in (rep.search or {}).get("paths_xy_m", [])
                       if len(p) >= 2]
            if not rep.search or not spirals:
                continue
            origin = np.array([rep.layout["x_m"], rep.layout["y_m"]])
            colour = f"C{drawn % 10}"
            for k, xy in enumerate(spirals):
                mm = 1000 * (xy - origin)
                ax.plot(mm[:, 0], mm[:, 1], lw=0.8, color=colour, label=None if k else (
                    f"subject {r.subject} rep {rep.rep}: {rep.search['time_s']:.0f} s, "
                    f"{rep.search.get('falls', 0)} fall(s), "
                    f"{'assembled' if rep.success else 'not assembled'}"))
                if k:  # the move to the new centre after a fall off the top
                    prev = 1000 * (spirals[k - 1][-1] - origin)
                    ax.plot([prev[0], mm[0, 0]], [prev[1], mm[0, 1]], ":", color=colour, lw=0.8)
            end = 1000 * (spirals[-1][-1] - origin)
            ax.plot(end[0], end[1], "k.", ms=4)
            drawn += 1
    if not drawn:
        plt.close(fig)
        return False
    c, s = np.array([-1, 1, 1, -1, -1]) * half, np.array([-1, -1, 1, 1, -1]) * half
    ax.fill(1000 * c, 1000 * s, color="0.3", alpha=0.6, label="shaft (20 mm square)")
    reach = gear.gear.tip_radius_m + half * math.sqrt(2)
    t = np.linspace(0, 2 * math.pi, 200)
    ax.plot(1000 * reach * np.cos(t), 1000 * reach * np.sin(t), "--", color="0.5", lw=0.8,
            label=f"gear rests on the top within {1000 * reach:.0f} mm")
    ax.set_aspect("equal")
    ax.set_xlabel("x − shaft axis [mm]")
    ax.set_ylabel("y − shaft axis [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="upper right")
    ax.set_title("search paths (HMM+search), true shaft at the origin")
    save_figure(fig, path, dpi=110)
    return True


def run_provenance(rd: RunDir, scenario_ref: str) -> dict[str, Any]:
    """What makes the report now (the scenario as resolved now: ``run_campaign`` has held
    it to the run's digest), and under ``mixed`` every other commit, set of versions or
    machine that run.json says made part of the run (a resumed run)."""
    now = provenance(load_scenario(scenario_ref))
    fields = ("commit", "dirty", "versions", "machine")
    # compared as canonical JSON: run.json stores its tables with sorted keys
    seen, mixed = {canonical_json([now.get(f) for f in fields])}, []
    for made in rd.read_info().get("made_by", []):
        k = canonical_json([made.get(f) for f in fields])
        if k not in seen:
            seen.add(k)
            mixed.append({f: made.get(f) for f in (*fields, "command")})
    if mixed:
        now["mixed"] = mixed
    return now


def write_report(rd: RunDir, cfg: Any, results: list[SubjectResult], *,
                 wall_time_s: float) -> CampaignSummary:
    """``report/summary.json``, ``report/README.md`` and its figures."""
    summary = summarize(cfg, results, wall_time_s=wall_time_s)
    figures = _figures(rd, summary, results)
    out = rd.report()
    summary = dataclasses.replace(summary, report="report/README.md",
                                  provenance=run_provenance(rd, cfg.scenario))
    if getattr(cfg, "videos", False):
        videos = worst_subject_videos(rd, load_scenario(cfg.scenario), seed=cfg.seed,
                                      subject=summary.worst_subject.subject,
                                      searched=summary.hmm_search_success_rate is not None)
        summary = dataclasses.replace(summary, videos=[
            {**dataclasses.asdict(v), "caption": v.caption()} for v in videos])
    (out / "summary.json").write_text(json.dumps(summary.to_json(), indent=2, sort_keys=True))

    def pct(x: float) -> str:
        return f"{100 * x:.0f} %"

    lines = [
        f"# Campaign report — scenario `{summary.scenario}`", "",
        f"{summary.subjects} subjects × {summary.reps} repetitions per method "
        f"({summary.repetitions} each), seed {summary.seed}, optimizer "
        f"{summary.optimizer}, budgets {summary.budgets}.", "",
        f"Uncertainty the rates were measured under: {summary.uncertainty}. The paper's: "
        f"{summary.paper_uncertainty}.", "",
        "| method | this simulation | 95 % CI (Wilson) | paper (real robot) |",
        "|---|---|---|---|",
        f"| HMM | {pct(summary.hmm_success_rate)} | {pct(summary.hmm_success_ci[0])}–"
        f"{pct(summary.hmm_success_ci[1])} | {pct(summary.paper_hmm_success_rate)} |",
        *([] if summary.hmm_search_success_rate is None or not summary.hmm_search_success_ci
          else [f"| HMM+search | {pct(summary.hmm_search_success_rate)} | "
                f"{pct(summary.hmm_search_success_ci[0])}–{pct(summary.hmm_search_success_ci[1])}"
                " | — |"]),
        f"| HMM{'+search' if summary.hmm_search_success_rate is not None else ''}+BO | "
        f"{pct(summary.hmm_bo_success_rate)} | "
        f"{pct(summary.hmm_bo_success_ci[0])}–{pct(summary.hmm_bo_success_ci[1])} | "
        f"{pct(summary.paper_hmm_bo_success_rate)} |", "",
        *([] if not summary.search_time_s else [
            "Search time per execution: " + "; ".join(
                f"{m}: median {v['median']:.1f} s, 90th percentile {v['p90']:.1f} s "
                f"({v['executions']:.0f} executions)" for m, v in summary.search_time_s.items()),
            "", "Failure reasons, HMM+search:"
            + failure_lines(summary.hmm_search_failure_reasons, summary.failure_examples,
                            "hmm_search"),
            ""]),
        *robot_time_lines(summary),
        f"Trials per subject: {summary.trials_per_subject}; attempts abandoned (the "
        f"simulator's own trouble, run again with a new draw, never scored): "
        f"{summary.abandoned_trials}. Simulated time "
        f"{summary.sim_time_s:.0f} s, wall time {summary.wall_time_s:.0f} s.", "",
        "Failure reasons, HMM:"
        + failure_lines(summary.hmm_failure_reasons, summary.failure_examples, "hmm"), "",
        "Failure reasons, HMM+BO:"
        + failure_lines(summary.hmm_bo_failure_reasons, summary.failure_examples, "hmm_bo"),
        "", f"Worst subject: {summary.worst_subject.subject}, HMM+BO "
        f"{summary.worst_subject.hmm_bo_successes}/{summary.reps} (HMM "
        f"{summary.worst_subject.hmm_successes}/{summary.reps}); optimized skill worse than the "
        f"nominal one: {', '.join(summary.worse_than_nominal) or 'no subject'}.",
        "",
    ]
    if summary.cost_audit:
        lines += ["Trials as the cost saw them against the simulator's verdict (the cost never "
                  "reads it):", "",
                  "| stage | success | false success | false failure | failure |",
                  "|---|---|---|---|---|"]
        lines += [f"| {st} | {c['success']} | {c['false_success']} | {c['false_failure']} | "
                  f"{c['failure']} |" for st, c in summary.cost_audit.items()]
        lines.append("")
    if summary.success_vs_trials:
        curves = summary.success_vs_trials
        trials = next(iter(curves.values())).trials
        lines += ["Success rate of the skill held after k trials (all subjects):", "",
                  "| optimizer | " + " | ".join(f"k={k}" for k in trials)
                  + " | attempts abandoned |",
                  "|---|" + "---|" * (len(trials) + 1)]
        lines += [f"| {name} | " + " | ".join(pct(v) for v in c.success_rate)
                  + f" | {c.abandoned_trials} |" for name, c in curves.items()]
        lines += [f"| {name}: robot minutes | " + " | ".join(f"{m:.1f}" for m in c.robot_minutes)
                  + " | |" for name, c in curves.items() if c.robot_minutes]
        lines.append("")
    lines += [f"![{f}]({f})" for f in figures]
    if summary.videos:
        lines += ["", "Videos of the worst subject, one repetition per method (its first "
                  "failure), run again from its seed:", ""]
        lines += [f"- [{v['caption']}]({v['file']})" for v in summary.videos]
    lines += ["", f"Made by: {describe(summary.provenance)}; command "
              f"`{' '.join((summary.provenance or {}).get('command', []))}`."]
    for other in (summary.provenance or {}).get("mixed", []):
        lines.append(f"Part of this run was made by: {describe(other)}.")
    (out / "README.md").write_text("\n".join(lines) + "\n")
    return summary
