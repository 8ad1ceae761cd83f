"""The campaign benchmark: the full ``paper`` reproduction on 2 workers, per seed, its
wall time against docs/design.md's 10-minute target, where the time goes, and the worst subject.

    .venv/bin/python benchmarks/campaign.py [--scenario paper[,paper-search]] [--quick]
                                           [--workers 2] [--budgets 60,50,30]
                                           [--seeds 0,1,2] [--out DIR] [--json]

Each seed runs in a fresh temporary run directory (or ``--out``/[SCENARIO-]seed-S, which
must be new), so nothing is reused from an earlier run. The last lines compare the runs
side by side: HMM (and, with a search by touch, HMM+search) and HMM+BO rates with their
Wilson intervals, the search time per execution, the subject whose optimized skill
succeeded least often, the subjects whose optimized skill succeeded less often than their
nominal one (which the method must never produce), and, with several scenarios, each
one's wall time as a ratio of the first scenario's at the same seed, measured in this run.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

from assemblylearn.evaluation.campaign import CampaignConfig, run_campaign
from assemblylearn.evaluation.results import CampaignSummary, SubjectResult

TARGET_WALL_S = 600.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper",
                    help="a scenario, or several comma-separated (wall-time ratios to the first)")
    ap.add_argument("--quick", action="store_true", help="3 subjects, reduced budgets")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--budgets", default=None, help="e.g. 40,35,25")
    ap.add_argument("--lend-wave", type=int, default=0,
                    help="subjects lend in waves of this many (0: off)")
    ap.add_argument("--seeds", default="0", help="comma-separated campaign seeds, e.g. 0,1,2")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    scenarios = [x for x in args.scenario.split(",") if x]
    extra: dict[str, Any] = {}
    if args.budgets:
        extra["budgets"] = tuple(int(b) for b in args.budgets.split(","))
    if args.lend_wave:
        extra["lend_wave"] = args.lend_wave
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        print(f"--seeds: expected comma-separated integers like 0,1,2, got {args.seeds!r}",
              file=sys.stderr)
        return 2
    def folder(sc: str, seed: int) -> str:
        return f"seed-{seed}" if len(scenarios) == 1 else f"{Path(sc).stem}-seed-{seed}"

    if args.out is not None:
        taken = [args.out / folder(sc, s) for s in seeds for sc in scenarios
                 if (args.out / folder(sc, s)).exists()]
        if taken:
            print(f"--out: {taken[0]} must not exist (the benchmark recomputes everything)",
                  file=sys.stderr)
            return 2
    rows = []
    for seed in seeds:
        for sc in scenarios:
            cfg = (CampaignConfig.quick(seed=seed, scenario=sc, **extra) if args.quick
                   else CampaignConfig(seed=seed, scenario=sc, **extra))
            out = None if args.out is None else args.out / folder(sc, seed)
            summary = _run_one(cfg, out, args.workers)
            worst = summary.worst_subject
            res = {**summary.to_json(), "worse_than_nominal": summary.worse_than_nominal,
                   "worst": {"subject": worst.subject, "hmm_bo": worst.hmm_bo_successes,
                             "before": worst.before_optimization}}
            rows.append(res)
            if not args.json:
                _print_one(res, args.workers, args.quick)
    first = {r["seed"]: r["wall_time_s"] for r in rows if r["scenario"] == scenarios[0]}
    for r in rows:
        r["wall_ratio_to_first"] = r["wall_time_s"] / first[r["seed"]]
    if args.json:
        keys = ("scenario", "seed", "wall_time_s", "wall_ratio_to_first", "step_wall_s",
                "hmm_success_rate", "hmm_success_ci", "hmm_search_success_rate",
                "hmm_search_success_ci", "hmm_bo_success_rate", "hmm_bo_success_ci",
                "search_time_s", "trials_per_subject", "sim_time_s", "per_subject")
        print(json.dumps([{k: r.get(k) for k in keys} for r in rows], sort_keys=True))
        return 0
    print(f"\n{'scenario':>14} {'seed':>5} {'HMM':>16} {'HMM+search':>16} {'HMM+BO':>16} "
          f"{'search median/p90':>18} {'worst (BO / before)':>22} {'worse':>8} {'wall':>7} "
          f"{'ratio':>6}")
    for r in rows:
        worst, worse = r["worst"], r["worse_than_nominal"]
        st = r.get("search_time_s", {}).get("hmm_bo")
        times = "—" if not st else f"{st['median']:.1f} / {st['p90']:.1f} s"
        print(f"{r['scenario']:>14} {r['seed']:>5} {_rate(r, 'hmm'):>16} "
              f"{_rate(r, 'hmm_search'):>16} {_rate(r, 'hmm_bo'):>16} {times:>18} "
              f"{worst['subject']:>10}: {worst['hmm_bo']}/{r['reps']} vs "
              f"{worst['before']}/{r['reps']:<3} {', '.join(worse) or 'none':>8} "
              f"{r['wall_time_s']:>6.0f}s {r['wall_ratio_to_first']:>6.2f}")
    return 0


def _rate(r: dict[str, Any], method: str) -> str:
    if r.get(f"{method}_success_rate") is None:
        return "—"
    lo, hi = r[f"{method}_success_ci"]
    return f"{100 * r[f'{method}_success_rate']:.1f} % ({100 * lo:.0f}–{100 * hi:.0f})"


def _run_one(cfg: CampaignConfig, out_root: Path | None, workers: int) -> CampaignSummary:
    with tempfile.TemporaryDirectory(prefix="assemblylearn-campaign-") as tmp:
        out = out_root if out_root is not None else Path(tmp) / "run"
        done = [0]

        def progress(r: SubjectResult) -> None:
            done[0] += 1
            print(f"  seed {cfg.seed}: subject {r.subject} done ({done[0]}/{cfg.subjects})",
                  file=sys.stderr)

        return run_campaign(cfg, out, workers=workers, progress=progress)


def _print_one(res: dict[str, Any], workers: int, quick: bool) -> None:
    steps = res["step_wall_s"]
    busy = sum(steps.values())
    print(f"campaign {res['scenario']}, seed {res['seed']}: {res['subjects']} subjects × "
          f"{res['reps']} reps, budgets {res['budgets']}, {workers} workers")
    target = "" if quick else f" (target ≤ {TARGET_WALL_S:.0f} s, ratio " \
        f"{res['wall_time_s'] / TARGET_WALL_S:.2f})"
    print(f"  wall time {res['wall_time_s']:.0f} s{target}")
    print(f"  simulated {res['sim_time_s']:.0f} s of executions; worker time {busy:.0f} s, "
          f"parallel efficiency {busy / (workers * res['wall_time_s']):.2f}")
    for step, sec in sorted(steps.items(), key=lambda kv: -kv[1]):
        print(f"  {step:18s} {sec:8.0f} s  {100 * sec / busy:5.1f} %")
    print(f"  HMM    {_rate(res, 'hmm')}")
    if res.get("hmm_search_success_rate") is not None:
        print(f"  HMM+search {_rate(res, 'hmm_search')}")
        for method, v in res.get("search_time_s", {}).items():
            print(f"  search time, {method}: median {v['median']:.1f} s, 90th percentile "
                  f"{v['p90']:.1f} s ({v['executions']:.0f} executions)")
    print(f"  HMM+BO {_rate(res, 'hmm_bo')}")


if __name__ == "__main__":
    raise SystemExit(main())
