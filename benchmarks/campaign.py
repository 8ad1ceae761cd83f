"""The campaign benchmark: the full ``paper`` reproduction on 2 workers, per seed, its
wall time against DESIGN's 10-minute target, where the time goes, and the worst subject.

    .venv/bin/python benchmarks/campaign.py [--scenario paper] [--quick] [--workers 2]
                                           [--budgets 60,50,30] [--seeds 0,1,2]
                                           [--out DIR] [--json]

Each seed runs in a fresh temporary run directory (or ``--out``/seed-S, which must be new),
so nothing is reused from an earlier run. The last lines compare the seeds side by side:
HMM and HMM+BO rates with their Wilson intervals, the subject whose optimized skill
succeeded least often, and the subjects whose optimized skill succeeded less often than
their nominal one (which the method must never produce).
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
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--quick", action="store_true", help="3 subjects, reduced budgets")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--budgets", default=None, help="e.g. 40,35,25")
    ap.add_argument("--seeds", default="0", help="comma-separated campaign seeds, e.g. 0,1,2")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    extra: dict[str, Any] = {"scenario": args.scenario}
    if args.budgets:
        extra["budgets"] = tuple(int(b) for b in args.budgets.split(","))
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        print(f"--seeds: expected comma-separated integers like 0,1,2, got {args.seeds!r}",
              file=sys.stderr)
        return 2
    if args.out is not None:
        taken = [args.out / f"seed-{s}" for s in seeds if (args.out / f"seed-{s}").exists()]
        if taken:
            print(f"--out: {taken[0]} must not exist (the benchmark recomputes everything)",
                  file=sys.stderr)
            return 2
    rows = []
    for seed in seeds:
        cfg = (CampaignConfig.quick(seed=seed, **extra) if args.quick
               else CampaignConfig(seed=seed, **extra))
        res = _run_one(cfg, args.out, args.workers).to_json()
        rows.append(res)
        if not args.json:
            _print_one(res, args.workers, args.quick)
    if args.json:
        keys = ("seed", "wall_time_s", "step_wall_s", "hmm_success_rate", "hmm_success_ci",
                "hmm_bo_success_rate", "hmm_bo_success_ci", "trials_per_subject", "sim_time_s",
                "per_subject")
        print(json.dumps([{k: r[k] for k in keys} for r in rows], sort_keys=True))
        return 0
    print(f"\n{'seed':>5} {'HMM':>16} {'HMM+BO':>16} {'worst subject (BO / nominal)':>30} "
          f"{'worse than nominal':>20} {'wall':>7}")
    for r in rows:
        per = r["per_subject"]
        worst = min(per, key=lambda p: (p["hmm_bo_successes"], p["subject"]))
        worse = [p["subject"] for p in per if p["hmm_bo_successes"] < p["hmm_successes"]]
        print(f"{r['seed']:>5} {_rate(r, 'hmm'):>16} {_rate(r, 'hmm_bo'):>16} "
              f"{worst['subject']:>14}: {worst['hmm_bo_successes']}/{r['reps']} vs "
              f"{worst['hmm_successes']}/{r['reps']:<6} {worse or 'none'!s:>20} "
              f"{r['wall_time_s']:>6.0f}s")
    return 0


def _rate(r: dict[str, Any], method: str) -> str:
    lo, hi = r[f"{method}_success_ci"]
    return f"{100 * r[f'{method}_success_rate']:.1f} % ({100 * lo:.0f}–{100 * hi:.0f})"


def _run_one(cfg: CampaignConfig, out_root: Path | None, workers: int) -> CampaignSummary:
    with tempfile.TemporaryDirectory(prefix="assemblylearn-campaign-") as tmp:
        out = (out_root / f"seed-{cfg.seed}") if out_root is not None else Path(tmp) / "run"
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
    print(f"  HMM+BO {_rate(res, 'hmm_bo')}")


if __name__ == "__main__":
    raise SystemExit(main())
